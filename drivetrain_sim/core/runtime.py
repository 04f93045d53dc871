"""
The node's simulation without ROS: parameters, inputs, one cycle at a time.

The node (a thin rclpy shell) and the offline tools drive the same Runtime,
so the same parameters and inputs give the same numbers everywhere. A cycle
is one publish period: the mean torque's source is chosen from the inputs
(see inputs.py) and held over the period (a throttle's torque is read from
the engine map at every physics step), and the Simulator advances the
period's whole number of physics steps.
"""

from dataclasses import dataclass, fields
import math

import numpy as np

from . import parameters as P
from .analysis import undamped_modes
from .inputs import InputArbiter, STALE, THROTTLE
from .loads import IdleGovernor, ThrottleTorque
from .plausibility import judge, Monitor
from .model import ParameterError
from .simulator import ConstantTorque, Outputs, Simulator

#: Highest natural frequency × step the node accepts: at 1 the fastest mode
#: still gets 6 steps a period, so its motion is resolved in what is published
#: and a speed-dependent load or an engine-order frequency, held over a step,
#: stays accurate.
RESOLUTION_LIMIT = 1.0


@dataclass(frozen=True)
class Components:
    """What a set of parameter values builds: the model, the load, the engine map, the road."""

    drivetrain: object
    load: object
    engine_map: object
    road: object


def build(values: dict) -> 'Components':
    """Check a complete set of values and build its Components; raise ParameterError."""
    values = P.check_values(values)
    drivetrain = P.drivetrain(values)
    road = P.road_load(values)
    load = ConstantTorque(values['load.torque']) if values['load.model'] == 'constant' else road
    engine_map = P.engine_map(values)
    step = values['timing.step']
    fastest = float(undamped_modes(drivetrain).frequencies.max())
    if fastest * step > RESOLUTION_LIMIT:
        raise ParameterError(
            f'the fastest natural frequency, {fastest:.6g} rad/s, is beyond what the physics '
            f'step {step:g} s resolves: it must be at most {RESOLUTION_LIMIT / step:.6g} rad/s '
            '(lower a stiffness or raise an inertia)')
    if drivetrain.excitation_order == 0.0 and drivetrain.excitation_frequency * step > \
            RESOLUTION_LIMIT:
        raise ParameterError(
            f'excitation.frequency = {drivetrain.excitation_frequency:g} rad/s is beyond what '
            f'the physics step resolves: it must be at most {RESOLUTION_LIMIT / step:.6g} rad/s')
    return Components(drivetrain, load, engine_map, road)


def fast_batch(values: dict) -> int:
    """Publish periods a fast-mode node runs per take of its inputs (a whole number)."""
    batch = values['timing.fast_batch']
    if batch != int(batch):
        raise ParameterError(f'timing.fast_batch = {batch:g} is not allowed: it must be a '
                             'whole number in [1, 1000]')
    return int(batch)


def steps_per_cycle(values: dict) -> int:
    """Physics steps in one publish period; refuse a rate that is not a whole number of steps."""
    ratio = 1.0 / (values['publish_rate'] * values['timing.step'])
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * n:
        raise ParameterError(
            f"publish_rate = {values['publish_rate']:g} Hz is not allowed with timing.step = "
            f"{values['timing.step']:g} s: the period must be a whole number of steps")
    return n


def _rows(out, count):
    """Return the first `count` rows of an Outputs of arrays."""
    return Outputs(**{f.name: getattr(out, f.name)[:count] for f in fields(Outputs)})


@dataclass(frozen=True)
class Cycle:
    """What one cycle did: outputs (None after a non-finite reset), the torque source."""

    outputs: object
    source: str
    stale_changed: bool
    fault: bool


