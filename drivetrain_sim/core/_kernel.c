/*
 * The speed-dependent stepping of simulator.py, compiled: one call advances
 * many physics steps (a publish period, or a whole drive of held inputs)
 * without returning to Python.
 *
 * It does what the pure-Python path does (collocation.step, then
 * Simulator._after_steps; the engine map and the road load of loads.py), in
 * the same order, so the two agree to rounding; test/core/test_kernel.py holds
 * them to 1e-12 relative.
 * See docs/kernel.md for why a C extension and what the step does.
 *
 * Only the buffer protocol is used (no numpy headers): any C-contiguous
 * float64 buffer works, and the build needs nothing but Python's headers.
 */
#ifndef DRIVETRAIN_KERNEL_NO_PYTHON
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#else
/* The step code alone, for a C program that includes this file (the FMU: files/fmu.py). */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE             /* glibc's sincos, as Python.h's pyconfig.h declares it */
#endif
#include <stddef.h>
#include <string.h>
typedef ptrdiff_t Py_ssize_t;
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#endif
#include <math.h>

/* Layout of the `scalars` buffer: keep in step with kernel.py. */
enum {
    S_ORDER, S_AMPLITUDE, S_PHASE_OFFSET, S_ABSORBER, S_ENGINE_KIND, S_ENGINE_VALUE,
    S_LOAD_KIND, S_LOAD_VALUE, S_ROLLING, S_CLIMBING, S_AERO, S_RATIO, S_RAMP, S_STEPS,
    S_FAULT, S_SIZE
};
/* Layout of the `matrices` buffer (collocation.StepMatrices, packed by kernel.py). */
enum {
    M_EXPM = 0,                 /* e^{Ah}, 6x6 */
    M_WEIGHTS = 36,             /* W_j, 2 x 6x2 */
    M_STAGE_EXPM = 60,          /* e^{A c_i h}, 2 x 6x6 */
    M_STAGE_WEIGHTS = 132,      /* V_ij, 2 x 2 x 6x2 */
    M_A = 180,                  /* A, 6x6 */
    M_B = 216,                  /* B, 6x2 */
    M_ROTATION = 228,           /* cos, sin of w h */
    M_STAGE_ROTATION = 230,     /* cos, sin of w c_i h, 2 x 2 */
    M_TAU = 234,                /* c_i h, the Gauss points' times into the step, 2 */
    M_SIZE = 236
};
enum { ENGINE_CONSTANT = 0, ENGINE_THROTTLE = 1 };
enum { LOAD_CONSTANT = 0, LOAD_ROAD = 1 };

#define N 10
#define ITERATIONS 3            /* collocation.ITERATIONS */
#define RENORMALIZE_EVERY 4096
/*
 * A call of fewer steps keeps the GIL: it lasts microseconds (a 1-kHz period
 * is two steps, a fast-mode batch twenty), less than handing the GIL over
 * and back. A long call (an offline drive) lets the other threads run.
 */
#define RELEASE_GIL_STEPS 4096

typedef struct {
    double *z, *s, *out;
    const double *m, *map, *values;
    const signed char *modes;
    Py_ssize_t map_points, cycles, rows;
} Kernel;

/* np.interp(x, xp, fp) for increasing xp, held beyond the ends; slopes[j] precomputed. */
static inline double interp(double x, const double *xp, const double *fp,
                            const double *slopes, Py_ssize_t n)
{
    if (isnan(x))
        return x;
    if (x <= xp[0])
        return fp[0];
    if (x >= xp[n - 1])
        return fp[n - 1];
    Py_ssize_t lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        Py_ssize_t mid = (lo + hi) / 2;
        if (xp[mid] <= x)
            lo = mid;
        else
            hi = mid;
    }
    return slopes[lo] * (x - xp[lo]) + fp[lo];
}

/*
 * Mg at an engine speed: a constant, or EngineMap.mean_torque(throttle, speed),
 * governed (loads.IdleGovernor) where the map's buffer ends in an idle speed > 0
 * and the governor's band: Mg = max(u, clamp((idle - speed) / band, 0, 1))·T_full.
 */
static inline double engine_torque(const Kernel *k, double speed)
{
    const double *s = k->s;
    if ((int)s[S_ENGINE_KIND] == ENGINE_CONSTANT)
        return s[S_ENGINE_VALUE];
    double rpm = fabs(speed) * (60.0 / (2.0 * M_PI));
    double u = s[S_ENGINE_VALUE];
    const double *idle = k->map + 3 * k->map_points - 1;
    if (idle[0] > 0.0) {
        double g = (idle[0] - speed) / idle[1];
        g = 0.0 > g ? 0.0 : g;          /* max(0.0, g), then min(1.0, ·), as Python */
        g = 1.0 < g ? 1.0 : g;
        u = u >= g ? u : g;
    }
    return u * interp(rpm, k->map, k->map + k->map_points,
                      k->map + 2 * k->map_points, k->map_points);
}

/* Tload at a shaft speed: a constant, or RoadLoad.torque(speed). */
static inline double load_torque(const double *s, double speed)
{
    if ((int)s[S_LOAD_KIND] == LOAD_CONSTANT)
        return s[S_LOAD_VALUE];
    double v = speed * s[S_RATIO];
    double force = s[S_ROLLING] * tanh(v / s[S_RAMP]) + s[S_AERO] * v * fabs(v)
        + s[S_CLIMBING];
    return force * s[S_RATIO];
}

/*
 * The excitation's phase at a stage: cos and sin of order*angle + offset.
 * A stage's angle is the step's start angle (whose phase the state holds)
 * moved by less than a step's travel, and each fixed-point iteration moves
 * it by a tiny delta, so the pair is turned by order*delta with the series
 * of cos and sin to the 15th power (exact to rounding while |order*delta|
 * <= 0.5: the first term left out is below 1e-18) instead of two library
 * calls with their argument reduction; farther, it is computed afresh.
 */
typedef struct {
    double angle, c, s;
} Phase;

/*
 * Turn p's cos and sin by d radians (|d| <= 0.5) by angle addition, cos d and
 * sin d from their series: one sincos's worth of work saved at every stage.
 */
static inline void turn_by(Phase *p, double d)
{
    double q = d * d, cd, sd;
    if (q < 1e-6) {         /* an iteration's turn: the 5th power is enough */
        cd = 1.0 - q * (0.5 - q * (1.0 / 24.0));
        sd = d * (1.0 - q * ((1.0 / 6.0) - q * (1.0 / 120.0)));
    } else {                /* the prediction's: up to half a radian */
        cd = 1.0 - q * (1.0 / 2.0) * (1.0 - q * (1.0 / 12.0) * (1.0 - q * (1.0 / 30.0) * (
            1.0 - q * (1.0 / 56.0) * (1.0 - q * (1.0 / 90.0) * (1.0 - q * (1.0 / 132.0) * (
                1.0 - q * (1.0 / 182.0)))))));
        sd = d * (1.0 - q * (1.0 / 6.0) * (1.0 - q * (1.0 / 20.0) * (1.0 - q * (1.0 / 42.0) * (
            1.0 - q * (1.0 / 72.0) * (1.0 - q * (1.0 / 110.0) * (1.0 - q * (1.0 / 156.0) * (
                1.0 - q * (1.0 / 210.0))))))));
    }
    double c = p->c * cd - p->s * sd;
    p->s = p->s * cd + p->c * sd;
    p->c = c;
}

static inline void phase_at(const double *s, Phase *p, double angle)
{
    double d = s[S_ORDER] * (angle - p->angle);
    if (!(fabs(d) <= 0.5)) {
        double theta = s[S_ORDER] * angle + s[S_PHASE_OFFSET];
        p->c = cos(theta);
        p->s = sin(theta);
    } else {
        turn_by(p, d);
    }
    p->angle = angle;
}

