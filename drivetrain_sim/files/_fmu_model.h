/*
 * The drivetrain as a co-simulation FMU, what FMI 2.0 and 3.0 share (files/fmu.py
 * builds it; _fmu2.c and _fmu3.c are the two APIs around this).
 *
 * The step is the compiled kernel's own code: _kernel.c is included with its
 * Python glue left out (DRIVETRAIN_KERNEL_NO_PYTHON), and a doStep is one
 * call of its run() (the paper's three-mass car, advance), chain_run() (a
 * described drivetrain, advance_chain) or pendulum_chain_run() (one with
 * pendulum absorbers, advance_pendulum_chain) of one cycle of held inputs:
 * the arithmetic of `drivetrain-sim simulate`. What the model is (matrices,
 * scalars, engine map, orders, pendulums, start state, the variables) comes
 * from the generated model_data.h. See docs/fmu.md.
 */
#define DRIVETRAIN_KERNEL_NO_PYTHON
#include "_kernel.c"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef struct {
    int causality, role, index;
    double start, k, d, low, high;
    const char *name;
} RealVariable;
typedef struct {
    int causality, start;
    const char *name;
} BooleanVariable;
typedef struct {
    const char *start, *name;
} StringVariable;

enum { C_PARAMETER, C_INPUT, C_OUTPUT };
/* What a parameter does (files/fmu.py keeps the same order). */
enum {
    P_BAKED, P_SCALAR, P_ORDER, P_ORDER_PHASE, P_ROAD, P_MAP_SPEED, P_MAP_TORQUE, P_START,
    P_PENDULUM
};
/* What an output is. */
enum {
    Y_ANGLE, Y_SPEED, Y_SPRING, Y_ENGINE_TORQUE, Y_LOAD_TORQUE, Y_VEHICLE_SPEED, Y_SWING,
    Y_SWING_SPEED, Y_PENDULUM_TORQUE
};
/* A pendulum absorber's quantities (fmu.PENDULUM_QUANTITIES), PQ_SIZE a pendulum. */
enum { PQ_ORDER, PQ_MASS, PQ_LENGTH, PQ_DAMPING, PQ_TRAVEL, PQ_STOP_STIFFNESS, PQ_SIZE };
enum { ROAD_MASS, ROAD_ROLLING, ROAD_DRAG, ROAD_AIR, ROAD_RADIUS, ROAD_RATIO, ROAD_GRADE,
       ROAD_SIZE };
#define STANDARD_GRAVITY 9.80665   /* model.STANDARD_GRAVITY */
#define ROLLING_RAMP 0.5           /* loads._ROLLING_RAMP */

#include "model_data.h"

#define MAP_SIZE (3 * MODEL_MAP_POINTS - 1)
/* The pendulums' swings (φ, φ' each) and their rows of kernel.pack_pendulums (one if none). */
#define SWINGS (MODEL_PENDULUMS ? 2 * MODEL_PENDULUMS : 1)
#define PENDULUM_ROWS (MODEL_PENDULUMS ? PD_STRIDE * MODEL_PENDULUMS : 1)

/* Everything a snapshot (an FMU state) holds. */
typedef struct {
    double z[MODEL_STATE], s[MODEL_SCALARS], map[MAP_SIZE], orders[MODEL_ORDERS_SIZE];
    double w[SWINGS], pendulums[PENDULUM_ROWS];
    double reals[MODEL_REALS];
    int booleans[MODEL_BOOLEANS];
    double start_time;
    long long steps;
    int phase;                   /* 0 instantiated, 1 initialization, 2 stepping, 3 terminated */
} State;

/* The status codes of both standards (fmi2Status and fmi3Status agree). */
enum { STATUS_OK = 0, STATUS_WARNING = 1, STATUS_ERROR = 3 };

struct Instance;
/* The API's logger: a log line of the instance. */
typedef void (*LogLine)(struct Instance *in, int status, const char *category, const char *text);

