"""
Benchmark: the core's accuracy for cost, against its peers, in one run.

Usage: .venv/bin/python benchmarks/bench_core.py [--quick | --smoke] [--case F|G|H]

--smoke runs every part on tiny drives in seconds (the test suite's check
that the benchmark runs); its figures mean nothing. --case F, G or H runs
that case alone (its lines and goals, no results file).

Two cases, each simulated by the project and by its peers, every output
sampled at 1 kHz and compared with an independent reference:

A  the paper's case, config/gaz_paper.yaml: undamped, fixed excitation
   MB·cos(196 t), Mg = Mc = 200 N·m, steady start at 196 rad/s, 10 s
   (1 s with --quick). Reference: the closed form (the steady state plus the
   undamped modal solution of the deviations from rest, as Figure 4
   integrates them). The project: Simulator.run() at the shipped step.
B  a throttle run-up of the node's built-in car (Runtime() defaults: engine
   order 2, road load, damping), throttle 0.3 -> 0.8 over 60 s offered every
   1-ms cycle, 60 s (the first 2 s of it with --quick). Reference: DOP853 at
   rtol = atol = 1e-12, cycle by cycle, of eq. (1) written here independently
   as an ODE with the phase as a state (phi_e' = order·phi1'), Mg = pedal·
   T_full(phi1') with the pedal sampled at each cycle's start and held (what
   a node receives), Tload = road load(phi2'). The project: Simulator.drive()
   (the whole drive in one kernel call) and Runtime.cycle() in a loop.

D  a described rear-wheel-drive car (config/drivetrain_rwd.yaml: 9 inertias, 7
   coordinates once its gears are eliminated, orders 2, 4, 6 and 1), throttle
   held through the engine map, road load at the wheels, 10 s (1 s with
   --quick). Reference: DOP853 at 1e-12 of the assembled equations. The
   project: ChainSimulator.drive() (the chain kernel); the peer: DOP853 on a
   ladder of tolerances.

E  case D's car with a centrifugal pendulum absorber on its flywheel
   (config/drivetrain_rwd_pendulum.yaml, order 2), the same drive. Reference
   and peer: DOP853 of the full nonlinear equations with the swing as a
   coordinate (the mass matrix solved at every evaluation).

F  a clutch launch through backlash (benchmarks/_launch_case.py): the car of
   test/core/hybrid_reference.py, 1.6 s (0.3 s with --smoke); reference and
   peer its DOP853 with events (clutch switches, lash kinks located); the
   project HybridSimulator.drive() at 1 ms.

G  case F's car with a centrifugal pendulum absorber on its flywheel (order 2,
   config/drivetrain_rwd_pendulum.yaml's) and four engine orders: clutch,
   lash, pendulum; a launch from 100 rad/s and a run-up under 70 N·m, 3 s
   (0.3 s with --smoke); reference and peer hybrid_reference's DOP853 with
   events and the pendulum's Lagrange equations; the project
   HybridSimulator.drive() at 1 ms.

H  a node's 1-ms cycle of the launch cars (benchmarks/_node_cycle.py): the
   clutch's engagement through set_driver (where it changed) and run(2,
   every=2), as ChainRuntime.advance does, per phase of a launch (idle, the
   clutch coming in, stuck), best of 3; the peer the RWD car's ChainSimulator cycle.

Peers, each on a ladder of settings, cheapest first, stopping at the first
rung that is at least as accurate as the project in every error metric
(max angle error, rad, and max shaft-torque error, N·m) or when the ladder's
time budget is spent: scipy solve_ivp RK45 and DOP853 (rtol = atol, t_eval at
the 1-kHz samples), classical RK4 (the paper's rkfixed, written with scalar
floats: the fastest plain-Python RK4 here) at a step 1 ms / n, and
OpenTorsion 0.3.2's Assembly.dsim (case A only: it is linear).

Every figure and ratio is measured in this run. Wall times are the best of 3
for runs under 2 s, else one run.
"""

import argparse
import bisect
import cProfile
import datetime
import math
import os
import platform
import pstats
import sys
import time
import warnings

import numpy as np
import scipy
from scipy.integrate import DOP853, solve_ivp
from scipy.linalg import eigh

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import _launch_case  # noqa: E402 (benchmarks/: case F)
import _node_cycle  # noqa: E402 (benchmarks/: case H)
import _results  # noqa: E402 (benchmarks/, the script's own folder)
import drivetrain_sim  # noqa: E402
from drivetrain_sim.core import parameters as P  # noqa: E402
from drivetrain_sim.core.loads import EngineMap, RoadLoad  # noqa: E402
from drivetrain_sim.core.model import matrices  # noqa: E402
from drivetrain_sim.core.runtime import Runtime  # noqa: E402
from drivetrain_sim.core.simulator import ConstantTorque, Simulator  # noqa: E402
from drivetrain_sim.files.config import load_parameter_file  # noqa: E402

REPO = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
PAPER_FILE = os.path.join(REPO, 'config', 'gaz_paper.yaml')
SAMPLE = 1e-3              # output period, s (1 kHz)
STEP = P.SPECS['timing.step'].default  # the shipped physics step, s
REPEAT_UNDER = 2.0         # runs shorter than this (s) are timed best of 3
RAMP = (0.3, 0.8, 60.0)    # throttle from, to, over seconds (case B)
GOAL_RATIO = 20.0
GOAL_RATE = 1000.0
GOAL_ACCURACY = 1e-3      # case B: max shaft-torque error / peak |shaft torque|
GOAL_SIMULATE = 200.0     # case C: simulated s per wall s of a longer drive
#: Durations (s simulated), ladder budgets (s wall) and profiled cycles of each size.
SIZES = {'full': dict(a=10.0, b=60.0, budget_a=15.0, budget_b=60.0, simulate=(20.0, 120.0),
                      cycles=2000, rwd=10.0, launch=1.6, combined=3.0),
         'quick': dict(a=1.0, b=2.0, budget_a=4.0, budget_b=6.0, simulate=(5.0, 20.0),
                       cycles=300, rwd=1.0, launch=1.6, combined=3.0),
         'smoke': dict(a=0.2, b=0.2, budget_a=0.3, budget_b=0.3, simulate=(1.0, 2.0),
                       cycles=50, rwd=0.1, launch=0.3, combined=0.3)}
STALL = 1.25               # progress a rung must make on the best torque error


def log(text):
    """Progress on stderr: the table on stdout stays clean."""
    print(text, file=sys.stderr, flush=True)


def timed(function, repeat=3):
    """Run function, again (repeat times in all) if under REPEAT_UNDER s; (result, best s)."""
    start = time.perf_counter()
    result = function()
    best = time.perf_counter() - start
    if best < REPEAT_UNDER:
        for _ in range(repeat - 1):
            start = time.perf_counter()
            function()
            best = min(best, time.perf_counter() - start)
    return result, best


class Run:
    """One measured run: what, its setting, wall time, errors (None: not available)."""

    def __init__(self, method, setting, wall, duration, angle_error, torque_error, note=''):
        self.method, self.setting, self.wall = method, setting, wall
        self.duration = duration
        self.angle_error, self.torque_error = angle_error, torque_error
        self.note = note
        self.reached = None
        self.ratio = None
        self.peak = None          # case B: max |shaft torque| over the run, N·m

    @property
    def rate(self):
        """Return simulated seconds per wall second."""
        return self.duration / self.wall

    def at_least_as_accurate_as(self, target):
        """Every error this run has is <= the target's (metrics it lacks are skipped)."""
        checks = [(mine, theirs) for mine, theirs in
                  ((self.angle_error, target.angle_error),
                   (self.torque_error, target.torque_error)) if mine is not None]
        return bool(checks) and all(mine <= theirs for mine, theirs in checks)


def errors(angles, torque, ref_angles, ref_torque):
    """Max |angle error| over phi1, phi2, phin (rad) and max |shaft torque error| (N·m)."""
    angle = None if angles is None else float(np.max(np.abs(angles - ref_angles)))
    return angle, float(np.max(np.abs(torque - ref_torque)))