/* collocation.Torques.at: u = (Te, -Tload) at a stage. */
static inline void torques(const Kernel *k, Phase *p, double angle, double engine_speed,
                           double vehicle_speed, double cos_phase, double u[2])
{
    const double *s = k->s;
    if (s[S_ORDER] > 0.0) {
        phase_at(s, p, angle);
        cos_phase = p->c;
    }
    u[0] = engine_torque(k, engine_speed) + s[S_AMPLITUDE] * cos_phase;
    u[1] = -load_torque(s, vehicle_speed);
}

/*
 * Row r of a 6x6 matrix times x, plus two 6x2 matrices times u0 and u1,
 * summed as a tree (the additions do not wait on each other, as a running
 * sum would make them).
 */
static inline double row(const double *e, const double *w0, const double *w1, int r,
                         const double *x, const double u0[2], const double u1[2])
{
    const double *er = e + 6 * r;
    double a = (er[0] * x[0] + er[1] * x[1]) + (er[2] * x[2] + er[3] * x[3]);
    double b = (er[4] * x[4] + er[5] * x[5])
        + ((w0[2 * r] * u0[0] + w0[2 * r + 1] * u0[1])
           + (w1[2 * r] * u1[0] + w1[2 * r + 1] * u1[1]));
    return a + b;
}

/* One step of collocation.step, then Simulator._after_steps. */
static void step(Kernel *k)
{
    double *z = k->z, *s = k->s;
    const double *m = k->m;
    double x[6], c0 = z[6], s0 = z[7];
    double cos_at[2], u[2][2], u0[2];
    for (int i = 0; i < 6; i++)
        x[i] = z[i];
    for (int i = 0; i < 2; i++) {
        const double *r = m + M_STAGE_ROTATION + 2 * i;
        cos_at[i] = c0 * r[0] - s0 * r[1];
    }
    u0[0] = z[8] + s[S_AMPLITUDE] * c0;
    u0[1] = -z[9];
    double acc1 = 0.0, acc3 = 0.0;
    for (int j = 0; j < 6; j++) {
        acc1 += m[M_A + 6 + j] * x[j];
        acc3 += m[M_A + 18 + j] * x[j];
    }
    acc1 += m[M_B + 2] * u0[0] + m[M_B + 3] * u0[1];
    acc3 += m[M_B + 6] * u0[0] + m[M_B + 7] * u0[1];
    /* Both stages start from the phase the state holds, that of the start angle. */
    Phase phase[2] = {{x[0], c0, s0}, {x[0], c0, s0}};
    for (int i = 0; i < 2; i++) {
        double tau = m[M_TAU + i];
        torques(k, &phase[i], x[0] + x[1] * tau + 0.5 * acc1 * tau * tau,
                x[1] + acc1 * tau, x[3] + acc3 * tau, cos_at[i], u[i]);
    }
    for (int it = 0; it < ITERATIONS; it++) {
        double stage[2][3];
        for (int i = 0; i < 2; i++) {
            const double *e = m + M_STAGE_EXPM + 36 * i;
            const double *w0 = m + M_STAGE_WEIGHTS + 24 * i;
            const double *w1 = w0 + 12;
            stage[i][0] = row(e, w0, w1, 0, x, u[0], u[1]);
            stage[i][1] = row(e, w0, w1, 1, x, u[0], u[1]);
            stage[i][2] = row(e, w0, w1, 3, x, u[0], u[1]);
        }
        for (int i = 0; i < 2; i++)
            torques(k, &phase[i], stage[i][0], stage[i][1], stage[i][2], cos_at[i], u[i]);
    }
    for (int r = 0; r < 6; r++)
        z[r] = row(m + M_EXPM, m + M_WEIGHTS, m + M_WEIGHTS + 12, r, x, u[0], u[1]);
    z[6] = m[M_ROTATION] * c0 - m[M_ROTATION + 1] * s0;
    z[7] = m[M_ROTATION + 1] * c0 + m[M_ROTATION] * s0;
    z[8] = engine_torque(k, z[1]);
    z[9] = load_torque(s, z[3]);
    s[S_STEPS] += 1.0;
    if (s[S_ABSORBER] == 0.0) {
        z[4] = z[0];
        z[5] = z[1];
    }
    if (s[S_ORDER] > 0.0) {
        double phase = s[S_ORDER] * z[0] + s[S_PHASE_OFFSET];
        z[6] = cos(phase);
        z[7] = sin(phase);
    } else if (fmod(s[S_STEPS], RENORMALIZE_EVERY) == 0.0) {
        double norm = hypot(z[6], z[7]);
        if (norm > 0.0) {
            z[6] /= norm;
            z[7] /= norm;
        }
    }
}

static int all_finite(const double *z)
{
    for (int i = 0; i < N; i++)
        if (!isfinite(z[i]))
            return 0;
    return 1;
}

/*
 * Cycles 0..cycles-1 of a call; returns the cycles done. Cycle c ends after
 * step ends[c] (cumulative; a cycle may have no step). It first sets the
 * engine from modes[c] and values[c] (Simulator.set_engine) and ends with a
 * finiteness check that stops the call (S_FAULT = 1). A row of the state is
 * written after every `every`-th step, or with every = 0 at each cycle's end.
 */
static Py_ssize_t run(Kernel *k, const long long *ends, Py_ssize_t cycles, Py_ssize_t every)
{
    double *s = k->s;
    long long i = 0;
    Py_ssize_t to_row = every, row_index = 0;
    for (Py_ssize_t c = 0; c < cycles; c++) {
        s[S_ENGINE_KIND] = k->modes[c];
        s[S_ENGINE_VALUE] = k->values[c];
        k->z[8] = engine_torque(k, k->z[1]);
        for (; i < ends[c]; i++) {
            step(k);
            /* A counter, not a modulo a step. */
            if (every > 0 && --to_row == 0) {
                to_row = every;
                if (k->out != NULL && row_index < k->rows)
                    memcpy(k->out + N * row_index, k->z, N * sizeof(double));
                row_index++;
            }
        }
        if (every == 0 && k->out != NULL && c < k->rows)
            memcpy(k->out + N * c, k->z, N * sizeof(double));
        if (!all_finite(k->z)) {
            s[S_FAULT] = 1.0;
            return c + 1;
        }
    }
    return cycles;
}

#ifndef DRIVETRAIN_KERNEL_NO_PYTHON
typedef struct {
    Py_buffer view;
    int held;
} Buffer;

static int get(PyObject *object, Buffer *b, Py_ssize_t least, int writable, const char *name,
               const char *format)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    b->held = 0;
    if (PyObject_GetBuffer(object, &b->view, flags) < 0)
        return 0;
    b->held = 1;
    const char *got = b->view.format ? b->view.format : "B";
    /* numpy's int64 is 'l' where a long has 64 bits, 'q' elsewhere. */
    int same = strcmp(got, format) == 0
        || (format[0] == 'q' && strcmp(got, "l") == 0 && b->view.itemsize == 8);
    if (!same || b->view.len < least * b->view.itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: need at least %zd items of format '%s'",
                     name, least, format);
        return 0;
    }
    return 1;
}

static void release(Buffer *buffers, int count)
{
    for (int i = 0; i < count; i++)
        if (buffers[i].held)
            PyBuffer_Release(&buffers[i].view);
}

PyDoc_STRVAR(advance_doc,
"advance(z, matrices, scalars, engine_map, modes, values, ends, out, every) -> cycles done\n\n"
"Advance z in place through len(ends) cycles (see _kernel.c and kernel.py):\n"
"cycle c runs the engine modes[c]/values[c] up to cumulative step ends[c].\n"
"Returns early after a cycle that ends non-finite (scalars[S_FAULT] = 1).\n"
"The GIL is released while it runs, for 4096 steps or more.");