class Runtime:
    """Parameters, inputs and the Simulator of one node (or one offline run)."""

    def __init__(self, values=None):
        """Start from the defaults with `values` (ROS names) over them; raise ParameterError."""
        merged = P.defaults()
        merged.update(values or {})
        self.values = P.check_values(merged)
        if self.values['model.file'] or self.values['model.description']:
            # A described chain steps in chain_runtime.ChainRuntime (the node) and
            # chain_simulator (simulate, sweep); this Runtime (replay) does not: say so.
            raise ParameterError(
                f"model.file = {self.values['model.file'] or '(inline description)'!r}: "
                "this tool runs the paper's three-mass car only; a described drivetrain runs "
                'in drivetrain_node, `drivetrain-sim simulate` (a scenario or its recording), '
                '`sweep`, `analyze` and `tune` (replay does not run one yet)')
        self.components = build(self.values)
        self.cycle_steps = steps_per_cycle(self.values)
        self.fast_batch = fast_batch(self.values)
        self.step = self.values['timing.step']
        self.period = self.cycle_steps * self.step
        self.sim = Simulator(self.components.drivetrain, step=self.step,
                             load=self.components.load)
        self.inputs = InputArbiter(self.values['input_timeout'])
        self.faults = 0
        self.plausibility = Monitor()
        self.reset()

    # -- parameters --------------------------------------------------------
    def propose(self, changes: dict) -> tuple[dict, Components]:
        """
        Validate changes against the rest; return the new values and Components.

        Nothing is applied: a refused change leaves everything as it was.
        """
        for name in changes:
            spec = P.SPECS.get(name)
            if spec is not None and not spec.live and changes[name] != self.values[name]:
                raise ParameterError(f'{name} cannot change while the node runs: '
                                     'set it at start (--ros-args -p or a params file)')
        values = dict(self.values)
        values.update(P.check_values(changes))
        return values, build(values)

    def apply(self, changes: dict) -> None:
        """Apply validated changes from the next physics step on; motion stays continuous."""
        values, components = self.propose(changes)
        self.values, self.components = values, components
        self.sim.set_params(components.drivetrain)
        self.sim.set_load(components.load)
        self.inputs.timeout = values['input_timeout']

    # -- state ---------------------------------------------------------------
    def reset(self) -> None:
        """Back to the steady state at initial.speed; time and parameters are kept."""
        time = self.sim.time
        self.sim.steady_start(self.values['initial.speed'])
        self.sim.set_state(self.sim.y, phase=0.0, time=time)

    def offer(self, topic: str, value: float, now: float) -> None:
        """Take an input from engine/torque or engine/throttle; raise ParameterError if refused."""
        self.inputs.offer(topic, value, now)

    def cycle(self, now: float) -> Cycle:
        """Advance one publish period with the mean torque the inputs give at `now`."""
        return self.advance(self.cycle_steps, now)

    def advance(self, steps: int, now: float) -> Cycle:
        """Advance `steps` physics steps with the torque chosen at `now`."""
        torque, source, changed = self.inputs.mean_torque(
            now, None, None, self.values['engine.mean_torque'])
        engine = self.sim.engine
        throttle = self._throttle(source)
        if throttle is not None:
            # The map is read at every physics step, as the engine speed moves.
            if not (type(engine) is ThrottleTorque and engine.throttle == throttle
                    and engine.engine_map is self.components.engine_map):
                engine = ThrottleTorque(throttle, self.components.engine_map)
            self.sim.set_engine(engine)
        else:
            self.sim.set_mean_torque(torque)
        out = self.sim.advance(steps)
        if not self.sim.is_finite():
            self.faults += 1
            self.reset()
            return Cycle(None, source, changed, True)
        self.plausibility.observe(out.engine_speed, out.vehicle_speed)
        return Cycle(out, source, changed, False)

    def _throttle(self, source):
        """Return the pedal the engine map is read with, or None for a constant Mg."""
        if source == THROTTLE:
            return self.inputs.throttle
        if source == STALE and isinstance(self.components.engine_map, IdleGovernor):
            # Stale inputs mean a pedal of 0: with a governor the engine idles.
            return 0.0
        return None

    def governed(self, throttle, stale):
        """Return a schedule's throttle with stale ticks at a pedal of 0 when a governor idles."""
        if isinstance(self.components.engine_map, IdleGovernor) and np.any(stale):
            return np.where(stale, 0.0, throttle)
        return throttle

    def plausible(self):
        """Judge the speeds published since the last call (plausibility.Verdict)."""
        values = self.values
        load = values['load.torque'] if values['load.model'] == 'constant' else None
        return judge(self.plausibility.take(), values['engine.stall_speed'], load,
                     self.sim.mean_torque)

    def cycles(self, count: int, now: float) -> tuple[Outputs, Cycle]:
        """
        Advance `count` publish periods with the torque chosen at `now`, in one kernel call.

        Returns (Outputs of each good cycle's end, as arrays; the Cycle): a
        fast-mode node's batch. After a non-finite state the run is reset, as
        advance() does, and the Cycle says fault; the cycles before it are kept.
        """
        torque, source, changed = self.inputs.mean_torque(
            now, None, None, self.values['engine.mean_torque'])
        pedal = self._throttle(source)
        if pedal is not None:
            throttle, torques = np.full(count, pedal), np.zeros(count)
        else:
            throttle, torques = np.full(count, np.nan), np.full(count, torque)
        out, _, fault = self.drive(self.cycle_steps, throttle, torques)
        return out, Cycle(None if fault else out, source, changed, fault)

    def drive(self, steps, throttle, torque):
        """
        Run cycles of held inputs (Simulator.drive) until the first non-finite one.

        Returns (Outputs of the good cycles, cycles run, fault). After a
        non-finite cycle the run is reset, as advance() does, and that
        cycle's outputs are left out.
        """
        out, done = self.sim.drive(steps, throttle, torque, self.components.engine_map)
        if self.sim.is_finite():
            self.plausibility.observe_many(out.engine_speed, out.vehicle_speed)
            return out, done, False
        self.faults += 1
        self.reset()
        return _rows(out, max(0, done - 1)), done, True

    def steps_until(self, time: float) -> int:
        """Whole physics steps from the present simulation time to `time` (>= 0)."""
        return max(0, math.floor((time - self.sim.time) / self.step + 1e-6))

    def vehicle_speed(self, shaft_speed: float) -> float:
        """Return the vehicle speed, m/s, at a shaft speed (wheel radius and final drive)."""
        return self.components.road.vehicle_speed(shaft_speed)