def ladder(method, settings, attempt, target, budget):
    """
    Try settings cheapest first; return (rungs, chosen).

    attempt(setting) -> (Run, timed_function). The first rung at least as
    accurate as target is chosen. The ladder also stops when the next rung
    would overrun its time budget (s), or when three rungs in a row fail to
    cut the best shaft-torque error so far by STALL (rounding has won); the
    most accurate rung tried is then chosen.
    A chosen rung that ran under REPEAT_UNDER s is re-timed, best of 3.
    """
    tried, spent = [], 0.0
    chosen = None
    for setting in settings:
        run, again = attempt(setting)
        tried.append((run, again))
        spent += run.wall
        log(f'  {method:<11} {run.setting:<24} {run.wall:8.3f} s  angle {_e(run.angle_error)}'
            f'  torque {_e(run.torque_error)}')
        if run.at_least_as_accurate_as(target):
            chosen = (run, again)
            chosen[0].reached = True
            break
        # Stalled: the last three rungs all failed to beat the best before them by STALL.
        errs = [r.torque_error for r, _ in tried]
        stalled = len(errs) > 3 and min(errs[-3:]) * STALL > min(errs[:-3])
        # The next rung's cost, extrapolated from the growth of the last two.
        growth = max(1.0, run.wall / tried[-2][0].wall) if len(tried) > 1 else 1.0
        if stalled or spent + run.wall * growth > budget:
            run.note += ' (stalled)' if stalled else ' (budget spent)'
            break
    if chosen is None:
        chosen = min(tried, key=lambda ra: (ra[0].torque_error, ra[0].angle_error or 0.0))
        chosen[0].reached = False
    run, again = chosen
    if run.wall < REPEAT_UNDER:
        _, best = timed(again)
        run.wall = min(run.wall, best)
    return [r for r, _ in tried], run


def tolerance_ladder(loosest, tightest):
    """Return tolerances from loosest to tightest in steps of sqrt(10): 1e-3, 3e-4, 1e-4, ..."""
    values, exponent = [], math.log10(loosest)
    while exponent >= math.log10(tightest) - 1e-9:
        mantissa = 1.0 if abs(exponent - round(exponent)) < 1e-9 else 3.0
        values.append(mantissa * 10.0 ** math.floor(exponent + 1e-9))
        exponent -= 0.5
    return values


# --------------------------------------------------------------------------------------
# Case A: the paper's case
# --------------------------------------------------------------------------------------

