"""
Case H of bench_core: a node's 1-ms cycle of the launch cars, per phase of a launch.

What ChainRuntime.advance does each cycle, as the node's loop runs it: the
clutch's engagement put in force through set_driver (a Description
with_values of the pedal's engagement where it changed, nothing where the
pedal is held), then run(2, every=2) (two 0.5-ms steps and one output row
with the clutch's record). The launch car with
its spring absorber (config/drivetrain_rwd_launch_absorber.yaml) and with
its pendulum absorber (..._launch_pendulum.yaml), first gear, on the road,
the engine idling under its governor at throttle 0.3: 500 cycles idling
with the clutch open, 2200 while it comes in (engagement 0 → 1), 1300
stuck (the phases a twentieth as long with --smoke, too short to judge).
Each phase's cost a cycle is the best of 3 runs from the start (the first
run also builds the modes' matrices, which the later ones share). The
peer, in the same run: the rear-wheel-drive car's ChainSimulator cycle
(config/drivetrain_rwd.yaml, no switching element: run(2, every=2) alone).
"""

import time

from drivetrain_sim.core.hybrid import HybridSimulator, simulator_for
from drivetrain_sim.core.loads import EngineMap, IdleGovernor, RoadLoad, ThrottleTorque
from drivetrain_sim.files import description

CARS = (('launch car, spring absorber', 'config/drivetrain_rwd_launch_absorber.yaml'),
        ('launch car, pendulum absorber', 'config/drivetrain_rwd_launch_pendulum.yaml'))
PEER = 'config/drivetrain_rwd.yaml'
#: (name, first cycle, end) of the phases; the engagement ramps over 'engaging'.
PHASES = (('idle', 0, 500), ('engaging', 500, 2700), ('stuck', 2700, 4000))
GOAL_CYCLE = 250e-6        # s: a 1-kHz node's cycle leaves most of the core to the rest


def _engine():
    return ThrottleTorque(0.3, IdleGovernor(EngineMap(), 84.0))


def _launch_car(path):
    d = description.load(path).with_values({'clutch.engagement': 0.0, 'gearbox.gear': 1})
    sim = HybridSimulator(d, step=5e-4, load=RoadLoad(final_drive_ratio=1.0,
                                                      wheel_radius=0.31))
    sim.steady_start(84.0)
    sim.set_engine(_engine())
    return sim


def _cycles(sim, first, end, ramp):
    """Run the node's cycles first…end−1 (the engagement of each on its ramp)."""
    start, length = ramp
    for c in range(first, end):
        e = min(1.0, max(0.0, (c - start) / length))
        sim.set_driver({'clutch.engagement': e})      # as ChainRuntime._apply_driver
        sim.run(2, every=2)


def case_h(smoke=False, repeat=3):
    """
    Return {car: {phase: best s a cycle}} and the peer's s a cycle.

    smoke: phases a twentieth as long (seconds in all).
    """
    scale = 20 if smoke else 1
    phases = tuple((name, a // scale, b // scale) for name, a, b in PHASES)
    ramp = (phases[1][1], phases[1][2] - phases[1][1])
    cars = {}
    for name, path in CARS:
        best = {}
        for _ in range(repeat):
            sim = _launch_car(path)
            for phase, a, b in phases:
                started = time.perf_counter()
                _cycles(sim, a, b, ramp)
                took = (time.perf_counter() - started) / (b - a)
                best[phase] = min(best.get(phase, took), took)
        cars[name] = best
    peer = simulator_for(description.load(PEER), step=5e-4,
                         load=RoadLoad(final_drive_ratio=1.0, wheel_radius=0.31))
    peer.steady_start(84.0)
    peer.set_engine(_engine())
    count = phases[-1][2]
    best = None
    for _ in range(repeat):
        started = time.perf_counter()
        for _ in range(count):
            peer.run(2, every=2)
        took = (time.perf_counter() - started) / count
        best = took if best is None else min(best, took)
    return cars, best


def lines(cars, peer):
    """Return case H's printed lines."""
    out = ["H. A node's 1-ms cycle of the launch cars (set_driver of the engagement, "
           'run(2, every=2)), best of 3, a cycle in each phase:']
    for name, best in cars.items():
        out.append(f'   {name:<30} ' + '  '.join(
            f'{phase} {value * 1e6:5.0f} us' for phase, value in best.items())
            + f'  (worst {max(best.values()) / peer:.1f}x the peer)')
    out.append(f'   peer: the RWD car\'s ChainSimulator cycle (run(2, every=2), no switching): '
               f'{peer * 1e6:.0f} us')
    return out


def goal(cars):
    """Return case H's goal row (goal, measured, target, met)."""
    worst_car, worst_phase, worst = max(
        ((car, phase, value) for car, best in cars.items() for phase, value in best.items()),
        key=lambda item: item[2])
    return ("H: a node's 1-ms cycle of the launch cars, the worst phase (best of 3)",
            f'{worst * 1e6:.0f} us ({worst_car}, {worst_phase})',
            f'<= {GOAL_CYCLE * 1e6:.0f} us', worst <= GOAL_CYCLE)
