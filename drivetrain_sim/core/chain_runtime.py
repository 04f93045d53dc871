"""
The node's cycle of a described drivetrain: runtime.Runtime's interface on a ChainSimulator.

The paper's car keeps runtime.Runtime and its 6×6 Simulator untouched; a
node started with model.file (or model.description) drives a ChainRuntime
instead. Its parameters are core.parameters.model_specs(description): the
node's own plus every element quantity (propshaft.stiffness), which change
from the next physics step on (ChainSimulator.set_description). Inputs,
the engine map, the load and the stepping rules are the Runtime's: a
cycle holds the inputs' torque source over the period, a throttle reads
the engine map at every physics step, a non-finite state is reset.
"""

from dataclasses import dataclass

import numpy as np

from . import parameters as P
from .chain_analysis import modes
from .hybrid import simulator_for
from .elements.assembly import assemble
from .driver_inputs import CLUTCH, DriverInputs, GEAR
from .inputs import InputArbiter, STALE, THROTTLE
from .loads import ConstantTorque, IdleGovernor, ThrottleTorque
from .model import ParameterError
from .plausibility import judge, judge_clutches, Monitor, Verdict
from .runtime import Cycle, fast_batch, RESOLUTION_LIMIT, Runtime, steps_per_cycle


@dataclass(frozen=True)
class ChainComponents:
    """What a set of values builds for a chain: the description, the load, the map, the road."""

    description: object
    load: object
    engine_map: object
    road: object


def build_chain(description, values: dict) -> ChainComponents:
    """Check a complete set of values of a chain and build its ChainComponents."""
    values = P.check_values(values, P.model_specs(description))
    described = P.described(description, values)
    road = P.road_load(values)
    load = ConstantTorque(values['load.torque']) if values['load.model'] == 'constant' else road
    step = values['timing.step']
    fastest = float(max(modes(assemble(described)).frequencies, default=0.0))
    if fastest * step > RESOLUTION_LIMIT:
        raise ParameterError(
            f'the fastest natural frequency, {fastest:.6g} rad/s, is beyond what the physics '
            f'step {step:g} s resolves: it must be at most {RESOLUTION_LIMIT / step:.6g} rad/s '
            '(lower a stiffness or raise an inertia)')
    return ChainComponents(described, load, P.engine_map(values), road)


class _State:
    """The node's view of a ChainSimulator's state: time, y, phase (crank angle), set_state."""

    def __init__(self, chain):
        self.chain = chain

    @property
    def time(self):
        return self.chain.time

    @property
    def y(self):
        return self.chain.z[:-2].copy()

    @property
    def phase(self):
        ce, fe = self.chain.engine_at
        return self.chain.crank_offset + fe * self.chain.z[2 * ce]

    # offline.drive finds the steps to each tick from these, as on a Simulator.
    @property
    def _time_origin(self):
        return self.chain._time_origin

    @property
    def _steps(self):
        return self.chain._steps

    @property
    def mean_torque(self):
        """Mg now, N·m."""
        return float(self.chain.z[-2])

    def set_state(self, y, phase=0.0, time=0.0):
        self.chain.set_state(y, crank_angle=phase, time=time)


