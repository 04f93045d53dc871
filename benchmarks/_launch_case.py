"""
Case E of bench_core: a clutch launch through backlash, the project against DOP853 with events.

The car of test/core/hybrid_reference.py (engine, dual-mass flywheel,
clutch, gearbox in first, propeller shaft with backlash, vehicle), an
engine order 2, the clutch let in over 1 s from an idling engine and a car
at rest, inputs held per 10-ms cycle. The reference is that module's DOP853
with every clutch switch and backlash kink located as an event, at
rtol = atol = 1e-11; the peer is the same integrator on a ladder of
tolerances, until it is as accurate as the project (max |shaft torque|
error over the 1-ms samples). The project: HybridSimulator at 1 ms, its
modes in the compiled chain kernel where they allow.

Case G: that car with the pendulum absorber of config/drivetrain_rwd_pendulum.yaml
on its flywheel and four engine orders (test/core/test_hybrid_pendulum.py's
car), launched from 100 rad/s as case F, then run up under 70 N·m from
1.6 s; its reference and peer hybrid_reference's DOP853 with events and the
pendulum's Lagrange equations.
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test',
                                'core'))
import hybrid_reference as R  # noqa: E402 (test/core: the independent reference)
import test_hybrid as T  # noqa: E402 (its car as a description, its spans)
import test_hybrid_pendulum as TP  # noqa: E402 (case G's car)

Y0 = [0.0, 80.0, 0.0, 80.0, 0.0, 0.0, 0.0, 0.0]


def spans(duration):
    """Return the launch's cycles: engagement ramped from 0.2 s over 1 s, Mg 40 N·m."""
    return T.cycles(duration, lambda t: float(np.clip((t - 0.2) / 1.0, 0.0, 1.0)),
                    lambda t: 40.0)


def g_spans(duration):
    """Return case G's cycles: case F's launch from 100 rad/s, then 70 N·m from 1.6 s."""
    return T.cycles(duration, lambda t: float(np.clip((t - 0.2) / 1.0, 0.0, 1.0)),
                    lambda t: 40.0 if t < 1.6 else 70.0)


def g_reference():
    """Return case G's reference: the car with its pendulum and four orders."""
    return R.Reference(T.LOAD, pendulum=TP.PENDULUM, orders=TP.ORDERS)


def peer(cycles, tolerance, reference=None, y0=Y0):
    """Run DOP853 with events at a tolerance; return (shaft torques at the samples, wall)."""
    ref = R.Reference(T.LOAD) if reference is None else reference()
    started = time.perf_counter()
    pieces = ref.run(y0, cycles, rtol=tolerance, atol=tolerance)
    wall = time.perf_counter() - started
    times = np.arange(1, round(cycles[-1][1] / T.STEP) + 1) * T.STEP
    states, _ = ref.sample(pieces, times)
    return T.shaft_torques(states), wall


def project(cycles, car=T.car, y0=Y0):
    """Run the HybridSimulator over the cycles; return (the simulator, wall)."""
    sim = T.HybridSimulator(car(), step=T.STEP, load=T.ConstantTorque(T.LOAD))
    sim.set_mean_torque(40.0)
    sim.set_state(T.fine_state(y0))
    sim.mode(sim._key).step_matrices(T.STEP)     # the first mode's matrices, not timed
    started = time.perf_counter()
    steps = np.full(len(cycles), T.CYCLE)
    engagement = np.array([c[2] for c in cycles])
    mean = np.array([c[3] for c in cycles])
    out, _ = sim.drive(steps, np.full(len(cycles), np.nan), mean, None, every=1,
                       clutch=engagement)
    wall = time.perf_counter() - started
    del out
    return sim, wall


def case_f(duration, cycles=None, car=T.car, reference=None, y0=Y0):
    """Return the measurements of case F over `duration` simulated seconds (or G's)."""
    cycles = spans(duration) if cycles is None else cycles
    reference_torques, ref_wall = peer(cycles, 1e-11, reference, y0)
    peak = float(np.max(np.abs(reference_torques)))
    # The project's torques at every step: run() a cycle at a time for the samples.
    sim = T.HybridSimulator(car(), step=T.STEP, load=T.ConstantTorque(T.LOAD))
    sim.set_mean_torque(cycles[0][3])
    sim.set_state(T.fine_state(y0))
    torques = []
    for _, _, e, mg in cycles:
        sim.set_engagement('clutch', e)
        sim.set_mean_torque(mg)
        torques.append(sim.run(T.CYCLE).torque('propshaft'))
    error = float(np.max(np.abs(np.concatenate(torques) - reference_torques)))
    timed, wall = project(cycles, car, y0)
    rungs, chosen = [], None
    for tolerance in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        got, peer_wall = peer(cycles, tolerance, reference, y0)
        rungs.append((tolerance, peer_wall, float(np.max(np.abs(got - reference_torques)))))
        if rungs[-1][2] <= error:
            chosen = rungs[-1]
            break
    reached = chosen is not None
    chosen = chosen or min(rungs, key=lambda r: r[2])
    return dict(duration=duration, wall=wall, rate=duration / wall, error=error, peak=peak,
                ref_wall=ref_wall, rungs=rungs, chosen=chosen, reached=reached,
                ratio=chosen[1] / wall,
                compiled=timed.compiled_steps / round(duration / T.STEP))


def case_g(duration):
    """Return the measurements of case G (the launch and run-up with the pendulum)."""
    return case_f(duration, g_spans(duration), TP.car, g_reference, TP.Y0)