static PyObject *advance(PyObject *self, PyObject *args)
{
    PyObject *oz, *omats, *oscalars, *omap, *omodes, *ovalues, *oends, *oout;
    Py_ssize_t every;
    if (!PyArg_ParseTuple(args, "OOOOOOOOn", &oz, &omats, &oscalars, &omap, &omodes,
                          &ovalues, &oends, &oout, &every))
        return NULL;
    Buffer b[8];
    memset(b, 0, sizeof(b));
    Kernel k;
    memset(&k, 0, sizeof(k));
    PyObject *result = NULL;
    if (!get(oz, &b[0], N, 1, "z", "d") || !get(omats, &b[1], M_SIZE, 0, "matrices", "d")
        || !get(oscalars, &b[2], S_SIZE, 1, "scalars", "d")
        || !get(omap, &b[3], 5, 0, "engine_map", "d")
        || !get(omodes, &b[4], 0, 0, "modes", "b")
        || !get(ovalues, &b[5], 0, 0, "values", "d")
        || !get(oends, &b[6], 0, 0, "ends", "q"))
        goto done;
    k.z = b[0].view.buf;
    k.m = b[1].view.buf;
    k.s = b[2].view.buf;
    k.map = b[3].view.buf;
    /* speeds, torques, then the n - 1 slopes between them (kernel.py). */
    k.map_points = (b[3].view.len / (Py_ssize_t)sizeof(double) + 1) / 3;
    k.modes = b[4].view.buf;
    k.values = b[5].view.buf;
    Py_ssize_t cycles = b[6].view.len / (Py_ssize_t)sizeof(long long);
    const long long *ends = b[6].view.buf;
    if (every < 0) {
        PyErr_SetString(PyExc_ValueError, "every must be >= 0");
        goto done;
    }
    if (b[4].view.len < cycles || b[5].view.len / (Py_ssize_t)sizeof(double) < cycles) {
        PyErr_SetString(PyExc_ValueError, "modes/values: fewer than the cycles in ends");
        goto done;
    }
    for (Py_ssize_t c = 0; c < cycles; c++)
        if (ends[c] < (c ? ends[c - 1] : 0)) {
            PyErr_SetString(PyExc_ValueError, "ends must be non-negative and non-decreasing");
            goto done;
        }
    if (oout != Py_None) {
        if (!get(oout, &b[7], 0, 1, "out", "d"))
            goto done;
        k.out = b[7].view.buf;
        k.rows = b[7].view.len / (Py_ssize_t)sizeof(double) / N;
    }
    k.s[S_FAULT] = 0.0;
    Py_ssize_t cycles_done;
    if (cycles && ends[cycles - 1] >= RELEASE_GIL_STEPS) {
        Py_BEGIN_ALLOW_THREADS
        cycles_done = run(&k, ends, cycles, every);
        Py_END_ALLOW_THREADS
    } else {
        cycles_done = run(&k, ends, cycles, every);
    }
    result = PyLong_FromSsize_t(cycles_done);
done:
    release(b, 8);
    return result;
}
#endif  /* DRIVETRAIN_KERNEL_NO_PYTHON */

/* ---------------------------------------------------------------------------
 * A described chain (chain_step.py): any number of coordinates up to
 * CHAIN_MAX_STATES / 2, the engine's orders, the same collocation. The
 * scalars buffer is the paper's layout (engine and load models) followed by
 * the CS_* entries; the orders buffer holds O_STRIDE numbers an order, then
 * the orders' speed tables (speeds, scale, slopes).
 */
enum {
    CS_STATES = S_SIZE, CS_ENGINE_INDEX, CS_ENGINE_FACTOR, CS_LOAD_INDEX, CS_LOAD_FACTOR,
    CS_CRANK_OFFSET, CS_ORDERS, CS_MAX_MULTIPLE, CS_UNIT, CS_HELD, CS_SIZE
};
enum {
    O_ORDER, O_AMPLITUDE, O_PHASE, O_COS_PHASE, O_SIN_PHASE, O_PER_MEAN, O_MULTIPLE,
    O_POINTS, O_TABLE, O_STRIDE
};
#define CHAIN_MAX_STATES 64     /* 32 coordinates */
#define CHAIN_MAX_MULTIPLE 64   /* orders up to 32 by the half-order recurrence */

typedef struct {
    Kernel base;                /* z, scalars, out, engine map, schedule */
    const double *orders;
    int n2;                     /* states 2n; z holds n2 + 2 */
    int ie, il;                 /* the engine's angle and the load's speed in z */
    double fe, fl;
} Chain;

/*
 * cos and sin of unit·crank (the orders' common unit: their largest common
 * divisor among the multiples of 1/2) at a stage, turned from where they were
 * by turn_by (as phase_at turns), or computed afresh.
 */
static inline void unit_crank_at(Phase *p, double angle, double offset, double unit)
{
    double d = unit * (angle - p->angle);
    if (!(fabs(d) <= 0.5)) {
        double theta = unit * (angle + offset);
        p->c = cos(theta);
        p->s = sin(theta);
    } else {
        turn_by(p, d);
    }
    p->angle = angle;
}

/*
 * Σ_k a_k(ω, Mg)·cos(k·crank + ψ_k) (chain_step.ChainTorques.excitation). The
 * orders that are multiples of 1/2 take their cos and sin from those of
 * unit·crank (*half, turned to `angle`) by angle addition, the m-th multiple
 * in m - 1 products (a four-cylinder's 1, 2, 4, 6: unit 1, six products);
 * the others a cos each.
 */
static double excitation(const Chain *k, Phase *half, double angle, double speed, double mean)
{
    const double *s = k->base.s, *o = k->orders;
    int count = (int)s[CS_ORDERS], top = (int)s[CS_MAX_MULTIPLE];
    double crank = angle + s[CS_CRANK_OFFSET];
    double cm[CHAIN_MAX_MULTIPLE + 1], sm[CHAIN_MAX_MULTIPLE + 1];
    if (top > 0) {
        unit_crank_at(half, angle, s[CS_CRANK_OFFSET], s[CS_UNIT]);
        cm[0] = 1.0;
        sm[0] = 0.0;
        cm[1] = half->c;
        sm[1] = half->s;
        for (int m = 2; m <= top; m++) {
            cm[m] = cm[m - 1] * cm[1] - sm[m - 1] * sm[1];
            sm[m] = sm[m - 1] * cm[1] + cm[m - 1] * sm[1];
        }
    }
    double total = 0.0;
    for (int i = 0; i < count; i++, o += O_STRIDE) {
        double a = o[O_AMPLITUDE] + o[O_PER_MEAN] * mean;
        Py_ssize_t points = (Py_ssize_t)o[O_POINTS];
        if (points > 0) {
            const double *t = k->orders + (Py_ssize_t)o[O_TABLE];
            a *= interp(speed, t, t + points, t + 2 * points, points);
        }
        int m = (int)o[O_MULTIPLE];
        double c = m > 0 ? cm[m] * o[O_COS_PHASE] - sm[m] * o[O_SIN_PHASE]
            : cos(o[O_ORDER] * crank + o[O_PHASE]);
        total += a * c;
    }
    return total;
}

/* chain_step.ChainTorques.at: u = (Te, -Tload). */
static inline void chain_torques(const Chain *k, Phase *half, double angle,
                                 double engine_speed, double load_speed, double u[2])
{
    double mean = engine_torque(&k->base, engine_speed);
    u[0] = mean + excitation(k, half, angle, engine_speed, mean);
    u[1] = -load_torque(k->base.s, load_speed);
}