typedef struct Instance {
    State st;
    LogLine log;
    void *environment;           /* the API's callbacks, for log() */
    char name[128];
    int logging;
    /* Where the variables the FMU reads itself are among the reals. */
    int throttle, torque, speed, mean_torque, road[ROAD_SIZE];
    int use_torque;
} Instance;

static void say(Instance *in, int status, const char *category, const char *format, ...)
{
    char text[512];
    va_list args;
    if (in->log == NULL || (status == STATUS_OK && !in->logging))
        return;
    va_start(args, format);
    vsnprintf(text, sizeof(text), format, args);
    va_end(args);
    in->log(in, status, category, text);
}

/* A number as short as it reads back exactly (0.6, not 0.59999999999999998). */
static const char *shortest(char *text, size_t size, double x)
{
    for (int digits = 6; digits <= 17; digits++) {
        snprintf(text, size, "%.*g", digits, x);
        if (!isfinite(x) || strtod(text, NULL) == x)
            break;
    }
    return text;
}

static int find_real(const char *name)
{
    for (int i = 0; i < MODEL_REALS; i++)
        if (strcmp(REALS[i].name, name) == 0)
            return i;
    return -1;
}

/* kernel.Kernel.set_load: the road load's scalars from its parameters. */
static void road(Instance *in)
{
    double *s = in->st.s, *r = in->st.reals;
    if ((int)s[S_LOAD_KIND] != LOAD_ROAD || in->road[ROAD_MASS] < 0)
        return;
    double weight = r[in->road[ROAD_MASS]] * STANDARD_GRAVITY;
    double grade = r[in->road[ROAD_GRADE]];
    s[S_ROLLING] = weight * r[in->road[ROAD_ROLLING]] * cos(grade);
    s[S_CLIMBING] = weight * sin(grade);
    s[S_AERO] = 0.5 * r[in->road[ROAD_AIR]] * r[in->road[ROAD_DRAG]];
    s[S_RATIO] = r[in->road[ROAD_RADIUS]] / r[in->road[ROAD_RATIO]];
    s[S_RAMP] = ROLLING_RAMP;
}

/* kernel.Kernel.set_map: speeds in rpm, torques, slopes; 0 if the speeds do not increase. */
static int engine_map(Instance *in)
{
    double speeds[MODEL_MAP_POINTS], torques[MODEL_MAP_POINTS];
    for (int i = 0; i < MODEL_REALS; i++) {
        /* A role is a P_* code for a parameter only (an output's Y_* shares the numbers). */
        if (REALS[i].causality != C_PARAMETER)
            continue;
        if (REALS[i].role == P_MAP_SPEED)
            speeds[REALS[i].index] = in->st.reals[i] / (M_PI / 30.0);
        else if (REALS[i].role == P_MAP_TORQUE)
            torques[REALS[i].index] = in->st.reals[i];
    }
    for (int j = 0; j + 1 < MODEL_MAP_POINTS; j++)
        if (!(speeds[j + 1] > speeds[j]))
            return 0;
    double *m = in->st.map;
    for (int j = 0; j < MODEL_MAP_POINTS; j++) {
        m[j] = speeds[j];
        m[MODEL_MAP_POINTS + j] = torques[j];
    }
    for (int j = 0; j + 1 < MODEL_MAP_POINTS; j++)
        m[2 * MODEL_MAP_POINTS + j] = (torques[j + 1] - torques[j]) / (speeds[j + 1] - speeds[j]);
    return 1;
}

/*
 * kernel.pack_pendulums' row of pendulum j from its quantities among the reals
 * (the host's coordinate, factor and 1/M are the build's): PendulumAbsorber's
 * ratio, swing_inertia and m·pivot_radius**2 in the same operations.
 */