class PaperCase:
    """config/gaz_paper.yaml: the parameters, the closed-form reference, the runs."""

    def __init__(self, duration):
        self.values = load_parameter_file(PAPER_FILE)
        self.params = P.drivetrain(self.values)
        p = self.params
        assert p.excitation_order == 0.0 and p.shaft_damping == 0.0 == p.absorber_damping
        self.load = float(self.values['load.torque'])
        self.speed = float(self.values['initial.speed'])
        assert self.load == p.mean_torque, 'the paper case is free-running: Mg = Mc'
        self.duration = duration
        self.times = SAMPLE * np.arange(1, round(duration / SAMPLE) + 1)
        self.ref_angles, self.ref_torque = self.reference(self.times)
        # The unknown-to-the-peers start: steady twist Mg/C, every mass at `speed`.
        twist = p.mean_torque / p.shaft_stiffness
        self.y0 = [twist, self.speed, 0.0, self.speed, twist, self.speed]

    def reference(self, times):
        """
        Return the closed form: steady state (twist Mg/C, speed w0) plus modal deviations.

        Mass-normalised modes v_r of K·v = w_r²·M·v decouple the undamped eq. (1):
        q_r'' + w_r²·q_r = f_r·cos(w t) from rest gives
        q_r = f_r·(cos w t − cos w_r t)/(w_r² − w²), and f_r·(1 − cos w t)/w² for the
        rigid mode (as test_simulator.modal_solution).
        """
        p = self.params
        mass, _, stiff = matrices(p)
        omega2, v = eigh(stiff, mass)
        w = p.excitation_frequency
        f = v.T @ np.array([p.excitation_amplitude, 0.0, 0.0])
        t = times[:, None]
        with np.errstate(divide='ignore', invalid='ignore'):
            q = np.where(np.abs(omega2) < 1e-8, f * (1.0 - np.cos(w * t)) / w ** 2,
                         f * (np.cos(w * t) - np.cos(np.sqrt(np.abs(omega2)) * t))
                         / (np.abs(omega2) - w ** 2))
        dev = q @ v.T
        twist = p.mean_torque / p.shaft_stiffness
        rigid = self.speed * times
        angles = np.stack([twist + rigid + dev[:, 0], rigid + dev[:, 1],
                           twist + rigid + dev[:, 2]], axis=1)
        torque = p.mean_torque + p.shaft_stiffness * (dev[:, 0] - dev[:, 1])
        return angles, torque

    def check(self, angles, torque):
        return errors(angles, torque, self.ref_angles, self.ref_torque)

    # -- the project ----------------------------------------------------------------
    def project(self, step):
        every = round(SAMPLE / step)

        def go():
            sim = Simulator(self.params, step=step, load=ConstantTorque(self.load))
            sim.steady_start(self.speed)
            return sim.run(round(self.duration / step), every=every)
        out, wall = timed(go)
        assert np.allclose(out.time, self.times, atol=1e-9)
        angles = np.stack([out.engine_angle, out.vehicle_angle, out.absorber_angle], axis=1)
        return Run('project', f'run(), h={step * 1e3:g} ms', wall, self.duration,
                   *self.check(angles, out.shaft_torque))

    # -- peers ------------------------------------------------------------------------
    def _constants(self):
        p = self.params
        return (p.engine_inertia, p.vehicle_inertia, p.absorber_inertia, p.shaft_stiffness,
                p.absorber_stiffness, p.excitation_amplitude, p.excitation_frequency,
                p.mean_torque, self.load)

    def rhs(self):
        """Eq. (1), undamped, fixed-frequency excitation, constant load: y' = G(t, y)."""
        j1, j2, jn, c, cn, mb, w, mg, ml = self._constants()
        cos = math.cos

        def g(t, y):
            p1, v1, p2, v2, pn, vn = y
            shaft = c * (p1 - p2)
            absorber = cn * (p1 - pn)
            return [v1, (mg + mb * cos(w * t) - shaft - absorber) / j1,
                    v2, (shaft - ml) / j2, vn, absorber / jn]
        return g

    def solve_ivp_run(self, method, tol):
        g = self.rhs()

        def go():
            return solve_ivp(g, (0.0, self.duration), self.y0, method=method, rtol=tol,
                             atol=tol, t_eval=self.times)
        start = time.perf_counter()
        sol = go()
        wall = time.perf_counter() - start
        assert sol.success, sol.message
        y = sol.y
        torque = self.params.shaft_stiffness * (y[0] - y[2])
        run = Run(method, f'rtol=atol={tol:.0e}', wall, self.duration,
                  *self.check(y[[0, 2, 4]].T, torque), note=f'{sol.nfev} f-evals')
        return run, go

    def rk4_run(self, n):
        """Classical RK4 (Mathcad's rkfixed) at h = 1 ms / n, scalar floats."""
        j1, j2, jn, c, cn, mb, w, mg, ml = self._constants()
        h = SAMPLE / n
        steps = round(self.duration / h)
        y0 = self.y0

        def go():
            cos = math.cos
            out = np.empty((steps // n, 3))
            p1, v1, p2, v2, pn, vn = y0
            h2, h6 = h / 2.0, h / 6.0

            def acc(t, p1, p2, pn):
                shaft = c * (p1 - p2)
                absorber = cn * (p1 - pn)
                return ((mg + mb * cos(w * t) - shaft - absorber) / j1, (shaft - ml) / j2,
                        absorber / jn)
            for k in range(steps):
                t = k * h
                b1, d1, f1 = acc(t, p1, p2, pn)
                a1, c1, e1 = v1, v2, vn
                a2, c2, e2 = v1 + h2 * b1, v2 + h2 * d1, vn + h2 * f1
                b2, d2, f2 = acc(t + h2, p1 + h2 * a1, p2 + h2 * c1, pn + h2 * e1)
                a3, c3, e3 = v1 + h2 * b2, v2 + h2 * d2, vn + h2 * f2
                b3, d3, f3 = acc(t + h2, p1 + h2 * a2, p2 + h2 * c2, pn + h2 * e2)
                a4, c4, e4 = v1 + h * b3, v2 + h * d3, vn + h * f3
                b4, d4, f4 = acc(t + h, p1 + h * a3, p2 + h * c3, pn + h * e3)
                p1 += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                p2 += h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
                pn += h6 * (e1 + 2.0 * e2 + 2.0 * e3 + e4)
                v1 += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                v2 += h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
                vn += h6 * (f1 + 2.0 * f2 + 2.0 * f3 + f4)
                if (k + 1) % n == 0:
                    out[(k + 1) // n - 1] = p1, p2, pn
            return out
        start = time.perf_counter()
        angles = go()
        wall = time.perf_counter() - start
        torque = self.params.shaft_stiffness * (angles[:, 0] - angles[:, 1])
        return Run('RK4', f'h=1 ms/{n}', wall, self.duration,
                   *self.check(angles, torque), note=f'{steps} steps'), go

    def opentorsion_run(self, h, midpoint):
        """
        Run OpenTorsion 0.3.2's Assembly.dsim, its zero-order-hold discrete solver.

        dsim starts from rest only (its `x0 == None` test refuses an array), so it
        simulates the deviations, as Figure 4 does; the steady 200 N·m is added to its
        shaft torque. It returns shaft torques and disk speeds, no angles. `midpoint`:
        the excitation is sampled at t + h/2 instead of t (second order instead of
        first for the held input: the best one can do with dsim's input hold).
        """
        import opentorsion as ot
        j1, j2, jn, c, cn, mb, w, mg, ml = self._constants()
        steps = round(self.duration / h)
        every = round(SAMPLE / h)

        def go():
            disks = [ot.Disk(0, jn), ot.Disk(1, j1), ot.Disk(2, j2)]
            shafts = [ot.Shaft(0, 1, k=cn, c=0.0), ot.Shaft(1, 2, k=c, c=0.0)]
            assembly = ot.Assembly(shafts, disk_elements=disks)
            times = h * np.arange(steps + 1)
            excitation = ot.TransientExcitation(assembly.dofs, times)
            excitation.add_transient(1, mb * np.cos(w * (times + (0.5 * h if midpoint else 0.0))))
            torques, _speeds, _ = assembly.dsim(excitation)
            return torques[1, every::every] + mg    # shaft J1–J2: C·(phi1 − phi2)
        start = time.perf_counter()
        torque = go()
        wall = time.perf_counter() - start
        _, torque_error = self.check(self.ref_angles, torque)
        setting = f'ts={h * 1e3:g} ms' + (', u(t+ts/2)' if midpoint else ', u(t)')
        return Run('OpenTorsion' + ('*' if midpoint else ''), setting, wall, self.duration,
                   None, torque_error,
                   note='no angles out'), go


# --------------------------------------------------------------------------------------
# Case B: the throttle run-up of the node's built-in car
# --------------------------------------------------------------------------------------

def throttle(t):
    """Return the pedal: RAMP[0] -> RAMP[1] linearly over RAMP[2] s, held after."""
    start, end, over = RAMP
    return start + (end - start) * min(max(t, 0.0), over) / over


def held_throttle(t):
    """
    The pedal as the simulator receives it: throttle(k·1 ms) held over (k ms, (k+1) ms].

    A node gets one sample a cycle and holds it until the next: this is the
    input every method integrates, so the errors measured are the methods'.
    """
    k = max(0, math.ceil(t / SAMPLE - 1e-9) - 1)
    return throttle(k * SAMPLE)


class RunUpCase:
    """Runtime() defaults with a throttle ramp; an independent ODE; the runs."""

    def __init__(self, duration):
        self.duration = duration
        self.values = P.check_values(P.defaults())
        v = self.values
        assert v['load.model'] == 'road' and v['excitation.order'] > 0.0
        self.times = SAMPLE * np.arange(1, round(duration / SAMPLE) + 1)
        speed = v['initial.speed']
        # Runtime.reset(): steady start at initial.speed with Mg = engine.mean_torque, phase 0.
        twist = v['engine.mean_torque'] / v['shaft.stiffness']
        self.x0 = [twist, speed, 0.0, speed, twist, speed, 0.0]
        self._check_own_maps()

    # -- the model, written again -------------------------------------------------------
    def _maps(self):
        """T_full(phi1') and Tload(phi2') in plain floats (independent of loads.py)."""
        v = self.values
        speeds = [float(s) for s in v['engine.full_load.shaft_speeds']]
        torques = [float(x) for x in v['engine.full_load.torques']]
        weight = v['load.vehicle_mass'] * 9.80665
        grade, f = v['load.grade'], v['load.rolling_resistance']
        rolling, climbing = weight * f * math.cos(grade), weight * math.sin(grade)
        aero = 0.5 * v['load.air_density'] * v['load.drag_area']
        ratio = v['load.wheel_radius'] / v['load.final_drive_ratio']
        tanh = math.tanh

        def full_load(w):
            w = abs(w)
            if w <= speeds[0]:
                return torques[0]
            if w >= speeds[-1]:
                return torques[-1]
            j = bisect.bisect_right(speeds, w)
            return torques[j - 1] + (torques[j] - torques[j - 1]) * (w - speeds[j - 1]) \
                / (speeds[j] - speeds[j - 1])

        def road(w2):
            u = w2 * ratio              # vehicle speed, m/s
            return (rolling * tanh(u / 0.5) + climbing + aero * u * abs(u)) * ratio
        return full_load, road

    def _check_own_maps(self):
        """Check the maps written here against EngineMap and RoadLoad (same model, own code)."""
        full_load, road = self._maps()
        engine, load = P.engine_map(self.values), P.road_load(self.values)
        assert isinstance(engine, EngineMap) and isinstance(load, RoadLoad)
        for w in (-30.0, 0.0, 10.0, 62.0, 100.0, 180.0, 333.0, 500.0):
            assert abs(full_load(w) - engine.full_load_torque(w)) < 1e-9
            assert abs(road(w) - load.torque(w)) < 1e-9

    def _constants(self):
        v = self.values
        return (v['engine.inertia'], v['vehicle.inertia'], v['absorber.inertia'],
                v['shaft.stiffness'], v['shaft.damping'], v['absorber.stiffness'],
                v['absorber.damping'], v['excitation.amplitude'], v['excitation.order'])

    def rhs(self, pedal=held_throttle):
        """Eq. (1) with damping, Mg = pedal(t)·T_full(phi1'), road load, phi_e' = k·phi1'."""
        j1, j2, jn, c, d, cn, dn, mb, order = self._constants()
        full_load, road = self._maps()
        cos = math.cos

        def g(t, x):
            p1, v1, p2, v2, pn, vn, pe = x
            shaft = c * (p1 - p2) + d * (v1 - v2)
            absorber = cn * (p1 - pn) + dn * (v1 - vn)
            engine = pedal(t) * full_load(v1) + mb * cos(pe)
            return [v1, (engine - shaft - absorber) / j1, v2, (shaft - road(v2)) / j2,
                    vn, absorber / jn, order * v1]
        return g

    def shaft_torque(self, y):
        _, _, _, c, d, _, _, _, _ = self._constants()
        return c * (y[0] - y[2]) + d * (y[1] - y[3])

    def reference(self, tol=1e-12):
        """
        DOP853 cycle by cycle: each 1-ms cycle with its own held pedal, restarted at its end.

        The held input jumps at every cycle boundary; one solve_ivp over the
        drive would spend its steps rejecting those (13.8 M f-evals for 60 s
        at 1e-11, measured), a restart per cycle integrates each smooth piece.
        """
        start = time.perf_counter()
        x = np.array(self.x0, dtype=float)
        n = len(self.times)
        y = np.empty((7, n))
        first, nfev = None, 0
        for k in range(n):
            pedal = throttle(k * SAMPLE)
            solver = DOP853(self.rhs(lambda t, p=pedal: p), k * SAMPLE, x, (k + 1) * SAMPLE,
                            rtol=tol, atol=tol, first_step=first)
            while solver.status == 'running':
                solver.step()
            assert solver.status == 'finished', solver.status
            first = solver.step_size or None
            nfev += solver.nfev
            x = solver.y
            y[:, k] = x
        wall = time.perf_counter() - start
        return y[[0, 2, 4]].T, self.shaft_torque(y), wall, nfev, y

    def set_reference(self, angles, torque):
        self.ref_angles, self.ref_torque = angles, torque
        self.peak = float(np.max(np.abs(torque)))

    def check(self, angles, torque, upto=None):
        n = len(torque) if upto is None else upto
        return errors(angles[:n], torque[:n], self.ref_angles[:n], self.ref_torque[:n])

    # -- the project ------------------------------------------------------------------
    def pedal_samples(self, period):
        """The pedal offered at the start of each cycle of `period` s (what a node receives)."""
        cycles = round(self.duration / period)
        return np.array([throttle(k * period) for k in range(cycles)])

    def drive_outputs(self, changes=None, pedal=None):
        """
        Simulator.drive: the whole drive in one call (the core alone); 1-kHz samples.

        pedal: the samples, computed beforehand (they are the benchmark's input,
        not the project's work: 60000 calls of throttle() cost 30 ms here).
        """
        runtime = Runtime(changes)
        if pedal is None:
            pedal = self.pedal_samples(runtime.period)
        per_sample = round(SAMPLE / runtime.period)
        out, done = runtime.sim.drive(runtime.cycle_steps, pedal, np.zeros(len(pedal)),
                                      runtime.components.engine_map, every=per_sample)
        assert done == len(pedal)
        return np.column_stack([out.engine_angle, out.vehicle_angle, out.absorber_angle,
                                out.shaft_torque])

    def cycle_outputs(self, changes=None):
        """Runtime.cycle() in a loop, the pedal offered before every cycle (the node's path)."""
        runtime = Runtime(changes)
        cycles = round(self.duration / runtime.period)
        per_sample = round(SAMPLE / runtime.period)
        out = np.empty((cycles // per_sample, 4))
        for k in range(cycles):
            t = k * runtime.period
            runtime.offer('engine/throttle', throttle(t), t)
            o = runtime.cycle(t).outputs
            if (k + 1) % per_sample == 0:
                out[(k + 1) // per_sample - 1] = (o.engine_angle, o.vehicle_angle,
                                                  o.absorber_angle, o.shaft_torque)
        return out

    def project(self, bulk):
        if bulk:
            pedal = self.pedal_samples(Runtime().period)

            def outputs():
                return self.drive_outputs(pedal=pedal)
        else:
            outputs = self.cycle_outputs
        out, wall = timed(outputs)
        label = 'drive(), one call' if bulk else 'Runtime.cycle() loop'
        run = Run('project', f'{label}, h={STEP * 1e3:g} ms', wall, self.duration,
                  *self.check(out[:, :3], out[:, 3]))
        run.peak = float(np.max(np.abs(out[:, 3])))
        return run

    def convergence(self, steps):
        """The error against the step (Simulator.drive), each one run: the method's order."""
        rows = []
        for step in steps:
            start = time.perf_counter()
            out = self.drive_outputs({'timing.step': step})
            wall = time.perf_counter() - start
            angle, torque = self.check(out[:, :3], out[:, 3])
            rows.append((step, wall, angle, torque))
        return rows

    # -- peers ------------------------------------------------------------------------
    def solve_ivp_run(self, method, tol):
        g = self.rhs()

        def go():
            return solve_ivp(g, (0.0, self.duration), self.x0, method=method, rtol=tol,
                             atol=tol, t_eval=self.times)
        start = time.perf_counter()
        sol = go()
        wall = time.perf_counter() - start
        assert sol.success, sol.message
        torque = self.shaft_torque(sol.y)
        run = Run(method, f'rtol=atol={tol:.0e}', wall, self.duration,
                  *self.check(sol.y[[0, 2, 4]].T, torque), note=f'{sol.nfev} f-evals')
        run.peak = float(np.max(np.abs(torque)))
        return run, go

    def rk4_run(self, n):
        """Classical RK4 at h = 1 ms / n on the same ODE (7 states), scalar floats."""
        g = self.rhs()
        h = SAMPLE / n
        steps = round(self.duration / h)
        x0 = self.x0

        def go():
            out = np.empty((steps // n, 4))
            x = list(x0)
            h2, h6 = h / 2.0, h / 6.0
            for k in range(steps):
                t = k * h
                k1 = g(t, x)
                k2 = g(t + h2, [a + h2 * b for a, b in zip(x, k1)])
                k3 = g(t + h2, [a + h2 * b for a, b in zip(x, k2)])
                k4 = g(t + h, [a + h * b for a, b in zip(x, k3)])
                x = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                     for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
                if (k + 1) % n == 0:
                    out[(k + 1) // n - 1] = x[0], x[2], x[4], self.shaft_torque(x)
            return out
        start = time.perf_counter()
        out = go()
        wall = time.perf_counter() - start
        run = Run('RK4', f'h=1 ms/{n}', wall, self.duration,
                  *self.check(out[:, :3], out[:, 3]), note=f'{steps} steps')
        run.peak = float(np.max(np.abs(out[:, 3])))
        return run, go


# --------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------

def _e(value):
    return '     n/a' if value is None else f'{value:8.1e}'


HEADER = (f'{"method":<12} {"setting":<24} {"wall s":>8} {"sim s/s":>9} {"angle err":>9} '
          f'{"torque err":>10} {"as acc.":>7} {"proj. x":>8}  note')


def row(run):
    reached = '' if run.reached is None else ('yes' if run.reached else 'NO')
    if run.ratio is None:
        ratio = ''
    else:
        ratio = f'{run.ratio:7.1f}' if run.reached else f'>={run.ratio:.1f}'
    return (f'{run.method:<12} {run.setting:<24} {run.wall:8.4f} {run.rate:9.1f} '
            f'{_e(run.angle_error):>9} {_e(run.torque_error):>10} {reached:>7} {ratio:>8}  '
            f'{run.note}')


def machine():
    described = _results.machine()
    from threadpoolctl import threadpool_info
    blas = ', '.join(f"{i.get('internal_api')} {i.get('version')} "
                     f"{i.get('num_threads')} thread(s)" for i in threadpool_info()
                     if i.get('user_api') == 'blas')
    try:
        from importlib.metadata import version
        ot_version = version('opentorsion')
    except Exception:  # noqa: B902 -- only a label
        ot_version = '?'
    now = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    return [f'date      {now}',
            f'machine   {described["platform"]}; {described["cpu"]}; {described["cpus"]} CPUs '
            f'({described["usable_cpus"]} usable)',
            f'python    {platform.python_version()}; numpy {np.__version__}; '
            f'scipy {scipy.__version__}; opentorsion {ot_version}',
            f'BLAS      {blas} (drivetrain_sim.single_threaded_blas())']


def pick_ratios(project, chosen):
    """Speed ratio project/peer = peer wall / project wall, same simulated time."""
    for run in chosen:
        run.ratio = run.wall / project.wall
    ranked = [r for r in chosen if r.ratio is not None]
    return min(ranked, key=lambda r: r.ratio) if ranked else None


def profile_cycles(cycles):
    """Profile Runtime.cycle (cProfile) over `cycles` cycles of the run-up: where time goes."""
    runtime = Runtime()

    def go(count, first):
        for k in range(first, first + count):
            t = k * runtime.period
            runtime.offer('engine/throttle', throttle(t), t)
            runtime.cycle(t)
    go(200, 0)                       # warm the excitation table's first points
    start = time.perf_counter()
    go(cycles, 200)
    plain = (time.perf_counter() - start) / cycles
    profiler = cProfile.Profile()
    profiler.enable()
    go(cycles, 200 + cycles)
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    entries = sorted(stats.stats.items(), key=lambda kv: kv[1][2], reverse=True)
    top, by_file, calls_total = [], {}, 0
    for (path, line, name), (_cc, calls, tottime, _cum, _callers) in entries:
        calls_total += calls
        key = os.path.basename(path) if line else 'builtins (numpy, math, ...)'
        by_file[key] = by_file.get(key, 0.0) + tottime / total
    for (path, line, name), (_cc, calls, tottime, _cum, _callers) in entries[:10]:
        where = f'{os.path.basename(path)}:{line}({name})' if line else name
        top.append((where, calls / cycles, tottime / total))
    files = sorted(by_file.items(), key=lambda kv: kv[1], reverse=True)
    return plain, top, files, calls_total / cycles


# --------------------------------------------------------------------------------------

def case_a(duration, size):
    log(f'case A: the paper case, {duration:g} s')
    case = PaperCase(duration)
    project = case.project(STEP)
    coarse = case.project(SAMPLE)
    log(f'  project    h=0.1 ms {project.wall:.4f} s  angle {_e(project.angle_error)}'
        f'  torque {_e(project.torque_error)}')
    budget = SIZES[size]['budget_a']
    tight = tolerance_ladder(1e-6, 3e-14)
    chosen, ladders = [], {}
    for method in ('RK45', 'DOP853'):
        rungs, pick = ladder(method, [f'{t:.0e}' for t in tight],
                             lambda s, m=method: case.solve_ivp_run(m, float(s)),
                             project, budget)
        ladders[method] = rungs
        chosen.append(pick)
    rungs, pick = ladder('RK4', [2 ** k for k in range(0, 10)], case.rk4_run, project, budget)
    ladders['RK4'] = rungs
    chosen.append(pick)
    for name, midpoint in (('OpenTorsion', False), ('OpenTorsion*', True)):
        rungs, pick = ladder(name, [1e-3, 1e-4, 1e-5],
                             lambda h, m=midpoint: case.opentorsion_run(h, m), project, budget)
        ladders[name] = rungs
        chosen.append(pick)
    best = pick_ratios(project, chosen)
    return case, project, coarse, chosen, ladders, best


def case_b(duration, size):
    log(f'case B: throttle run-up, {duration:g} s')
    case = RunUpCase(duration)
    ref_angles, ref_torque, ref_wall, ref_nfev, ref_y = case.reference(1e-12)
    case.set_reference(ref_angles, ref_torque)
    log(f'  reference  DOP853 1e-12 {ref_wall:.2f} s, {ref_nfev} f-evals')
    check_angles, check_torque, check_wall, _, _ = case.reference(1e-10)
    self_check = errors(check_angles, check_torque, ref_angles, ref_torque)
    project = case.project(bulk=True)
    cycle = case.project(bulk=False)
    for run in (project, cycle):
        log(f'  project    {run.setting} {run.wall:.3f} s  angle {_e(run.angle_error)}'
            f'  torque {_e(run.torque_error)}')
    budget = SIZES[size]['budget_b']
    chosen, ladders = [], {}
    for method in ('RK45', 'DOP853'):
        rungs, pick = ladder(method, [f'{t:.0e}' for t in tolerance_ladder(1e-2, 1e-12)],
                             lambda s, m=method: case.solve_ivp_run(m, float(s)),
                             project, budget)
        ladders[method] = rungs
        chosen.append(pick)
    rungs, pick = ladder('RK4', [1, 2, 4, 8, 16, 32], case.rk4_run, project, budget)
    ladders['RK4'] = rungs
    chosen.append(pick)
    best = pick_ratios(project, chosen)
    log('  convergence')
    convergence = case.convergence([2 * STEP, STEP, STEP / 2, STEP / 4])
    peak = case.peak
    peak_time = float(case.times[int(np.argmax(np.abs(ref_torque)))])
    speeds = (float(ref_y[1].min()), float(ref_y[1].max()))
    return dict(case=case, project=project, cycle=cycle, chosen=chosen, ladders=ladders,
                best=best, ref_wall=ref_wall, ref_nfev=ref_nfev, peak_time=peak_time,
                self_check=self_check, check_wall=check_wall, convergence=convergence,
                peak=peak, speeds=speeds, final_speed=float(ref_y[3][-1]))


# --------------------------------------------------------------------------------------
# Case C: drivetrain-sim simulate, end to end
# --------------------------------------------------------------------------------------

def scenario_file(directory, duration):
    """A throttle run-up scenario of `duration` s (RAMP's pedal, stretched), as YAML."""
    path = os.path.join(directory, f'runup_{duration:g}.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(f'duration: {duration}\ninterpolation: linear\npoints:\n'
                     f'  - {{time: 0.0, throttle: {RAMP[0]}}}\n'
                     f'  - {{time: {duration}, throttle: {RAMP[1]}}}\n')
    return path


def simulate_run(directory, duration):
    """Run drivetrain_sim.ros.simulate.simulate on a scenario; (wall s, result, topic counts)."""
    from drivetrain_sim.ros.simulate import simulate
    source = scenario_file(directory, duration)
    out = os.path.join(directory, f'runup_{duration:g}.mcap')
    start = time.perf_counter()
    result = simulate(source, out=out, progress=False)
    wall = time.perf_counter() - start
    from mcap.reader import make_reader
    with open(out, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    os.remove(out)
    return wall, result, counts


def message_by_message(directory, duration):
    """
    The peer: the same drive's outputs written the rosbag2 way, one message at a time.

    Simulator.drive gives the outputs (the physics is not what is measured
    here); each tick's five messages are built with ros_messages, serialized
    with rclpy's serialize_message and added with mcap's Writer.add_message,
    and each input the same way: what a rosbag2-style writer does.
    """
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from drivetrain_sim.ros import messages as M
    from drivetrain_sim.files.output_encoding import OUTPUT_TOPICS
    runtime = Runtime()
    period = runtime.period
    n = round(duration / period)
    pedal = np.array([throttle(k * period) for k in range(n)])
    start = time.perf_counter()
    out, _ = runtime.sim.drive(runtime.cycle_steps, pedal, np.zeros(n),
                               runtime.components.engine_map)
    path = os.path.join(directory, 'peer.mcap')
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros2', library='bench')
        ids = [writer.register_channel(t, 'cdr', 0) for t, _ in OUTPUT_TOPICS] + \
            [writer.register_channel('engine/throttle', 'cdr', 0)]
        names = [f.name for f in out.__dataclass_fields__.values()]
        for k in range(n):
            row = type(out)(**{name: float(getattr(out, name)[k]) for name in names})
            stamp_ns = round(row.time * 1e9)
            stamp = M.stamp(stamp_ns)
            messages = (M.joint_states(row, stamp), M.float64(row.shaft_torque),
                        M.float64(row.absorber_torque), M.absorber_state(row, stamp),
                        M.float64(runtime.vehicle_speed(row.vehicle_speed)),
                        M.float64(pedal[k]))
            for channel, msg in zip(ids, messages):
                writer.add_message(channel, stamp_ns, serialize_message(msg), stamp_ns)
        writer.finish()
    wall = time.perf_counter() - start
    os.remove(path)
    return wall


def case_c(size):
    """`simulate` of a short and a long run-up: the marginal cost of a longer drive."""
    import tempfile
    short, long = SIZES[size]['simulate']
    log(f'case C: simulate end to end, {short:g} s and {long:g} s run-ups')
    with tempfile.TemporaryDirectory() as directory:
        simulate_run(directory, 1.0)                     # imports, first table, warm caches
        w_short, _, _ = simulate_run(directory, short)
        w_long, result, counts = simulate_run(directory, long)
        peer = message_by_message(directory, short)
    ticks = result['ticks']
    every_topic = all(counts.get(f'/{t}', 0) == ticks for t in (
        'drivetrain/joint_states', 'drivetrain/shaft_torque', 'drivetrain/absorber_torque',
        'drivetrain/absorber_state', 'drivetrain/vehicle_speed'))
    marginal = (long - short) / (w_long - w_short)
    return dict(short=short, long=long, w_short=w_short, w_long=w_long, marginal=marginal,
                end_to_end=long / w_long, ticks=ticks, counts=counts, every_topic=every_topic,
                peer_rate=short / peer, peer_wall=peer)


# --------------------------------------------------------------------------------------
# Case D: a described rear-wheel-drive car (config/drivetrain_rwd.yaml)
# --------------------------------------------------------------------------------------

RWD_FILE = os.path.join(REPO, 'config', 'drivetrain_rwd.yaml')
RWD_THROTTLE = 0.6         # held: the car accelerates through the map, orders sweep
RWD_START = 110.0          # engine speed at the start, rad/s
GOAL_RWD_RATE = 500.0


class RwdCase:
    """
    The 7-coordinate RWD car with its four orders, a road load, a held throttle.

    Reference: DOP853 at rtol = atol = 1e-12 of the assembled equations,
    x' = (v, M^-1·(T_e·Te(x) − T_l·Tload − K·q − C·v)), written here from the
    Assembly's matrices (test/core/test_chain.py holds them against
    openTorsion), the orders summed with math.cos. Errors: the largest over
    every spring of |torque error|, against the largest |spring torque|.
    """

    def __init__(self, duration):
        """Read the description; build the load and the engine."""
        from drivetrain_sim.files import description
        self.description = description.load(RWD_FILE)
        self.duration = duration
        self.load = RoadLoad(mass=1450.0, wheel_radius=0.31, final_drive_ratio=1.0)
        self.engine_map = EngineMap()
        self.times = SAMPLE * np.arange(1, int(round(duration / SAMPLE)) + 1)

    def started(self, compiled=None):
        """A ChainSimulator at the start: rigid rotation, twisted by Mg."""
        from drivetrain_sim.core.chain_simulator import ChainSimulator
        from drivetrain_sim.core.loads import ThrottleTorque
        sim = ChainSimulator(self.description, step=STEP, load=self.load, compiled=compiled)
        sim.set_engine(ThrottleTorque(RWD_THROTTLE, self.engine_map))
        sim.steady_start(RWD_START)
        return sim

    def rhs(self):
        """Return f(t, x) of the assembled equations (see the class docstring)."""
        from drivetrain_sim.core.loads import ThrottleTorque
        sim = self.started(compiled=False)
        a = sim.assembly
        n = a.size
        minv = 1.0 / np.diag(a.mass)
        te, tl = a.transform[a.engine], a.transform[a.load]
        orders = [(o.order, o.amplitude, o.per_mean_torque, o.phase)
                  for o in self.description.orders]
        offset = sim.crank_offset
        engine = ThrottleTorque(RWD_THROTTLE, self.engine_map)
        k, c = a.stiffness, a.damping

        def f(_, x):
            q, v = x[:n], x[n:]
            theta, omega = te @ q, te @ v
            mean = engine.torque(omega)
            crank = theta + offset
            torque = mean + sum((amp + per * mean) * math.cos(order * crank + phase)
                                for order, amp, per, phase in orders)
            force = te * torque - tl * self.load.torque(tl @ v) - k @ q - c @ v
            return np.concatenate([v, minv * force])
        x0 = np.concatenate([sim.z[0:-2:2], sim.z[1:-2:2]])
        return f, x0, a

    def torques(self, a, q, v):
        """Spring torques (samples, springs) of coordinates and speeds."""
        return (q @ a.twists.T) * a.spring_stiffness + (v @ a.twists.T) * a.spring_damping

    def dop853(self, tol):
        """DOP853 at rtol = atol = tol; (spring torques, wall s, f-evals)."""
        f, x0, a = self.rhs()
        start = time.perf_counter()
        sol = solve_ivp(f, (0.0, self.times[-1]), x0, method='DOP853', t_eval=self.times,
                        rtol=tol, atol=tol)
        wall = time.perf_counter() - start
        n = a.size
        return self.torques(a, sol.y[:n].T, sol.y[n:].T), wall, sol.nfev

    def project_run(self):
        """ChainSimulator.drive, one call, 1-ms cycles; (spring torques, best wall s of 3)."""
        cycles = len(self.times)
        steps = round(SAMPLE / STEP)
        best = math.inf
        for _ in range(3):
            sim = self.started()
            sim.step_matrices()                  # built once a parameter set, not a run
            start = time.perf_counter()
            out, _ = sim.drive(steps, np.full(cycles, RWD_THROTTLE), np.zeros(cycles),
                               self.engine_map)
            best = min(best, time.perf_counter() - start)
        return out.torques, best


PENDULUM_FILE = os.path.join(REPO, 'config', 'drivetrain_rwd_pendulum.yaml')


class PendulumCase(RwdCase):
    """
    Case D's car with the pendulum absorber on its flywheel (order 2).

    Reference: DOP853 of the full nonlinear equations, written here from
    the kinetic energy of the chain and the point masses: the swing φ one
    more coordinate, the mass matrix solved at every evaluation (none of
    the project's substitution); state (q, v, φ, φ').
    """

    def __init__(self, duration):
        """Read the description with the pendulum; as RwdCase otherwise."""
        super().__init__(duration)
        from drivetrain_sim.files import description
        self.description = description.load(PENDULUM_FILE)

    def rhs(self):
        """Return f(t, x) of the full equations (see the class docstring)."""
        from drivetrain_sim.core.loads import ThrottleTorque
        sim = self.started(compiled=False)
        a = sim.assembly
        n = a.size
        (e, c, f), = a.pendulums
        m, r, big = e.mass, e.length, e.order ** 2 * e.length
        te, tl = a.transform[a.engine], a.transform[a.load]
        orders = [(o.order, o.amplitude, o.per_mean_torque, o.phase)
                  for o in self.description.orders]
        offset = sim.crank_offset
        engine = ThrottleTorque(RWD_THROTTLE, self.engine_map)
        k, d = a.stiffness, a.damping
        mass = np.zeros((n + 1, n + 1))
        mass[:n, :n] = a.mass

        def rhs(_, x):
            q, v, phi, dphi = x[:n], x[n:2 * n], x[2 * n], x[2 * n + 1]
            theta, omega = te @ q, te @ v
            mean = engine.torque(omega)
            crank = theta + offset
            torque = mean + sum((amp + per * mean) * math.cos(order * crank + phase)
                                for order, amp, per, phase in orders)
            force = np.empty(n + 1)
            force[:n] = te * torque - tl * self.load.torque(tl @ v) - k @ q - d @ v
            host = f * v[c]
            cos_phi, sin_phi = math.cos(phi), math.sin(phi)
            mass[c, c] = a.mass[c, c] + f * f * m * (big * big + r * r + 2 * big * r * cos_phi)
            mass[c, n] = mass[n, c] = f * m * (r * r + big * r * cos_phi)
            mass[n, n] = m * r * r
            force[c] += f * m * big * r * sin_phi * (2.0 * host * dphi + dphi * dphi)
            over = abs(phi) - e.travel
            force[n] = (-m * big * r * host * host * sin_phi - e.damping * dphi
                        - (math.copysign(e.stop_stiffness * over, phi) if over > 0 else 0.0))
            acc = np.linalg.solve(mass, force)
            return np.concatenate([v, acc[:n], [dphi, acc[n]]])
        x0 = np.concatenate([sim.z[0:-2:2], sim.z[1:-2:2], sim.w[0]])
        return rhs, x0, a

    def started(self, compiled=None):
        """As RwdCase.started, the pendulum's matrices built (once a parameter set)."""
        sim = super().started(compiled)
        sim.pendulum_matrices()
        return sim

    def torques(self, a, q, rest):
        """Spring torques of coordinates and (speeds, swing, its speed)."""
        return super().torques(a, q, rest[:, :a.size])


def case_d(duration, kind=RwdCase):
    """The RWD car (or kind's): the project, the reference, DOP853 on a ladder of tolerances."""
    log(f'case {"D" if kind is RwdCase else "E"}: the described RWD car, {duration:g} s')
    case = kind(duration)
    reference, ref_wall, ref_nfev = case.dop853(1e-12)
    peak = float(np.max(np.abs(reference)))
    torques, wall = case.project_run()
    error = float(np.max(np.abs(torques - reference)))
    log(f'  project    drive() {wall:.3f} s  torque {error:.2e} N·m = {error / peak:.1e} of '
        'the peak')
    rungs, chosen = [], None
    spent = 0.0
    for tol in tolerance_ladder(1e-3, 1e-12):
        got, peer_wall, nfev = case.dop853(tol)
        peer_error = float(np.max(np.abs(got - reference)))
        rungs.append((tol, peer_wall, peer_error, nfev))
        spent += peer_wall
        log(f'  DOP853     {tol:.0e} {peer_wall:8.3f} s  torque {peer_error:.2e}')
        if peer_error <= error:
            chosen = rungs[-1]
            break
        if spent > 4.0 * max(ref_wall, 1.0):
            break
    reached = chosen is not None
    chosen = chosen or min(rungs, key=lambda r: r[2])
    return dict(duration=duration, wall=wall, rate=duration / wall, error=error, peak=peak,
                ref_wall=ref_wall, ref_nfev=ref_nfev, rungs=rungs, chosen=chosen,
                reached=reached, ratio=chosen[1] / wall,
                speeds=(RWD_START, float(case.started().assembly.size)))


def rwd_goals(label, d, how=''):
    """Return the (goal, measured, target, met) rows of case D or E (the same three)."""
    return (
        (f'{label}, simulated s per wall s at the shipped step{how}',
         f'{d["rate"]:.0f}', f'>= {GOAL_RWD_RATE:g}', d['rate'] >= GOAL_RWD_RATE),
        (f'{label}, max spring-torque error at the 1-kHz samples / peak',
         f'{d["error"] / d["peak"]:.1e}', f'<= {GOAL_ACCURACY:g}',
         d['error'] / d['peak'] <= GOAL_ACCURACY),
        (f'{label}, faster than DOP853 at equal accuracy',
         f'{d["ratio"]:.1f}x vs DOP853 {d["chosen"][0]:.0e}'
         + ('' if d['reached'] else ' (never as accurate: lower bound)'),
         f'>= {GOAL_RATIO:g}x', d['ratio'] >= GOAL_RATIO))


def print_ladders(ladders):
    print('  ladders (each rung one run, in the order tried; the chosen rung is re-timed):')
    for method, rungs in ladders.items():
        for run in rungs:
            print(f'    {method:<11} {run.setting:<24} {run.wall:8.3f} s  '
                  f'angle {_e(run.angle_error)}  torque {_e(run.torque_error)}  {run.note}')


def print_launch_cases(launch, combined):
    """Print cases F and G (either None: not run)."""
    if launch is not None:
        print(f'F. A clutch launch through backlash (test/core/hybrid_reference.py\'s car: '
              f'clutch, first gear, lash 0.02 rad), {launch["duration"]:g} s at 1 ms, inputs '
              'held per 10-ms cycle.')
        print(f'   Reference: DOP853 with events (every clutch switch and lash kink), '
              f'rtol=atol=1e-11: {launch["ref_wall"]:.2f} s; |shaft torque| up to '
              f'{launch["peak"]:.0f} N·m.')
        print(f'   project HybridSimulator.drive() h=1 ms: {launch["wall"]:.3f} s, '
              f'{launch["rate"]:.1f} simulated s per wall s ({launch["compiled"] * 100:.0f} % '
              f'of the steps compiled), torque error {launch["error"]:.2e} N·m = '
              f'{launch["error"] / launch["peak"]:.1e} of the peak')
        for tol, wall, error in launch['rungs']:
            print(f'    DOP853+events {tol:<8.0e} {wall:8.3f} s  torque {error:.2e} N·m')
    g = combined
    if g is not None:
        print(f'G. Case F\'s car with a pendulum absorber on its flywheel and four engine '
              f'orders (test/core/test_hybrid_pendulum.py\'s car), a launch and a run-up, '
              f'{g["duration"]:g} s at 1 ms.')
        print(f'   Reference: DOP853 with events and the pendulum\'s Lagrange equations, '
              f'rtol=atol=1e-11: {g["ref_wall"]:.2f} s; |shaft torque| up to '
              f'{g["peak"]:.0f} N·m.')
        print(f'   project HybridSimulator.drive() h=1 ms: {g["wall"]:.3f} s, '
              f'{g["rate"]:.1f} simulated s per wall s ({g["compiled"] * 100:.0f} % of '
              f'the steps compiled), torque error {g["error"]:.2e} N·m = '
              f'{g["error"] / g["peak"]:.1e} of the peak')
        for tol, wall, error in g['rungs']:
            print(f'    DOP853+events {tol:<8.0e} {wall:8.3f} s  torque {error:.2e} N·m')


def launch_goals(launch, combined):
    """Return the (goal, measured, target, met) rows of cases F and G (None: not run)."""
    rows = []
    if launch is not None:
        rows += _f_goals(launch)
    if combined is not None:
        rows += _g_goals(combined)
    return tuple(rows)


def _f_goals(launch):
    """Return case F's goal rows."""
    return [
        ('F: clutch launch through lash, max shaft-torque error / peak, at 1 ms',
         f'{launch["error"] / launch["peak"]:.1e}', f'<= {GOAL_ACCURACY:g}',
         launch['error'] / launch['peak'] <= GOAL_ACCURACY),
        ('F: clutch launch through lash, simulated s per wall s (HybridSimulator.drive())',
         f'{launch["rate"]:.1f}', f'>= {GOAL_RWD_RATE:g}', launch['rate'] >= GOAL_RWD_RATE),
        ('F: clutch launch through lash, faster than DOP853 with events at equal accuracy',
         f'{launch["ratio"]:.2f}x vs DOP853+events {launch["chosen"][0]:.0e}'
         + ('' if launch['reached'] else ' (never as accurate: lower bound)'),
         f'>= {GOAL_RATIO:g}x', launch['ratio'] >= GOAL_RATIO)]


def _g_goals(g):
    """Return case G's goal rows."""
    return [
        ('G: clutch, lash, pendulum, four orders, max shaft-torque error / peak, at 1 ms',
         f'{g["error"] / g["peak"]:.1e}', f'<= {GOAL_ACCURACY:g}',
         g['error'] / g['peak'] <= GOAL_ACCURACY),
        ('G: clutch, lash, pendulum, four orders, simulated s per wall s (drive())',
         f'{g["rate"]:.1f}', f'>= {GOAL_RWD_RATE:g}', g['rate'] >= GOAL_RWD_RATE),
        ('G: clutch, lash, pendulum, four orders, faster than DOP853 with events at equal '
         'accuracy',
         f'{g["ratio"]:.2f}x vs DOP853+events {g["chosen"][0]:.0e}'
         + ('' if g['reached'] else ' (never as accurate: lower bound)'),
         f'>= {GOAL_RATIO:g}x', g['ratio'] >= GOAL_RATIO)]


def only_launch_case(name, size, results):
    """Run case F, G or H alone and print its lines and goals (--case)."""
    if name == 'H':
        log("case H: a node's 1-ms cycle of the launch cars")
        cars, peer = _node_cycle.case_h(size == 'smoke')
        for line in machine() + _node_cycle.lines(cars, peer):
            print(line)
        what, measured, target, ok = _node_cycle.goal(cars)
        print(f'  {what}: {measured} ({target}) -> ' + results.goal(what, ok, measured, target))
        return
    if name == 'F':
        log(f"case F: a clutch launch through backlash, {SIZES[size]['launch']:g} s")
        launch, combined = _launch_case.case_f(SIZES[size]['launch']), None
    else:
        log(f"case G: clutch, lash, pendulum and four orders, {SIZES[size]['combined']:g} s")
        launch, combined = None, _launch_case.case_g(SIZES[size]['combined'])
    for line in machine():
        print(line)
    print_launch_cases(launch, combined)
    for what, measured, target, ok in launch_goals(launch, combined):
        print(f'  {what}: {measured} ({target}) -> ' + results.goal(what, ok, measured, target))


def main(argv=None):
    """Run both cases and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    _results.add_arguments(parser)
    parser.add_argument('--quick', action='store_true',
                        help='case A over 1 s, case B over its first 2 s (under 30 s)')
    parser.add_argument('--case', choices=('F', 'G', 'H'),
                        help='run only this case (its lines and goals; no results file)')
    args = parser.parse_args(argv)
    drivetrain_sim.single_threaded_blas()
    warnings.simplefilter('ignore', RuntimeWarning)
    size = 'smoke' if args.smoke else 'quick' if args.quick else 'full'
    results = _results.Results('bench_core', size)
    duration_a, duration_b = SIZES[size]['a'], SIZES[size]['b']
    args.quick = args.quick or args.smoke
    started = time.perf_counter()
    if args.case:
        only_launch_case(args.case, size, results)
        print(f'(case {args.case}: {time.perf_counter() - started:.0f} s)')
        return

    a_case, a_project, a_coarse, a_chosen, a_ladders, a_best = case_a(duration_a, size)
    b = case_b(duration_b, size)
    c = case_c(size)
    d = case_d(SIZES[size]['rwd'])
    e = case_d(SIZES[size]['rwd'], PendulumCase)
    log(f"case F: a clutch launch through backlash, {SIZES[size]['launch']:g} s")
    launch = _launch_case.case_f(SIZES[size]['launch'])
    log(f"case G: clutch, lash, pendulum and four orders, {SIZES[size]['combined']:g} s")
    combined = _launch_case.case_g(SIZES[size]['combined'])
    log("case H: a node's 1-ms cycle of the launch cars")
    node_cars, node_peer = _node_cycle.case_h(size == 'smoke')
    per_cycle, top, files, calls = profile_cycles(SIZES[size]['cycles'])

    print('drivetrain_sim core benchmark (benchmarks/bench_core.py'
          + (' --quick)' if args.quick else ')'))
    for line in machine():
        print(line)
    print()
    print(f'A. Paper case (config/gaz_paper.yaml), {duration_a:g} s simulated, outputs at 1 kHz.')
    print('   Reference: closed form (steady state + undamped modal solution). Errors: max over')
    print('   the samples of |phi1|,|phi2|,|phin| error (rad) and of the shaft torque (N·m).')
    print(f'   "as acc.": every error <= the project\'s (h={STEP * 1e3:g} ms); "proj. x": peer '
          'wall time /')
    print('   project wall time (">=": the peer never got as accurate; its best rung shown).')
    print('   OpenTorsion: Assembly.dsim as documented (input sampled at t, held over ts);')
    print('   OpenTorsion*: the same with the input sampled at t+ts/2 (the best dsim allows).')
    print('   dsim returns shaft torques and speeds, no angles: it is judged on the torque.')
    print(HEADER)
    print(row(a_project))
    print(row(a_coarse))
    for run in a_chosen:
        print(row(run))
    print_ladders(a_ladders)
    angle_only = []
    for method in ('RK45', 'DOP853', 'RK4'):
        hit = next((r for r in a_ladders[method]
                    if r.angle_error is not None and r.angle_error <= a_project.angle_error),
                   None)
        if hit is not None:
            angle_only.append(f'{method} {hit.setting} {hit.wall / a_project.wall:.0f}x')
    if angle_only:
        print('  matching on the angle error alone (first rung of each ladder that does, one '
              'run): ' + '; '.join(angle_only))
    print()
    bp = b['project']
    print(f'B. Throttle run-up {RAMP[0]:g} -> {RAMP[1]:g} over {RAMP[2]:g} s, Runtime() '
          f'defaults, {duration_b:g} s simulated, outputs at 1 kHz.')
    print(f'   Reference: DOP853 rtol=atol=1e-12 of the ODE with the phase as a state: '
          f'{b["ref_wall"]:.2f} s, {b["ref_nfev"]} f-evals;')
    print(f'   its distance from DOP853 at 1e-10 ({b["check_wall"]:.2f} s): angle '
          f'{b["self_check"][0]:.1e} rad, torque {b["self_check"][1]:.1e} N·m.')
    print(f'   Engine speed {b["speeds"][0]:.0f}..{b["speeds"][1]:.0f} rad/s, vehicle shaft at '
          f'the end {b["final_speed"]:.0f} rad/s; |shaft torque| up to {b["peak"]:.0f} N·m.')
    print('   Every method integrates the same input: the pedal sampled at each 1-ms cycle\'s')
    print('   start and held over the cycle, as a node receives it. The project steps by')
    print('   exponential Gauss collocation (the torques at two points a step, fourth order).')
    print('   drive(): Simulator.drive, the whole drive in one call of the compiled kernel;')
    print('   Runtime.cycle(): a Python call a 1-ms cycle, as the node and offline tools run.')
    print('   OpenTorsion: n/a (dsim is linear with a precomputed input; the engine map, road')
    print('   load and order-locked phase feed the state back).')
    print(HEADER)
    print(row(bp))
    print(row(b['cycle']))
    for run in b['chosen']:
        print(row(run))
    print_ladders(b['ladders'])
    print(f'  peak |shaft torque| over the run (the run-up\'s answer): reference '
          f'{b["peak"]:.1f} N·m at {b["peak_time"]:.2f} s; ' + '; '.join(
              f'{r.method} {r.peak:.1f}' for r in [bp] + b['chosen'] if r.peak is not None))
    print('  convergence: the project\'s error against its step (drive(), one run each):')
    for step, wall, angle, torque in b['convergence']:
        print(f'    h={step * 1e3:<7g} ms {wall:7.3f} s  angle {angle:8.1e} rad  torque '
              f'{torque:8.1e} N·m = {torque / b["peak"]:8.1e} of the peak')
    errs = [c[3] for c in b['convergence']]
    print('    ratio per halving: ' + ', '.join(f'{errs[i] / errs[i + 1]:.1f}'
                                                for i in range(len(errs) - 1))
          + ' (16: fourth order; the full-load map\'s kinks cost order locally)')
    print()
    print(f'C. drivetrain-sim simulate of a throttle run-up (the scenario format, pedal '
          f'{RAMP[0]:g} -> {RAMP[1]:g}), MCAP written, in-process:')
    print(f'   {c["short"]:g} s in {c["w_short"]:.3f} s, {c["long"]:g} s in {c["w_long"]:.3f} s: '
          f'{c["marginal"]:.0f} simulated s per wall s for a longer drive '
          f'({c["end_to_end"]:.0f} end to end over the {c["long"]:g} s)')
    print(f'   the {c["long"]:g}-s file: {c["ticks"]} ticks; messages per topic: ' + ', '.join(
        f'{t.rsplit("/", 1)[-1]} {n}' for t, n in sorted(c['counts'].items())))
    print(f'   peer, the same drive written message by message (ros_messages, rclpy '
          f'serialize_message, mcap Writer.add_message): {c["peer_rate"]:.1f} simulated s '
          f'per wall s -> {c["marginal"] / c["peer_rate"]:.0f}x')
    print()
    print(f'D. The described rear-wheel-drive car (config/drivetrain_rwd.yaml: 9 inertias, '
          f'7 coordinates once its gears are eliminated, orders 2, 4, 6 and 1), throttle '
          f'{RWD_THROTTLE:g} held through the engine map, road load at the wheels, '
          f'{d["duration"]:g} s from {RWD_START:g} rad/s, outputs at 1 kHz.')
    print(f'   Reference: DOP853 rtol=atol=1e-12 of the assembled equations: '
          f'{d["ref_wall"]:.2f} s, {d["ref_nfev"]} f-evals; |spring torque| up to '
          f'{d["peak"]:.0f} N·m.')
    print(f'   project ChainSimulator.drive() h={STEP * 1e3:g} ms: {d["wall"]:.3f} s, '
          f'{d["rate"]:.0f} simulated s per wall s, torque error {d["error"]:.2e} N·m = '
          f'{d["error"] / d["peak"]:.1e} of the peak')
    for tol, wall, error, nfev in d['rungs']:
        print(f'    DOP853 {tol:<8.0e} {wall:8.3f} s  torque {error:.2e} N·m  {nfev} f-evals')
    print()
    print('E. Case D\'s car with a centrifugal pendulum absorber on its flywheel, tuned to '
          'order 2 (config/drivetrain_rwd_pendulum.yaml), the same drive.')
    print(f'   Reference: DOP853 rtol=atol=1e-12 of the full nonlinear equations (the swing a '
          f'coordinate, the mass matrix solved): {e["ref_wall"]:.2f} s, {e["ref_nfev"]} '
          f'f-evals; |spring torque| up to {e["peak"]:.0f} N·m.')
    print(f'   project ChainSimulator.drive() h={STEP * 1e3:g} ms: {e["wall"]:.3f} s, '
          f'{e["rate"]:.0f} simulated s per wall s, torque error {e["error"]:.2e} N·m = '
          f'{e["error"] / e["peak"]:.1e} of the peak')
    for tol, wall, error, nfev in e['rungs']:
        print(f'    DOP853 {tol:<8.0e} {wall:8.3f} s  torque {error:.2e} N·m  {nfev} f-evals')
    print()
    print_launch_cases(launch, combined)
    print()
    for line in _node_cycle.lines(node_cars, node_peer):
        print(line)
    print()
    print(f'Runtime.cycle (case B, {round(1e-3 / STEP)} steps of {STEP * 1e3:g} ms): '
          f'{per_cycle * 1e6:.0f} us a cycle '
          f'without the profiler, {calls:.0f} Python-level calls a cycle.')
    print('  cProfile, share of the profiled time by file: ' + ', '.join(
        f'{name} {share * 100:.0f} %' for name, share in files[:6]))
    print('  by function (own time):')
    for where, count, share in top:
        print(f'    {share * 100:5.1f} %  {count:5.1f} calls/cycle  {where}')
    print()
    print('Goals (speed and accuracy)' + (' -- --quick: short runs, fixed costs weigh more; '
                                'the full run decides:' if args.quick else ':'))
    for name, best in (('A', a_best), ('B', b['best'])):
        what = (f'{name}: {"paper case" if name == "A" else "throttle run-up"}, faster than the '
                'best peer at equal accuracy')
        if best is None:
            print(f'  {what}: no peer ran')
            continue
        kind = 'at equal accuracy' if best.reached else 'at its best accuracy (lower bound)'
        measured = f'{best.ratio:.1f}x vs {best.method} {best.setting} ({kind})'
        print(f'  {what}: {measured} -> '
              + results.goal(what, best.ratio >= GOAL_RATIO, measured, f'>= {GOAL_RATIO:g}x'))
    goals = (
        ('A: simulated s per wall s at the shipped step (run())', f'{a_project.rate:.0f}',
         f'>= {GOAL_RATE:g}', a_project.rate >= GOAL_RATE),
        ('B: simulated s per wall s at the shipped step, the core alone (drive())',
         f'{bp.rate:.0f}', f'>= {GOAL_RATE:g}', bp.rate >= GOAL_RATE),
        ('B: max shaft-torque error at the 1-kHz samples / peak, at the shipped step',
         f'{bp.torque_error / b["peak"]:.1e}', f'<= {GOAL_ACCURACY:g}',
         bp.torque_error / b['peak'] <= GOAL_ACCURACY),
        *rwd_goals('D: RWD car', d, ' (ChainSimulator.drive())'),
        *rwd_goals('E: RWD car with pendulum', e),
        ('C: simulate, simulated s per wall s with every topic at 1 kHz in the file',
         f'{c["marginal"]:.0f}, every topic {"complete" if c["every_topic"] else "INCOMPLETE"}',
         f'>= {GOAL_SIMULATE:g}', c['marginal'] >= GOAL_SIMULATE and c['every_topic'])
    ) + launch_goals(launch, combined) + (_node_cycle.goal(node_cars),)
    for what, measured, target, ok in goals:
        print(f'  {what}: {measured} ({target}) -> ' + results.goal(what, ok, measured, target))
    figures = (('B: the same run-up cycle by cycle (Runtime.cycle loop), simulated s per wall s',
                f'{b["cycle"].rate:.0f}'),
               ('C: the same drive written message by message (peer), simulated s per wall s',
                f'{c["peer_rate"]:.1f} ({c["marginal"] / c["peer_rate"]:.0f}x slower)'),
               ('Runtime.cycle, one 1-ms cycle of the run-up', f'{per_cycle * 1e6:.0f} us'))
    for what, value in figures:
        results.figure(what, value)
        print(f'  {what} (no goal): {value}')
    _results.save(results, args)
    print(f'(whole benchmark: {time.perf_counter() - started:.0f} s)')


if __name__ == '__main__':
    main()