/*
 * Row r of an n2 x n2 matrix times x, in four running sums added as a tree
 * (the order every compiled chain run has taken, so its numbers stay the
 * same bit for bit). The sums start at +0.0, so the result is never -0.0:
 * adding the zero torques' part 0·0 to it, as this row once did through
 * zero inputs, left it unchanged.
 */
static inline double chain_dot(const double *e, int n2, int r, const double *x)
{
    const double *er = e + (Py_ssize_t)n2 * r;
    double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
    int j = 0;
    for (; j + 3 < n2; j += 4) {
        a0 += er[j] * x[j];
        a1 += er[j + 1] * x[j + 1];
        a2 += er[j + 2] * x[j + 2];
        a3 += er[j + 3] * x[j + 3];
    }
    for (; j < n2; j++)
        a0 += er[j] * x[j];
    return (a0 + a1) + (a2 + a3);
}

/* One step of chain_step.step. */
static void chain_step(Chain *k)
{
    double *z = k->base.z;
    const double *m = k->base.m;
    int n2 = k->n2, ie = k->ie, il = k->il;
    Py_ssize_t q = (Py_ssize_t)n2 * n2;
    const double *expm = m, *weights = m + q, *stage_expm = weights + 4 * n2;
    const double *stage_weights = stage_expm + 2 * q, *a = stage_weights + 8 * n2;
    const double *b = a + q, *tau = b + 2 * n2;
    (void)expm;
    double x[CHAIN_MAX_STATES], u[2][2], u0[2];
    double fe = k->fe, fl = k->fl;
    memcpy(x, z, n2 * sizeof(double));
    /* unit·crank at the start, computed afresh; the stages turn it. */
    double start = fe * x[ie];
    double unit = k->base.s[CS_UNIT], theta = unit * (start + k->base.s[CS_CRANK_OFFSET]);
    Phase at_start = {start, cos(theta), sin(theta)};
    Phase half[2] = {at_start, at_start};
    u0[0] = z[n2] + excitation(k, &at_start, start, fe * x[ie + 1], z[n2]);
    u0[1] = -z[n2 + 1];
    double acc_e = 0.0, acc_l = 0.0;
    for (int j = 0; j < n2; j++) {
        acc_e += a[(Py_ssize_t)n2 * (ie + 1) + j] * x[j];
        acc_l += a[(Py_ssize_t)n2 * il + j] * x[j];
    }
    acc_e += b[2 * (ie + 1)] * u0[0] + b[2 * (ie + 1) + 1] * u0[1];
    acc_l += b[2 * il] * u0[0] + b[2 * il + 1] * u0[1];
    for (int i = 0; i < 2; i++) {
        double t = tau[i];
        chain_torques(k, &half[i], fe * (x[ie] + x[ie + 1] * t + 0.5 * acc_e * t * t),
                      fe * (x[ie + 1] + acc_e * t), fl * (x[il] + acc_l * t), u[i]);
    }
    /*
     * The free motion's part of the stage states, e^{A c_i h}·x, is the same
     * in every iteration: it is summed once, the torques' part each time.
     */
    const int rows[3] = {ie, ie + 1, il};
    double free[2][3];
    for (int i = 0; i < 2; i++)
        for (int r = 0; r < 3; r++)
            free[i][r] = chain_dot(stage_expm + q * i, n2, rows[r], x);
    for (int it = 0; it < ITERATIONS; it++) {
        double stage[2][3];
        for (int i = 0; i < 2; i++) {
            const double *w0 = stage_weights + 4 * n2 * i, *w1 = w0 + 2 * n2;
            for (int r = 0; r < 3; r++) {
                int j = rows[r];
                stage[i][r] = free[i][r] + ((w0[2 * j] * u[0][0] + w0[2 * j + 1] * u[0][1])
                                            + (w1[2 * j] * u[1][0] + w1[2 * j + 1] * u[1][1]));
            }
        }
        for (int i = 0; i < 2; i++)
            chain_torques(k, &half[i], fe * stage[i][0], fe * stage[i][1], fl * stage[i][2],
                          u[i]);
    }
    /*
     * The new state, E·x + W0·u0 + W1·u1, column by column of E (packed
     * transposed after the matrices): the rows' sums are independent, so the
     * loop over them runs vectorized and pipelined.
     */
    const double *expm_t = tau + 2, *w0 = weights, *w1 = weights + 2 * n2;
    double sum[CHAIN_MAX_STATES];
    for (int r = 0; r < n2; r++)
        sum[r] = (w0[2 * r] * u[0][0] + w0[2 * r + 1] * u[0][1])
            + (w1[2 * r] * u[1][0] + w1[2 * r + 1] * u[1][1]);
    for (int j = 0; j < n2; j++) {
        const double *column = expm_t + (Py_ssize_t)n2 * j;
        double xj = x[j];
        for (int r = 0; r < n2; r++)
            sum[r] += column[r] * xj;
    }
    memcpy(z, sum, n2 * sizeof(double));
    z[n2] = engine_torque(&k->base, fe * z[ie + 1]);
    z[n2 + 1] = load_torque(k->base.s, fl * z[il]);
}

static int chain_finite(const double *z, int size)
{
    for (int i = 0; i < size; i++)
        if (!isfinite(z[i]))
            return 0;
    return 1;
}

/*
 * A held state (CS_HELD = its index in z + 1; 0: none): set at each cycle's
 * start to values[cycles + c], the cycle's second value. A coordinate whose
 * e^{Ah} row is (1, h) on itself and its rate (held at 0) keeps it over the
 * cycle: a constant input of the cycle through its column (hybrid_compiled:
 * a slipping clutch's torque, engagement by engagement).
 */
static inline void held_at_start(Chain *k, Py_ssize_t cycles, Py_ssize_t c)
{
    int held = (int)k->base.s[CS_HELD];
    if (held > 0)
        k->base.z[held - 1] = k->base.values[cycles + c];
}

/* run() for a chain: the same cycles, rows and fault. */
static Py_ssize_t chain_run(Chain *k, const long long *ends, Py_ssize_t cycles,
                            Py_ssize_t every)
{
    Kernel *b = &k->base;
    double *s = b->s;
    int size = k->n2 + 2;
    long long i = 0;
    Py_ssize_t to_row = every, row_index = 0;
    for (Py_ssize_t c = 0; c < cycles; c++) {
        s[S_ENGINE_KIND] = b->modes[c];
        s[S_ENGINE_VALUE] = b->values[c];
        held_at_start(k, cycles, c);
        b->z[k->n2] = engine_torque(b, k->fe * b->z[k->ie + 1]);
        for (; i < ends[c]; i++) {
            chain_step(k);
            if (every > 0 && --to_row == 0) {
                to_row = every;
                if (b->out != NULL && row_index < b->rows)
                    memcpy(b->out + size * row_index, b->z, size * sizeof(double));
                row_index++;
            }
        }
        if (every == 0 && b->out != NULL && c < b->rows)
            memcpy(b->out + size * c, b->z, size * sizeof(double));
        if (!chain_finite(b->z, size)) {
            s[S_FAULT] = 1.0;
            return c + 1;
        }
    }
    return cycles;
}

#ifndef DRIVETRAIN_KERNEL_NO_PYTHON
/* A held state within the chain's states and a second value a cycle; else an error set. */
static int held_fits(const Chain *k, Py_ssize_t values, Py_ssize_t cycles)
{
    double held = k->base.s[CS_HELD];
    if (held < 0 || held > k->n2 || held != (int)held) {
        PyErr_SetString(PyExc_ValueError, "scalars: the held state must be 0 or 1..2n");
        return 0;
    }
    if (held > 0 && values < 2 * cycles) {
        PyErr_SetString(PyExc_ValueError, "values: a held state needs two values a cycle");
        return 0;
    }
    return 1;
}