static void pendulum_row(Instance *in, int j)
{
    double q[PQ_SIZE];
    for (int i = 0; i < MODEL_REALS; i++)
        if (REALS[i].causality == C_PARAMETER && REALS[i].role == P_PENDULUM
            && REALS[i].index / PQ_SIZE == j)
            q[REALS[i].index % PQ_SIZE] = in->st.reals[i];
    double *e = in->st.pendulums + PD_STRIDE * j, ratio = q[PQ_ORDER] * q[PQ_ORDER];
    e[PD_RATIO] = ratio;
    e[PD_SWING_INERTIA] = q[PQ_MASS] * q[PQ_LENGTH] * q[PQ_LENGTH];
    e[PD_HOST_INERTIA] = q[PQ_MASS] * pow(ratio * q[PQ_LENGTH], 2.0);
    e[PD_DAMPING] = q[PQ_DAMPING];
    e[PD_TRAVEL] = q[PQ_TRAVEL];
    e[PD_STOP_STIFFNESS] = q[PQ_STOP_STIFFNESS];
}

/* The kernel's view of this instance: its buffers, one cycle of the inputs held. */
typedef struct {
    Chain k;
    Pendulums pd;
    signed char mode;
    double value;
} View;

static void view(Instance *in, View *v)
{
    memset(v, 0, sizeof(*v));
    int torque_mode = in->st.booleans[in->use_torque];
    v->mode = torque_mode ? ENGINE_CONSTANT : ENGINE_THROTTLE;
    v->value = torque_mode ? in->st.reals[in->torque] : in->st.reals[in->throttle];
    Kernel *b = &v->k.base;
    b->z = in->st.z;
    b->s = in->st.s;
    b->m = BAKED_MATRICES;
    b->map = in->st.map;
    b->map_points = MODEL_MAP_POINTS;
    b->modes = &v->mode;
    b->values = &v->value;
    v->k.orders = in->st.orders;
    v->k.n2 = MODEL_STATE - 2;
    v->k.ie = 2 * MODEL_ENGINE_COORDINATE;
    v->k.il = 2 * MODEL_LOAD_COORDINATE + 1;
    v->k.fe = MODEL_ENGINE_FACTOR;
    v->k.fl = MODEL_LOAD_FACTOR;
#if MODEL_PENDULUMS
    /* As advance_pendulum_chain reads kernel.pack_pendulums' buffer; the rows are ours. */
    const double *ph = BAKED_PENDULUMS;
    Pendulums *pd = &v->pd;
    pd->count = MODEL_PENDULUMS;
    pd->e = in->st.pendulums;
    pd->weights = ph + PH_SIZE + PD_STRIDE * MODEL_PENDULUMS;
    pd->stage_weights = pd->weights + 2 * MODEL_PENDULUMS * (MODEL_STATE - 2);
    pd->poly = pd->stage_weights + 4 * MODEL_PENDULUMS * (MODEL_STATE - 2);
    pd->intervals = pd->poly + 25;
    pd->w = in->st.w;
    pd->h = ph[PH_H];
    pd->phase = ph[PH_PHASE];
    pd->max_substeps = (int)ph[PH_MAX_SUBSTEPS];
#endif
}

/* Advance `steps` physics steps with the inputs held; 0 where the state went non-finite. */
#if MODEL_EXACT
/*
 * The paper's time-invariant case (fixed ωe, a constant load, a constant Mg),
 * as Simulator.advance steps it: z[k+1] = expm(F·h)·z[k], exact, then
 * Simulator._after_steps (the absorber held while off, the unit oscillator
 * renormalized). simulate multiplies by the map's power of a cycle (numpy's
 * product, summed in its own order): the two agree to rounding.
 */
static int exact_steps(Instance *in, long long steps, double torque)
{
    double *z = in->st.z, *s = in->st.s;
    z[8] = torque;               /* Simulator.set_mean_torque */
    for (long long i = 0; i < steps; i++) {
        double next[N];
        for (int r = 0; r < N; r++) {
            double total = 0.0;
            for (int j = 0; j < N; j++)
                total += EXACT_STEP[N * r + j] * z[j];
            next[r] = total;
        }
        memcpy(z, next, sizeof(next));
    }
    s[S_STEPS] += (double)steps;
    if (s[S_ABSORBER] == 0.0) {
        z[4] = z[0];
        z[5] = z[1];
    }
    if (fmod(s[S_STEPS], RENORMALIZE_EVERY) < (double)steps) {
        double norm = hypot(z[6], z[7]);
        if (norm > 0.0) {
            z[6] /= norm;
            z[7] /= norm;
        }
    }
    return all_finite(z);
}
#endif