class ChainRuntime:
    """Parameters, inputs and the ChainSimulator of one node running a described chain."""

    def __init__(self, description, values=None):
        """Start from the description's defaults with `values` over them; raise ParameterError."""
        self.specs = P.model_specs(description)
        merged = P.model_defaults(description)
        merged.update(values or {})
        self.base = description
        self.values = P.check_values(merged, self.specs)
        self.components = build_chain(description, self.values)
        self.cycle_steps = steps_per_cycle(self.values)
        self.fast_batch = fast_batch(self.values)
        self.step = self.values['timing.step']
        self.period = self.cycle_steps * self.step
        self.chain = simulator_for(self.components.description, step=self.step,
                                   load=self.components.load)
        self.sim = _State(self.chain)
        self.inputs = InputArbiter(self.values['input_timeout'])
        d = self.components.description
        self.driver = DriverInputs(
            next((e for e in d.couplings if e.KIND == 'clutch'), None),
            next((e for e in d.couplings if e.KIND == 'gearbox'), None),
            self.values['input_timeout'])
        self.faults = 0
        self.plausibility = Monitor()
        self._reported = set()
        self.reset()

    @property
    def assembly(self):
        """Return the assembled chain (names, springs, engine and load indices)."""
        return self.chain.assembly

    # -- parameters --------------------------------------------------------
    def propose(self, changes: dict):
        """Validate changes against the rest; return the new values and components."""
        for name in changes:
            spec = self.specs.get(name)
            if spec is not None and not spec.live and changes[name] != self.values[name]:
                raise ParameterError(f'{name} cannot change while the node runs: '
                                     'set it at start (--ros-args -p or a params file)')
        values = dict(self.values)
        values.update(P.check_values(changes, self.specs))
        for box in (e for e in self.base.couplings if e.KIND == 'gearbox'):
            if values.get(f'{box.name}.gear') == 0 and changes.get(f'{box.name}.gear') == 0:
                # Neutral parts the chain in two, which the checks of a parameter set
                # (the natural frequencies of one connected chain) cannot take.
                raise ParameterError(
                    f'{box.name}.gear = 0 (neutral) is not allowed as a parameter: it parts '
                    f'the drivetrain at {box.name}; select neutral with driver/gear 0 (the '
                    f'clutch released), or give a gear 1 to {len(box.ratios)}')
        return values, build_chain(self.base, values)

    def apply(self, changes: dict) -> None:
        """Apply validated changes from the next physics step on; motion stays continuous."""
        values, components = self.propose(changes)
        self.values, self.components = values, components
        self.chain.set_description(components.description)
        self.chain.set_load(components.load)
        self.inputs.timeout = values['input_timeout']
        self.driver.timeout = values['input_timeout']

    # -- state ---------------------------------------------------------------
    def reset(self) -> None:
        """Back to the steady state at initial.speed; time and parameters are kept."""
        time = self.chain.time
        self.chain.steady_start(self.values['initial.speed'])
        self.chain.set_state(self.chain.z[:-2].copy(), crank_angle=0.0, time=time)

    def offer(self, topic: str, value: float, now: float) -> None:
        """Take an engine or driver input (driver_inputs); raise ParameterError if refused."""
        if topic in (CLUTCH, GEAR):
            clutch = self.driver.clutch
            engaged = (self.chain.description.element(clutch.name).engagement
                       if clutch is not None else 0.0)
            self.driver.offer(topic, value, now, engaged)
            return
        self.inputs.offer(topic, value, now)

    def _apply_driver(self, now):
        """Put the driver's clutch engagement and gear in force for the next steps."""
        changes = {}
        d = self.driver
        if d.clutch is not None:
            key = f'{d.clutch.name}.engagement'
            changes[key] = d.engagement_at(now, self.values[key])
        if d.gearbox is not None and d.gear is not None:
            changes[f'{d.gearbox.name}.gear'] = d.gear
        if changes:
            # Only a chain with a clutch or a gearbox has changes (a HybridSimulator); a
            # pedal held still builds nothing (HybridSimulator.set_driver).
            self.chain.set_driver(changes)

    def cycle(self, now: float) -> Cycle:
        """Advance one publish period with the mean torque the inputs give at `now`."""
        return self.advance(self.cycle_steps, now)

    def _engine(self, now):
        torque, source, changed = self.inputs.mean_torque(
            now, None, None, self.values['engine.mean_torque'])
        return torque, source, changed, self._throttle(source)

    def advance(self, steps: int, now: float) -> Cycle:
        """Advance `steps` physics steps with the torque chosen at `now` (outputs: one row)."""
        torque, source, changed, pedal = self._engine(now)
        self._apply_driver(now)
        engine = self.chain.engine
        if pedal is not None:
            if not (type(engine) is ThrottleTorque and engine.throttle == pedal
                    and engine.engine_map is self.components.engine_map):
                self.chain.set_engine(ThrottleTorque(pedal, self.components.engine_map))
        else:
            self.chain.set_mean_torque(torque)
        # run() steps and gives the end as one row: the outputs computed once.
        out = (self.chain.run(steps, every=steps) if steps > 0 else
               self.chain.outputs_of(self.chain.z[None, :], np.array([self.chain.time])))
        if not self.chain.is_finite():
            self.faults += 1
            self.reset()
            return Cycle(None, source, changed, True)
        a = self.assembly
        self.plausibility.observe(out.speeds[0, a.engine], out.speeds[0, a.load])
        self._observe_swings(out)
        return Cycle(out, source, changed, False)

    def drive(self, steps, throttle, torque, clutch=None, gear=None):
        """
        Run cycles of held inputs (ChainSimulator.drive) until the first non-finite one.

        As Runtime.drive, so offline.drive re-runs a node's recording of a
        chain by the node's rule: (ChainOutputs of the good cycles, cycles
        run, fault); after a non-finite cycle the run is reset. clutch,
        gear: the engagement and gear of each cycle (driver_schedule), or None.
        """
        driver = {k: v for k, v in (('clutch', clutch), ('gear', gear)) if v is not None}
        out, done = self.chain.drive(steps, throttle, torque, self.components.engine_map,
                                     **driver)
        if self.chain.is_finite():
            self._observe(out)
            return out, done, False
        self.faults += 1
        self.reset()
        return _head(out, max(0, done - 1)), done, True

    def driver_schedule(self, ticks, cutoffs, times, topics, values):
        """
        Offer driver inputs tick by tick as the node does; return the columns of each tick.

        The node offers what arrived before a tick (time < its cutoff) against
        the engagement in force then, and puts in force at the tick t the
        latest fresh engagement (else clutch.engagement) and the latest gear
        (_apply_driver). Returns ({'clutch': engagements, 'gear': gears} of
        the ticks, None where the chain has neither, accepted, reasons) for
        drive(); the driver's state moves on as the node's.
        """
        d = self.driver
        described = self.chain.description
        engaged = (described.element(d.clutch.name).engagement
                   if d.clutch is not None else 0.0)
        gear = described.element(d.gearbox.name).gear if d.gearbox is not None else 0
        n = len(ticks)
        clutch, gears = np.empty(n), np.empty(n, dtype=np.int64)
        accepted, reasons = np.ones(len(times), dtype=bool), [''] * len(times)
        i = 0
        for k in range(n):
            while i < len(times) and times[i] < cutoffs[k]:
                value = values[i].item() if isinstance(values[i], np.generic) else values[i]
                if topics[i] == GEAR and isinstance(value, float) and value.is_integer():
                    value = int(value)      # as the node's Int32 (a refusal names 9, not 9.0)
                try:
                    d.offer(topics[i], value, float(times[i]), engaged)
                except ParameterError as error:
                    accepted[i], reasons[i] = False, str(error)
                i += 1
            if d.clutch is not None:
                engaged = d.engagement_at(float(ticks[k]),
                                          self.values[f'{d.clutch.name}.engagement'])
            clutch[k] = engaged
            gears[k] = d.gear if d.gear is not None else gear
        columns = {'clutch': clutch if d.clutch is not None else None,
                   'gear': gears if d.gearbox is not None else None}
        return columns, accepted, reasons

    #: A schedule's throttle with stale ticks idling under a governor: the Runtime's rule.
    governed = Runtime.governed

    def _throttle(self, source):
        if source == THROTTLE:
            return self.inputs.throttle
        if source == STALE and isinstance(self.components.engine_map, IdleGovernor):
            return 0.0
        return None

    def cycles(self, count: int, now: float):
        """Advance `count` publish periods in one kernel call; (ChainOutputs rows, Cycle)."""
        torque, source, changed, pedal = self._engine(now)
        self._apply_driver(now)
        if pedal is not None:
            throttle, torques = np.full(count, pedal), np.zeros(count)
        else:
            throttle, torques = np.full(count, np.nan), np.full(count, torque)
        out, done = self.chain.drive(self.cycle_steps, throttle, torques,
                                     self.components.engine_map)
        if self.chain.is_finite():
            self._observe(out)
            return out, Cycle(out, source, changed, False)
        self.faults += 1
        self.reset()
        good = max(0, done - 1)
        out = self.chain.outputs_of(np.empty((0, len(self.chain.z))), np.empty(0)) \
            if good == 0 else _head(out, good)
        return out, Cycle(None, source, changed, True)

    def _observe(self, out):
        a = self.assembly
        self.plausibility.observe_many(out.speeds[:, a.engine], out.speeds[:, a.load])
        self._observe_swings(out)

    def _observe_swings(self, out):
        """Give the pendulums' swings to the plausibility monitor (where there are any)."""
        if self.assembly.pendulums:
            self.plausibility.observe_swings(
                out.pendulum_names, [e.travel for e, _, _ in self.assembly.pendulums],
                out.swings)

    def plausible(self):
        """Judge the speeds published since the last call (plausibility.Verdict)."""
        values = self.values
        load = values['load.torque'] if values['load.model'] == 'constant' else None
        verdict = judge(self.plausibility.take(), values['engine.stall_speed'], load,
                        self.sim.mean_torque)
        clutches = getattr(self.chain, 'fine', None)
        if clutches is None or not clutches.clutches:
            return verdict
        extra = judge_clutches(clutches.clutches, self.chain.slip_energy, self._reported)
        return Verdict(verdict.warnings + tuple(extra), verdict.window)

    def steps_until(self, time: float) -> int:
        """Whole physics steps from the present simulation time to `time` (>= 0)."""
        return max(0, int(np.floor((time - self.chain.time) / self.step + 1e-6)))

    def vehicle_speed(self, load_speed):
        """Return the vehicle speed, m/s, at the load inertia's speed."""
        return self.components.road.vehicle_speed(load_speed)


def _head(out, count):
    """Return the first `count` rows of a ChainOutputs of rows."""
    from dataclasses import fields, replace
    return replace(out, **{f.name: getattr(out, f.name)[:count] for f in fields(out)
                           if not isinstance(getattr(out, f.name), tuple)})