/*
 * The argument checks advance_chain and advance_pendulum_chain share, in the
 * order both make them (each failure sets its error and returns 0; b: the
 * buffers, indexed as the arguments, released by the caller).
 *
 * chain_scalars: the scalars (b[2]) and the chain's layout read from them;
 * *count the orders. chain_fits: whether that layout is a chain (the caller
 * sets its own message). chain_buffers: z, the matrices, engine map, orders,
 * modes, values and ends (b[0], b[1], b[3] to b[7]) into k. chain_schedule:
 * every, the cycles in ends against modes and values, a held state, and out
 * (b[8]) if not None; *cycles and *ends from ends.
 */
static int chain_scalars(Chain *k, Buffer *b, PyObject *oscalars, int *count)
{
    if (!get(oscalars, &b[2], CS_SIZE, 1, "scalars", "d"))
        return 0;
    k->base.s = b[2].view.buf;
    k->n2 = (int)k->base.s[CS_STATES];
    k->ie = 2 * (int)k->base.s[CS_ENGINE_INDEX];
    k->il = 2 * (int)k->base.s[CS_LOAD_INDEX] + 1;
    k->fe = k->base.s[CS_ENGINE_FACTOR];
    k->fl = k->base.s[CS_LOAD_FACTOR];
    *count = (int)k->base.s[CS_ORDERS];
    return 1;
}

static int chain_fits(const Chain *k, int count)
{
    return !(k->n2 < 2 || k->n2 > CHAIN_MAX_STATES || k->n2 % 2 || k->ie >= k->n2
             || k->il >= k->n2 || k->ie < 0 || k->il < 0 || count < 0
             || k->base.s[CS_MAX_MULTIPLE] < 0
             || k->base.s[CS_MAX_MULTIPLE] > CHAIN_MAX_MULTIPLE);
}

static int chain_buffers(Chain *k, Buffer *b, PyObject *oz, PyObject *omats, PyObject *omap,
                         PyObject *oorders, PyObject *omodes, PyObject *ovalues,
                         PyObject *oends, int count)
{
    Py_ssize_t n2 = k->n2;
    if (!get(oz, &b[0], n2 + 2, 1, "z", "d")
        || !get(omats, &b[1], 5 * n2 * n2 + 14 * n2 + 2, 0, "matrices", "d")
        || !get(omap, &b[3], 5, 0, "engine_map", "d")
        || !get(oorders, &b[4], (Py_ssize_t)count * O_STRIDE, 0, "orders", "d")
        || !get(omodes, &b[5], 0, 0, "modes", "b")
        || !get(ovalues, &b[6], 0, 0, "values", "d")
        || !get(oends, &b[7], 0, 0, "ends", "q"))
        return 0;
    k->base.z = b[0].view.buf;
    k->base.m = b[1].view.buf;
    k->base.map = b[3].view.buf;
    k->base.map_points = (b[3].view.len / (Py_ssize_t)sizeof(double) + 1) / 3;
    k->orders = b[4].view.buf;
    k->base.modes = b[5].view.buf;
    k->base.values = b[6].view.buf;
    return 1;
}

static int chain_schedule(Chain *k, Buffer *b, PyObject *oout, Py_ssize_t every,
                          Py_ssize_t *cycles, const long long **ends)
{
    *cycles = b[7].view.len / (Py_ssize_t)sizeof(long long);
    *ends = b[7].view.buf;
    if (every < 0) {
        PyErr_SetString(PyExc_ValueError, "every must be >= 0");
        return 0;
    }
    if (b[5].view.len < *cycles || b[6].view.len / (Py_ssize_t)sizeof(double) < *cycles) {
        PyErr_SetString(PyExc_ValueError, "modes/values: fewer than the cycles in ends");
        return 0;
    }
    if (!held_fits(k, b[6].view.len / (Py_ssize_t)sizeof(double), *cycles))
        return 0;
    for (Py_ssize_t c = 0; c < *cycles; c++)
        if ((*ends)[c] < (c ? (*ends)[c - 1] : 0)) {
            PyErr_SetString(PyExc_ValueError, "ends must be non-negative and non-decreasing");
            return 0;
        }
    if (oout != Py_None) {
        if (!get(oout, &b[8], 0, 1, "out", "d"))
            return 0;
        k->base.out = b[8].view.buf;
        k->base.rows = b[8].view.len / (Py_ssize_t)sizeof(double) / (k->n2 + 2);
    }
    return 1;
}

PyDoc_STRVAR(advance_chain_doc,
"advance_chain(z, matrices, scalars, engine_map, orders, modes, values, ends, out, every)\n\n"
"advance() for a described chain (chain_step.py): z holds 2n states, Mg and Tload;\n"
"matrices the chain's StepMatrices packed by kernel.pack_chain; scalars the CS_*\n"
"layout. Returns the cycles done.");

static PyObject *advance_chain(PyObject *self, PyObject *args)
{
    PyObject *oz, *omats, *oscalars, *omap, *oorders, *omodes, *ovalues, *oends, *oout;
    Py_ssize_t every;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOn", &oz, &omats, &oscalars, &omap, &oorders,
                          &omodes, &ovalues, &oends, &oout, &every))
        return NULL;
    Buffer b[9];
    memset(b, 0, sizeof(b));
    Chain k;
    memset(&k, 0, sizeof(k));
    PyObject *result = NULL;
    int count;
    if (!chain_scalars(&k, b, oscalars, &count))
        goto done;
    if (!chain_fits(&k, count)) {
        PyErr_SetString(PyExc_ValueError, "scalars: a chain of 1 to 32 coordinates");
        goto done;
    }
    Py_ssize_t cycles;
    const long long *ends;
    if (!chain_buffers(&k, b, oz, omats, omap, oorders, omodes, ovalues, oends, count)
        || !chain_schedule(&k, b, oout, every, &cycles, &ends))
        goto done;
    k.base.s[S_FAULT] = 0.0;
    Py_ssize_t cycles_done;
    if (cycles && ends[cycles - 1] >= RELEASE_GIL_STEPS) {
        Py_BEGIN_ALLOW_THREADS
        cycles_done = chain_run(&k, ends, cycles, every);
        Py_END_ALLOW_THREADS
    } else {
        cycles_done = chain_run(&k, ends, cycles, every);
    }
    result = PyLong_FromSsize_t(cycles_done);
done:
    release(b, 9);
    return result;
}
#endif  /* DRIVETRAIN_KERNEL_NO_PYTHON */

/* ---------------------------------------------------------------------------
 * A chain with pendulum absorbers (pendulum_step.py): chain_step's
 * collocation with each pendulum's reaction P one more stage torque, the
 * swings by RK4 sub-steps against the host's speed quartic. The pendulums
 * buffer: the PH_* header, PD_STRIDE numbers a pendulum, then their weights
 * (count x 2 x n2), stage weights (count x 2 x 2 x n2), the quartic's map
 * (5 x 5) and the three intervals of the step (kernel.pack_pendulums).
 */
enum { PH_COUNT, PH_H, PH_PHASE, PH_MAX_SUBSTEPS, PH_SIZE };
enum {
    PD_COORDINATE, PD_FACTOR, PD_PER_MASS, PD_RATIO, PD_SWING_INERTIA, PD_HOST_INERTIA,
    PD_DAMPING, PD_TRAVEL, PD_STOP_STIFFNESS, PD_STRIDE
};
#define MAX_PENDULUMS 8

typedef struct {
    const double *e;            /* the rows, PD_STRIDE a pendulum */
    const double *weights, *stage_weights, *poly, *intervals;
    double *w;                  /* (count, 2): swing and its speed */
    double h, phase;
    int count, max_substeps;
} Pendulums;