static int advance_steps(Instance *in, long long steps)
{
    View v;
    view(in, &v);
    long long ends[1] = {steps};
    in->st.s[S_FAULT] = 0.0;
#if MODEL_EXACT
    if (v.mode == ENGINE_CONSTANT)
        return exact_steps(in, steps, v.value);
#endif
#if MODEL_PENDULUMS
    pendulum_chain_run(&v.k, &v.pd, NULL, ends, 1, 0);
#elif MODEL_CHAIN
    chain_run(&v.k, ends, 1, 0);
#else
    run(&v.k.base, ends, 1, 0);
#endif
    return in->st.s[S_FAULT] == 0.0;
}

/* The load inertia's speed, as the outputs give it. */
static double inertia_value(const Instance *in, int inertia, int speed)
{
    double total = 0.0;
    for (int j = 0; j < MODEL_COORDINATES; j++) {
        double t = TRANSFORM[inertia * MODEL_COORDINATES + j];
        if (t != 0.0)
            total += t * in->st.z[2 * j + speed];
    }
    return total;
}

/* Te: Mg plus the excitation, the engine torque as the kernel's step takes it. */
static double engine_torque_output(Instance *in)
{
    const double *z = in->st.z;
#if MODEL_CHAIN
    View w;
    view(in, &w);
    double angle = MODEL_ENGINE_FACTOR * z[w.k.ie], speed = MODEL_ENGINE_FACTOR * z[w.k.ie + 1];
    double unit = in->st.s[CS_UNIT], theta = unit * (angle + in->st.s[CS_CRANK_OFFSET]);
    Phase p = {angle, cos(theta), sin(theta)};
    return z[MODEL_STATE - 2] + excitation(&w.k, &p, angle, speed, z[MODEL_STATE - 2]);
#else
    return z[8] + in->st.s[S_AMPLITUDE] * z[6];
#endif
}

#if MODEL_PENDULUMS
/*
 * The reaction P of pendulum j on its host at the present state
 * (ChainSimulator._pendulum_outputs): the kernel's pd_reactions with the
 * inputs (Te, −Tload), A and B where kernel.pack_chain puts them.
 */
static double pendulum_torque(Instance *in, int j)
{
    View v;
    view(in, &v);
    int n2 = MODEL_STATE - 2;
    const double *a = BAKED_MATRICES + 3 * n2 * n2 + 12 * n2, *b = a + n2 * n2;
    double u[2] = {engine_torque_output(in), -in->st.z[MODEL_STATE - 1]};
    double speeds[MODEL_PENDULUMS], sc[MODEL_PENDULUMS][2], acc[MODEL_PENDULUMS];
    double p[MODEL_PENDULUMS];
    pd_reactions(&v.pd, a, b, n2, in->st.z, u, speeds, sc, acc, p);
    return p[j];
}
#endif