/* PendulumAbsorber.internal: damping and the stops on the swing. */
static inline double pd_internal(const double *e, double swing, double rate)
{
    double excess = fabs(swing) - e[PD_TRAVEL];
    double stop = excess > 0.0 ? copysign(e[PD_STOP_STIFFNESS] * excess, swing) : 0.0;
    return e[PD_DAMPING] * rate + stop;
}

/*
 * PendulumAbsorber.swing_acceleration, s and c the sin and cos of the swing
 * (one sincos call for both: glibc's sincos is its sin and cos, the same
 * numbers). They are taken, not computed, so that one call serves all that
 * need them at the same swing: the sub-step's first stage, the reaction at a
 * Gauss point and its θ'' term (pd_swing).
 */
static inline double pd_swing_acceleration_sc(const double *e, double s, double c,
                                              double swing, double rate, double speed,
                                              double acceleration)
{
    double rho = e[PD_RATIO];
    return -(1.0 + rho * c) * acceleration - rho * speed * speed * s
        - pd_internal(e, swing, rate) / e[PD_SWING_INERTIA];
}

/* PendulumAbsorber.swing_acceleration. */
static inline double pd_swing_acceleration(const double *e, double swing, double rate,
                                           double speed, double acceleration)
{
    double s, c;
    sincos(swing, &s, &c);
    return pd_swing_acceleration_sc(e, s, c, swing, rate, speed, acceleration);
}

/* PendulumAbsorber.free_torque, s and c the swing's sin and cos. */
static inline double pd_free_torque_sc(const double *e, double s, double c, double swing,
                                       double rate, double speed)
{
    double rho = e[PD_RATIO], mr2 = e[PD_SWING_INERTIA];
    return mr2 * (1.0 + rho * c)
        * (rho * speed * speed * s + pd_internal(e, swing, rate) / mr2)
        + mr2 * rho * s * (2.0 * speed * rate + rate * rate);
}

/* Row r of an n2 x n2 matrix times x. */
static inline double pd_dot(const double *e, int n2, int r, const double *x)
{
    const double *er = e + (Py_ssize_t)n2 * r;
    double sum = 0.0;
    for (int j = 0; j < n2; j++)
        sum += er[j] * x[j];
    return sum;
}

/* Row r of A·x + B·u. */
static inline double pd_acceleration(const double *a, const double *b, int n2, int r,
                                     const double *x, const double u[2])
{
    return pd_dot(a, n2, r, x) + (b[2 * r] * u[0] + b[2 * r + 1] * u[1]);
}

/* PendulumAbsorber.host_inertia, s the swing's sin. */
static inline double pd_host_inertia_s(const double *e, double s)
{
    return e[PD_HOST_INERTIA] * s * s;
}

/* pendulum_step._horner: the quartic and its derivative at s. */
static inline void pd_horner(const double c[5], double s, double *v, double *a)
{
    *v = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * c[4])));
    *a = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4])));
}

/*
 * pendulum_step.swing: (φ, φ', θ', θ'', sin φ, cos φ) at c1 h, c2 h and h
 * (sin and cos at the two Gauss points only). The same numbers with fewer
 * calls: a sub-step's first stage is at the swing and host speed the last
 * one ended on, so it takes that end's sincos and quartic; the step's first
 * stage is the same in every fixed-point pass (the start, the quartic's
 * value and slope at 0 are θ'(0) and h·θ''(0)): *first holds it, evaluated
 * in the first pass (*have set then). start_sc: sin and cos of the start.
 */
static void pd_swing(const Pendulums *pd, const double *e, const double start[2],
                     const double start_sc[2], const double c[5], const int counts[3],
                     double *first, int *have, double ends[3][6])
{
    double phi = start[0], rate = start[1], s = 0.0, h = pd->h, v, a;
    double sn = start_sc[0], cn = start_sc[1];
    pd_horner(c, s, &v, &a);
    for (int j = 0; j < 3; j++) {
        double ds = pd->intervals[j] / counts[j], dt = ds * h;
        for (int i = 0; i < counts[j]; i++) {
            double k1p = rate, k1v;
            if (j == 0 && i == 0) {
                if (!*have) {
                    *first = pd_swing_acceleration_sc(e, sn, cn, phi, rate, v, a / h);
                    *have = 1;
                }
                k1v = *first;
            } else {
                k1v = pd_swing_acceleration_sc(e, sn, cn, phi, rate, v, a / h);
            }
            pd_horner(c, s + 0.5 * ds, &v, &a);
            double k2p = rate + 0.5 * dt * k1v;
            double k2v = pd_swing_acceleration(e, phi + 0.5 * dt * k1p, k2p, v, a / h);
            double k3p = rate + 0.5 * dt * k2v;
            double k3v = pd_swing_acceleration(e, phi + 0.5 * dt * k2p, k3p, v, a / h);
            pd_horner(c, s + ds, &v, &a);
            double k4p = rate + dt * k3v;
            double k4v = pd_swing_acceleration(e, phi + dt * k3p, k4p, v, a / h);
            phi += dt / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p);
            rate += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            s += ds;
            /* v and a: the quartic at s + ds before the sum, at s now. */
            if (j < 2 || i + 1 < counts[j])
                sincos(phi, &sn, &cn);
        }
        ends[j][0] = phi;
        ends[j][1] = rate;
        ends[j][2] = v;
        ends[j][3] = a / h;
        ends[j][4] = sn;
        ends[j][5] = cn;
    }
}

/* pendulum_step.substeps. */
static void pd_substeps(const Pendulums *pd, const double *e, const double w[2], double speed,
                        int counts[3])
{
    double rate = e[PD_RATIO] * speed * speed;
    if (fabs(w[0]) + fabs(w[1]) * pd->h >= e[PD_TRAVEL])
        rate += e[PD_STOP_STIFFNESS] / e[PD_SWING_INERTIA];
    double omega_h = sqrt(rate) * pd->h / pd->phase;
    for (int j = 0; j < 3; j++) {
        double n = ceil(pd->intervals[j] * omega_h);
        counts[j] = n < 1.0 ? 1 : n > pd->max_substeps ? pd->max_substeps : (int)n;
    }
}

/*
 * pendulum_step.host_accelerations at the chain's state x with inputs u (a, b:
 * A and B): each pendulum's host speed θ', the sin and cos of its swing, its
 * host's θ'' (J·θ'' = T + τ − m R² sin²φ·θ'' solved exactly, the pendulums on
 * one host added up) and its reaction P on the host.
 */
static void pd_reactions(const Pendulums *pd, const double *a, const double *b, int n2,
                         const double *x, const double u[2], double *speeds, double (*sc)[2],
                         double *acc, double *p)
{
    double free_tau[MAX_PENDULUMS], top[CHAIN_MAX_STATES / 2], bottom[CHAIN_MAX_STATES / 2];
    int seen[CHAIN_MAX_STATES / 2] = {0};
    for (int j = 0; j < pd->count; j++) {
        const double *e = pd->e + PD_STRIDE * j;
        int c = (int)e[PD_COORDINATE], host = 2 * c + 1;
        speeds[j] = e[PD_FACTOR] * x[host];
        sincos(pd->w[2 * j], &sc[j][0], &sc[j][1]);
        free_tau[j] = pd_free_torque_sc(e, sc[j][0], sc[j][1], pd->w[2 * j], pd->w[2 * j + 1],
                                        speeds[j]);
        if (!seen[c]) {
            seen[c] = 1;
            top[c] = pd_acceleration(a, b, n2, host, x, u);
            bottom[c] = 1.0;
        }
        top[c] += e[PD_PER_MASS] * free_tau[j];
        bottom[c] += e[PD_PER_MASS] * e[PD_FACTOR] * pd_host_inertia_s(e, sc[j][0]);
    }
    for (int j = 0; j < pd->count; j++) {
        const double *e = pd->e + PD_STRIDE * j;
        int c = (int)e[PD_COORDINATE];
        acc[j] = e[PD_FACTOR] * top[c] / bottom[c];
        p[j] = free_tau[j] - pd_host_inertia_s(e, sc[j][0]) * acc[j];
    }
}

/* One step of pendulum_step.step. */
static void pendulum_chain_step(Chain *k, Pendulums *pd)
{
    double *z = k->base.z;
    const double *m = k->base.m;
    int n2 = k->n2, ie = k->ie, il = k->il, count = pd->count;
    Py_ssize_t q = (Py_ssize_t)n2 * n2;
    const double *expm = m, *weights = m + q, *stage_expm = weights + 4 * n2;
    const double *stage_weights = stage_expm + 2 * q, *a = stage_weights + 8 * n2;
    const double *b = a + q, *tau = b + 2 * n2;
    double x[CHAIN_MAX_STATES], u[2][2], u0[2];
    double fe = k->fe, fl = k->fl, h = pd->h;
    memcpy(x, z, n2 * sizeof(double));
    double start = fe * x[ie];
    double unit = k->base.s[CS_UNIT], theta = unit * (start + k->base.s[CS_CRANK_OFFSET]);
    Phase at_start = {start, cos(theta), sin(theta)};
    Phase half[2] = {at_start, at_start};
    u0[0] = z[n2] + excitation(k, &at_start, start, fe * x[ie + 1], z[n2]);
    u0[1] = -z[n2 + 1];
    /* The accelerations without the pendulums, A·x + B·u0 at the rows wanted. */
    double acc_e = pd_acceleration(a, b, n2, ie + 1, x, u0);
    double acc_l = pd_acceleration(a, b, n2, il, x, u0);
    int host[MAX_PENDULUMS];
    double speeds[MAX_PENDULUMS], start_acc[MAX_PENDULUMS], p[MAX_PENDULUMS][2];
    double start_sc[MAX_PENDULUMS][2], first[MAX_PENDULUMS], p0[MAX_PENDULUMS];
    int have[MAX_PENDULUMS] = {0};
    pd_reactions(pd, a, b, n2, x, u0, speeds, start_sc, start_acc, p0);
    for (int j = 0; j < count; j++) {
        host[j] = 2 * (int)pd->e[PD_STRIDE * j + PD_COORDINATE] + 1;
        p[j][0] = p[j][1] = p0[j];
    }
    for (int j = 0; j < count; j++) {
        double add = pd->e[PD_STRIDE * j + PD_PER_MASS] * p[j][0];
        if (host[j] == ie + 1)
            acc_e += add;
        if (host[j] == il)
            acc_l += add;
    }
    int counts[MAX_PENDULUMS][3];
    for (int j = 0; j < count; j++)
        pd_substeps(pd, pd->e + PD_STRIDE * j, pd->w + 2 * j, speeds[j], counts[j]);
    for (int i = 0; i < 2; i++) {
        double t = tau[i];
        chain_torques(k, &half[i], fe * (x[ie] + x[ie + 1] * t + 0.5 * acc_e * t * t),
                      fe * (x[ie + 1] + acc_e * t), fl * (x[il] + acc_l * t), u[i]);
    }
    /* The free motion's part of the stage states and of the hosts' end speeds. */
    const int rows[3] = {ie, ie + 1, il};
    double free[2][3], free_host[2][MAX_PENDULUMS], free_end[MAX_PENDULUMS];
    for (int i = 0; i < 2; i++) {
        for (int r = 0; r < 3; r++)
            free[i][r] = pd_dot(stage_expm + q * i, n2, rows[r], x);
        for (int j = 0; j < count; j++)
            free_host[i][j] = pd_dot(stage_expm + q * i, n2, host[j], x);
    }
    for (int j = 0; j < count; j++)
        free_end[j] = pd_dot(expm, n2, host[j], x);
    double ends[MAX_PENDULUMS][3][6];
    for (int it = 0; it < ITERATIONS; it++) {
        double stage[2][3], stage_host[2][MAX_PENDULUMS], end_host[MAX_PENDULUMS];
        for (int i = 0; i < 2; i++) {
            const double *w0 = stage_weights + 4 * n2 * i, *w1 = w0 + 2 * n2;
            for (int r = 0; r < 3 + count; r++) {
                int row = r < 3 ? rows[r] : host[r - 3];
                double v = ((w0[2 * row] * u[0][0] + w0[2 * row + 1] * u[0][1])
                            + (w1[2 * row] * u[1][0] + w1[2 * row + 1] * u[1][1]));
                for (int j = 0; j < count; j++) {
                    const double *sw = pd->stage_weights + (Py_ssize_t)4 * n2 * j
                        + (Py_ssize_t)2 * n2 * i;
                    v += sw[row] * p[j][0] + sw[n2 + row] * p[j][1];
                }
                if (r < 3)
                    stage[i][r] = free[i][r] + v;
                else
                    stage_host[i][r - 3] = free_host[i][r - 3] + v;
            }
        }
        for (int r = 0; r < count; r++) {
            int row = host[r];
            const double *w0 = weights, *w1 = weights + 2 * n2;
            double v = ((w0[2 * row] * u[0][0] + w0[2 * row + 1] * u[0][1])
                        + (w1[2 * row] * u[1][0] + w1[2 * row + 1] * u[1][1]));
            for (int j = 0; j < count; j++) {
                const double *pw = pd->weights + (Py_ssize_t)2 * n2 * j;
                v += pw[row] * p[j][0] + pw[n2 + row] * p[j][1];
            }
            end_host[r] = free_end[r] + v;
        }
        for (int i = 0; i < 2; i++)
            chain_torques(k, &half[i], fe * stage[i][0], fe * stage[i][1], fl * stage[i][2],
                          u[i]);
        for (int j = 0; j < count; j++) {
            const double *e = pd->e + PD_STRIDE * j;
            double f = e[PD_FACTOR];
            double data[5] = {speeds[j], h * start_acc[j], f * stage_host[0][j],
                              f * stage_host[1][j], f * end_host[j]};
            double coefficients[5];
            for (int r = 0; r < 5; r++) {
                double c = 0.0;
                for (int col = 0; col < 5; col++)
                    c += pd->poly[5 * r + col] * data[col];
                coefficients[r] = c;
            }
            pd_swing(pd, e, pd->w + 2 * j, start_sc[j], coefficients, counts[j], &first[j],
                     &have[j], ends[j]);
            for (int i = 0; i < 2; i++) {
                const double *g = ends[j][i];
                p[j][i] = pd_free_torque_sc(e, g[4], g[5], g[0], g[1], g[2])
                    - pd_host_inertia_s(e, g[4]) * g[3];
            }
        }
    }
    const double *expm_t = tau + 2, *w0 = weights, *w1 = weights + 2 * n2;
    double sum[CHAIN_MAX_STATES];
    for (int r = 0; r < n2; r++) {
        sum[r] = (w0[2 * r] * u[0][0] + w0[2 * r + 1] * u[0][1])
            + (w1[2 * r] * u[1][0] + w1[2 * r + 1] * u[1][1]);
        for (int j = 0; j < count; j++) {
            const double *pw = pd->weights + (Py_ssize_t)2 * n2 * j;
            sum[r] += pw[r] * p[j][0] + pw[n2 + r] * p[j][1];
        }
    }
    for (int j = 0; j < n2; j++) {
        const double *column = expm_t + (Py_ssize_t)n2 * j;
        double xj = x[j];
        for (int r = 0; r < n2; r++)
            sum[r] += column[r] * xj;
    }
    memcpy(z, sum, n2 * sizeof(double));
    z[n2] = engine_torque(&k->base, fe * z[ie + 1]);
    z[n2 + 1] = load_torque(k->base.s, fl * z[il]);
    for (int j = 0; j < count; j++) {
        pd->w[2 * j] = ends[j][2][0];
        pd->w[2 * j + 1] = ends[j][2][1];
    }
}