static double output(Instance *in, const RealVariable *v)
{
    const double *z = in->st.z;
    switch (v->role) {
    case Y_ANGLE:
        return inertia_value(in, v->index, 0);
    case Y_SPEED:
        return inertia_value(in, v->index, 1);
    case Y_SPRING: {
        double twist = 0.0, rate = 0.0;
        for (int j = 0; j < MODEL_COORDINATES; j++) {
            double g = TWISTS[v->index * MODEL_COORDINATES + j];
            if (g != 0.0) {
                twist += g * z[2 * j];
                rate += g * z[2 * j + 1];
            }
        }
        return twist * v->k + rate * v->d;
    }
    case Y_ENGINE_TORQUE:
        return engine_torque_output(in);
    case Y_SWING:
        return in->st.w[2 * v->index];
    case Y_SWING_SPEED:
        return in->st.w[2 * v->index + 1];
#if MODEL_PENDULUMS
    case Y_PENDULUM_TORQUE:
        return pendulum_torque(in, v->index);
#endif
    case Y_LOAD_TORQUE:
        return z[MODEL_STATE - 1];
    case Y_VEHICLE_SPEED: {
        const double *r = in->st.reals;
        double speed = inertia_value(in, MODEL_LOAD_INERTIA, 1);
        return speed * r[in->road[ROAD_RADIUS]] / r[in->road[ROAD_RATIO]];
    }
    }
    return 0.0;
}

/* Mg and Tload at the present speeds (Simulator._refresh_load, ChainSimulator._refresh). */
static void refresh(Instance *in)
{
    View v;
    view(in, &v);
    double *z = in->st.z;
#if MODEL_CHAIN
    z[MODEL_STATE - 1] = load_torque(in->st.s, MODEL_LOAD_FACTOR * z[v.k.il]);
#else
    z[MODEL_STATE - 1] = load_torque(in->st.s, z[3]);
#endif
}

/* Everything as instantiated: the baked buffers and every variable at its start. */
static void start_values(Instance *in)
{
    State *st = &in->st;
    memcpy(st->z, BAKED_STATE, sizeof(st->z));
    memcpy(st->s, BAKED_SCALARS, sizeof(st->s));
    memcpy(st->map, BAKED_MAP, sizeof(st->map));
    memcpy(st->orders, BAKED_ORDERS, sizeof(st->orders));
    memcpy(st->w, BAKED_SWINGS, sizeof(st->w));
#if MODEL_PENDULUMS
    memcpy(st->pendulums, BAKED_PENDULUMS + PH_SIZE, sizeof(st->pendulums));
#endif
    for (int i = 0; i < MODEL_REALS; i++)
        st->reals[i] = REALS[i].start;
    for (int i = 0; i < MODEL_BOOLEANS; i++)
        st->booleans[i] = BOOLEANS[i].start;
    st->start_time = 0.0;
    st->steps = 0;
    st->phase = 0;
}

/*
 * The steady start (Runtime.reset, simulate_chain.drive): the baked state
 * where initial.speed and Mg are as baked, else the chain twisted by Mg at
 * that speed (the start is linear in both).
 */
static void steady_start(Instance *in)
{
    State *st = &in->st;
    double speed = st->reals[in->speed], mg = st->reals[in->mean_torque];
#if MODEL_CHAIN
    /* simulate_chain.drive twists the chain by the first input's Mg. */
    View v;
    view(in, &v);
    st->s[S_ENGINE_KIND] = v.mode;
    st->s[S_ENGINE_VALUE] = v.value;
    mg = engine_torque(&v.k.base, speed);
    for (int i = 0; i < MODEL_STATE - 2; i++)
        st->z[i] = mg * PER_TORQUE[i] + speed * PER_SPEED[i];
    st->s[CS_CRANK_OFFSET] = 0.0 - MODEL_ENGINE_FACTOR * st->z[v.k.ie];
    st->z[MODEL_STATE - 2] = engine_torque(&v.k.base, MODEL_ENGINE_FACTOR * st->z[v.k.ie + 1]);
    memcpy(st->w, BAKED_SWINGS, sizeof(st->w));   /* ChainSimulator.steady_start: at rest */
#else
    if (speed != REALS[in->speed].start || mg != REALS[in->mean_torque].start) {
        for (int i = 0; i < 6; i++)
            st->z[i] = mg * PER_TORQUE[i] + speed * PER_SPEED[i];
        st->z[6] = 1.0;
        st->z[7] = 0.0;
        st->z[8] = mg;
    } else {
        memcpy(st->z, BAKED_STATE, sizeof(st->z));
    }
    st->s[S_PHASE_OFFSET] = 0.0 - st->s[S_ORDER] * st->z[0];
#endif
    st->s[S_STEPS] = 0.0;
    refresh(in);
#if !MODEL_CHAIN
    if (speed == REALS[in->speed].start && mg == REALS[in->mean_torque].start)
        st->z[9] = BAKED_STATE[9];
#endif
}


/* Take one Real value, or refuse it with a log line (the FMU is left as it was). */
static int set_real(Instance *in, unsigned vr, double x)
{
    const RealVariable *v = &REALS[vr];
    if (v->causality == C_OUTPUT) {
        say(in, STATUS_ERROR, "logStatusError", "%s is an output: it cannot be set", v->name);
        return STATUS_ERROR;
    }
    char a[32], b[32], lo[32], hi[32];
    if (!isfinite(x) || (isfinite(v->low) && (x < v->low || x > v->high))) {
        if (isfinite(v->low))
            say(in, STATUS_ERROR, "logStatusError", "%s = %s is not allowed: it must be a finite "
                "number in [%s, %s]; it stays %s", v->name, shortest(a, 32, x),
                shortest(lo, 32, v->low), shortest(hi, 32, v->high),
                shortest(b, 32, in->st.reals[vr]));
        else
            say(in, STATUS_ERROR, "logStatusError", "%s = %s is not allowed: it must be a finite "
                "number; it stays %s", v->name, shortest(a, 32, x),
                shortest(b, 32, in->st.reals[vr]));
        return STATUS_ERROR;
    }
    if (v->causality == C_INPUT) {
        in->st.reals[vr] = x;
        return STATUS_OK;
    }
    if (v->role == P_BAKED && x != v->start) {
        say(in, STATUS_ERROR, "logStatusError", "%s = %s is not allowed: it is baked into this "
            "FMU at %s (it sets the step matrices or the model's form); build another with "
            "drivetrain-sim fmu --set %s=%s", v->name, shortest(a, 32, x),
            shortest(lo, 32, v->start), v->name, shortest(b, 32, x));
        return STATUS_ERROR;
    }
    if (v->role == P_START && in->st.phase >= 2 && x != in->st.reals[vr]) {
        say(in, STATUS_ERROR, "logStatusError", "%s sets the start state: it can change only "
            "before the initialization mode is left (or after a reset)", v->name);
        return STATUS_ERROR;
    }
    double old = in->st.reals[vr];
    in->st.reals[vr] = x;
    switch (v->role) {
    case P_SCALAR:
        in->st.s[v->index] = x;
        break;
    case P_ORDER:
        in->st.orders[v->index] = x;
        break;
    case P_ORDER_PHASE:
        in->st.orders[v->index + O_PHASE] = x;
        in->st.orders[v->index + O_COS_PHASE] = cos(x);
        in->st.orders[v->index + O_SIN_PHASE] = sin(x);
        break;
    case P_ROAD:
        road(in);
        break;
    case P_PENDULUM:
        pendulum_row(in, v->index / PQ_SIZE);
        break;
    case P_MAP_SPEED:
    case P_MAP_TORQUE:
        if (!engine_map(in)) {
            in->st.reals[vr] = old;
            say(in, STATUS_ERROR, "logStatusError", "%s = %s is not allowed: the full-load "
                "speeds must be strictly increasing; it stays %s", v->name, shortest(a, 32, x),
                shortest(b, 32, old));
            return STATUS_ERROR;
        }
        break;
    }
    if (in->st.phase >= 2 && (v->role == P_ROAD || v->role == P_SCALAR))
        refresh(in);
    return STATUS_OK;
}