/* chain_run with the pendulums: their states' rows in wout beside z's. */
static Py_ssize_t pendulum_chain_run(Chain *k, Pendulums *pd, double *wout,
                                     const long long *ends, Py_ssize_t cycles, Py_ssize_t every)
{
    Kernel *b = &k->base;
    double *s = b->s;
    int size = k->n2 + 2, wsize = 2 * pd->count;
    long long i = 0;
    Py_ssize_t to_row = every, row_index = 0;
    for (Py_ssize_t c = 0; c < cycles; c++) {
        s[S_ENGINE_KIND] = b->modes[c];
        s[S_ENGINE_VALUE] = b->values[c];
        held_at_start(k, cycles, c);
        b->z[k->n2] = engine_torque(b, k->fe * b->z[k->ie + 1]);
        for (; i < ends[c]; i++) {
            pendulum_chain_step(k, pd);
            if (every > 0 && --to_row == 0) {
                to_row = every;
                if (b->out != NULL && row_index < b->rows) {
                    memcpy(b->out + size * row_index, b->z, size * sizeof(double));
                    memcpy(wout + wsize * row_index, pd->w, wsize * sizeof(double));
                }
                row_index++;
            }
        }
        if (every == 0 && b->out != NULL && c < b->rows) {
            memcpy(b->out + size * c, b->z, size * sizeof(double));
            memcpy(wout + wsize * c, pd->w, wsize * sizeof(double));
        }
        if (!chain_finite(b->z, size) || !chain_finite(pd->w, wsize)) {
            s[S_FAULT] = 1.0;
            return c + 1;
        }
    }
    return cycles;
}

#ifndef DRIVETRAIN_KERNEL_NO_PYTHON
PyDoc_STRVAR(advance_pendulum_chain_doc,
"advance_pendulum_chain(z, matrices, scalars, engine_map, orders, modes, values, ends, out,\n"
"                       every, w, pendulums, wout)\n\n"
"advance_chain() for a chain with pendulum absorbers (pendulum_step.py): w their\n"
"(count, 2) states, advanced in place; pendulums packed by kernel.pack_pendulums;\n"
"wout (rows, count, 2) beside out (None with it). Returns the cycles done.");

static PyObject *advance_pendulum_chain(PyObject *self, PyObject *args)
{
    PyObject *oz, *omats, *oscalars, *omap, *oorders, *omodes, *ovalues, *oends, *oout;
    PyObject *ow, *opend, *owout;
    Py_ssize_t every;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOnOOO", &oz, &omats, &oscalars, &omap, &oorders,
                          &omodes, &ovalues, &oends, &oout, &every, &ow, &opend, &owout))
        return NULL;
    Buffer b[12];
    memset(b, 0, sizeof(b));
    Chain k;
    memset(&k, 0, sizeof(k));
    Pendulums pd;
    memset(&pd, 0, sizeof(pd));
    PyObject *result = NULL;
    int count;
    if (!chain_scalars(&k, b, oscalars, &count)
        || !get(opend, &b[9], PH_SIZE, 0, "pendulums", "d"))
        goto done;
    const double *ph = b[9].view.buf;
    pd.count = (int)ph[PH_COUNT];
    if (!chain_fits(&k, count)
        || pd.count < 1 || pd.count > MAX_PENDULUMS || !(ph[PH_H] > 0.0)
        || !(ph[PH_PHASE] > 0.0) || ph[PH_MAX_SUBSTEPS] < 1.0) {
        PyErr_SetString(PyExc_ValueError,
                        "scalars/pendulums: a chain of 1 to 32 coordinates, 1 to 8 pendulums");
        goto done;
    }
    Py_ssize_t n2 = k.n2, np_ = pd.count;
    if (!chain_buffers(&k, b, oz, omats, omap, oorders, omodes, ovalues, oends, count)
        || !get(ow, &b[10], 2 * np_, 1, "w", "d"))
        goto done;
    if (b[9].view.len / (Py_ssize_t)sizeof(double)
        < PH_SIZE + np_ * PD_STRIDE + 6 * np_ * n2 + 28) {
        PyErr_SetString(PyExc_ValueError, "pendulums: shorter than its layout");
        goto done;
    }
    pd.e = ph + PH_SIZE;
    pd.weights = pd.e + np_ * PD_STRIDE;
    pd.stage_weights = pd.weights + 2 * np_ * n2;
    pd.poly = pd.stage_weights + 4 * np_ * n2;
    pd.intervals = pd.poly + 25;
    pd.w = b[10].view.buf;
    pd.h = ph[PH_H];
    pd.phase = ph[PH_PHASE];
    pd.max_substeps = (int)ph[PH_MAX_SUBSTEPS];
    for (int j = 0; j < pd.count; j++) {
        double c = pd.e[PD_STRIDE * j + PD_COORDINATE];
        if (!(c >= 0.0 && 2.0 * c + 1.0 < (double)n2)) {
            PyErr_SetString(PyExc_ValueError, "pendulums: a host coordinate out of the chain");
            goto done;
        }
    }
    Py_ssize_t cycles;
    const long long *ends;
    if (!chain_schedule(&k, b, oout, every, &cycles, &ends))
        goto done;
    double *wout = NULL;
    if (oout != Py_None) {
        if (!get(owout, &b[11], k.base.rows * 2 * np_, 1, "wout", "d"))
            goto done;
        wout = b[11].view.buf;
    }
    k.base.s[S_FAULT] = 0.0;
    Py_ssize_t cycles_done;
    if (cycles && ends[cycles - 1] >= RELEASE_GIL_STEPS) {
        Py_BEGIN_ALLOW_THREADS
        cycles_done = pendulum_chain_run(&k, &pd, wout, ends, cycles, every);
        Py_END_ALLOW_THREADS
    } else {
        cycles_done = pendulum_chain_run(&k, &pd, wout, ends, cycles, every);
    }
    result = PyLong_FromSsize_t(cycles_done);
done:
    release(b, 12);
    return result;
}

static PyMethodDef methods[] = {
    {"advance", advance, METH_VARARGS, advance_doc},
    {"advance_chain", advance_chain, METH_VARARGS, advance_chain_doc},
    {"advance_pendulum_chain", advance_pendulum_chain, METH_VARARGS,
     advance_pendulum_chain_doc},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernel",
    "The compiled per-step kernel of simulator.py (see kernel.py).", -1, methods
};

PyMODINIT_FUNC PyInit__kernel(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && (PyModule_AddIntConstant(m, "SCALARS", S_SIZE) < 0
                      || PyModule_AddIntConstant(m, "MATRICES", M_SIZE) < 0
                      || PyModule_AddIntConstant(m, "ITERATIONS", ITERATIONS) < 0
                      || PyModule_AddIntConstant(m, "CHAIN_SCALARS", CS_SIZE) < 0
                      || PyModule_AddIntConstant(m, "CHAIN_MAX_STATES", CHAIN_MAX_STATES) < 0
                      || PyModule_AddIntConstant(m, "ORDER_STRIDE", O_STRIDE) < 0
                      || PyModule_AddIntConstant(m, "PENDULUM_STRIDE", PD_STRIDE) < 0)) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
#endif  /* DRIVETRAIN_KERNEL_NO_PYTHON */