/* A new instance at its start values, or NULL; log: the API's logger. */
static Instance *new_instance(const char *name, int logging, LogLine log, void *environment)
{
    Instance *in = calloc(1, sizeof(Instance));
    if (in == NULL)
        return NULL;
    in->log = log;
    in->environment = environment;
    snprintf(in->name, sizeof(in->name), "%s", name ? name : "drivetrain_sim");
    in->logging = logging;
    in->throttle = find_real("engine.throttle");
    in->torque = find_real("engine.torque");
    in->speed = find_real("initial.speed");
    in->mean_torque = find_real("engine.mean_torque");
    static const char *road_names[ROAD_SIZE] = {
        "load.vehicle_mass", "load.rolling_resistance", "load.drag_area", "load.air_density",
        "load.wheel_radius", "load.final_drive_ratio", "load.grade"};
    for (int i = 0; i < ROAD_SIZE; i++)
        in->road[i] = find_real(road_names[i]);
    in->use_torque = 0;
    for (int i = 0; i < MODEL_BOOLEANS; i++)
        if (strcmp(BOOLEANS[i].name, "engine.use_torque") == 0)
            in->use_torque = i;
    start_values(in);
    return in;
}

/* A doStep from t of h: a whole number of physics steps, the inputs held. */
static int do_step(Instance *in, const char *what, double t, double h)
{
    State *st = &in->st;
    if (st->phase != 2) {
        say(in, STATUS_ERROR, "logStatusError", "%s: the FMU is not initialized "
            "(exit its initialization mode first)", what);
        return STATUS_ERROR;
    }
    double now = st->start_time + st->steps * MODEL_STEP;
    double ratio = h / MODEL_STEP;
    long long steps = llround(ratio);
    if (!isfinite(h) || steps < 0 || fabs(ratio - steps) > 1e-9 * (steps > 1 ? steps : 1)) {
        say(in, STATUS_ERROR, "logStatusError", "%s: a communication step of %.17g s is "
            "not allowed: it must be a whole number of physics steps of %g s (timing.step)",
            what, h, MODEL_STEP);
        return STATUS_ERROR;
    }
    if (!(fabs(t - now) <= 0.5 * MODEL_STEP)) {
        say(in, STATUS_ERROR, "logStatusError", "%s at t = %.17g s: the FMU is at %.17g s "
            "(set an FMU state to go back)", what, t, now);
        return STATUS_ERROR;
    }
    double before[MODEL_STATE], scalars[MODEL_SCALARS], swings[SWINGS];
    memcpy(before, st->z, sizeof(before));
    memcpy(scalars, st->s, sizeof(scalars));
    memcpy(swings, st->w, sizeof(swings));
    if (!advance_steps(in, steps)) {
        memcpy(st->z, before, sizeof(before));
        memcpy(st->s, scalars, sizeof(scalars));
        memcpy(st->w, swings, sizeof(swings));
        say(in, STATUS_ERROR, "logStatusError", "%s from t = %.17g s: the state went "
            "non-finite; the FMU stays at its state before this step", what, t);
        return STATUS_ERROR;
    }
    st->steps += steps;
    return STATUS_OK;
}

/* Take a Boolean: an input any time, a parameter only at its baked value. */
static int set_boolean(Instance *in, unsigned i, int value)
{
    const BooleanVariable *v = &BOOLEANS[i];
    if (v->causality == C_PARAMETER && value != v->start) {
        say(in, STATUS_ERROR, "logStatusError", "%s is baked into this FMU as %s: build "
            "another with drivetrain-sim fmu --set %s=%s", v->name,
            v->start ? "true" : "false", v->name, value ? "true" : "false");
        return STATUS_ERROR;
    }
    in->st.booleans[i] = value;
    return STATUS_OK;
}

/* A String parameter is baked: only its own value is taken. */
static int set_string(Instance *in, unsigned i, const char *value)
{
    if (value == NULL || strcmp(value, STRINGS[i].start) != 0) {
        say(in, STATUS_ERROR, "logStatusError", "%s is baked into this FMU as '%s': build "
            "another with drivetrain-sim fmu --set %s=...", STRINGS[i].name, STRINGS[i].start,
            STRINGS[i].name);
        return STATUS_ERROR;
    }
    return STATUS_OK;
}
