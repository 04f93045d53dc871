"""
`drivetrain-sim simulate` of a described drivetrain (model.file): a scenario to MCAP.

The scenario's input (throttle through the engine map, or a torque) is taken
one a publish period, held over it, as the node takes its inputs; the chain
steps in one ChainSimulator.drive() (the compiled chain kernel). Written, one
message a tick on the node's topics:

- drivetrain/joint_states (sensor_msgs/JointState): every inertia by name,
  its angle (rad) and speed (rad/s); effort: the external torque on it
  (the engine torque on the engine's inertia, minus the road load on the
  load's, 0 elsewhere), N·m;
- drivetrain/spring_torques (JointState): every spring by its element's
  name, twist (rad), twist rate (rad/s) and torque (N·m);
- drivetrain/shaft_torque, drivetrain/absorber_torque (Float64) where the
  description has a spring named shaft or absorber (the paper's roles);
- drivetrain/clutch (JointState), where the description has clutches: each
  by name, position: its slip angle φa − φb (rad), velocity: its slip speed
  (rad/s, 0 while stuck), effort: the torque it passes from a to b (N·m);
  drivetrain/clutch_slip_energy (Float64): the first clutch's slip energy
  dissipated since the start, J;
- the input topic, as received; driver/clutch (Float64, the engagement)
  and driver/gear (Int32) where the scenario gives them, one a tick.

The recording's parameters hold model.description (the description's text)
and the element quantities, so `analyze --config REC.mcap` needs no other
file, and `simulate REC.mcap` re-runs it (from_recording: its parameters and
its input of each tick) with the divergence report of the paper's car: the
first tick, and the inertia or spring, where the re-run departs from it.

A recording of the node running a chain (or of such a re-run) is re-run as
ros/simulate.py re-runs the paper car's: a core.chain_runtime.ChainRuntime
driven by core.offline.drive through the recorded ticks, its inputs as they
arrived (driver/clutch and driver/gear among them, taken by the node's
rule: ChainRuntime.driver_schedule) and its live parameter changes at their
stamps, each acting from the first tick after it (lockstep: bit for bit, tested); the re-run's file
holds the inputs and changes as taken. A recorded change of a parameter
given with --set is skipped, as for the paper's car.
"""

from dataclasses import dataclass, fields, replace
import os

import numpy as np

from ..core import parameters as P
from ..core.hybrid import HybridSimulator, simulator_for
from ..core.driver_inputs import CLUTCH, GEAR
from ..core.errors import UserError
from ..core.inputs import THROTTLE
from ..core.loads import ConstantTorque, ThrottleTorque
from ..core.offline import Event, Inputs, PARAMETERS, Sink
from ..core.runtime import steps_per_cycle
from ..files import cdr_encode
from ..files import output_encoding as E
from ..files import description as D

_NS = 1_000_000_000


def run_values(scenario, assignments):
    """Return the checked values of a scenario and --set over it, with its Description."""
    from ..files.config import parse_assignment
    flat = dict(scenario.parameters)
    flat.update(dict(parse_assignment(a) for a in assignments))
    flat = D.with_text(flat)
    description = D.from_values(flat)
    values = dict(P.model_defaults(description),
                  **P.check_values(flat, P.model_specs(description)))
    return values, P.described(description, values)


@dataclass(frozen=True)
class NodeRecording:
    """A node's recording of a chain, set up for offline.drive: the node's rule replayed."""

    runtime: object         # core.chain_runtime.ChainRuntime at the recorded start
    ticks: np.ndarray       # simulation times of the recorded outputs, s
    events: list            # offline.Inputs of each input topic, offline.Events of changes
    epoch_ns: int           # stamp = epoch + simulation time


def from_recording(path, assignments=(), namespace=None):
    """
    Return (what to run, ChainRun) re-running a described drivetrain's recording.

    The recording's parameters (model.description among them: no other file
    is read) are the run's; --set replaces a parameter, except what its
    ticks fix (the step, mode, rate and duration) and the description.
    A recording of simulate from a scenario (one input a tick, stamped with
    it, ticks one a period from t = 0, no change) gives a Scenario of those
    inputs, held over each tick as it was taken; any other (the node's, a
    re-run's) gives a NodeRecording: its inputs as they arrived and its live
    parameter changes at their stamps, each acting from the first tick after
    it (offline.drive, the paper car's re-run rule), the recorded change of a
    parameter given with --set skipped.
    """
    from ..files.chain_recording import read_chain
    from ..files.config import parse_assignment
    from ..files.scenario import Scenario
    from .simulate import RECORDED_TICKS
    from .recorder import read_parameters
    run = read_chain(path, namespace)
    changes = read_parameters(path)[1]
    fixed = sorted({parse_assignment(a)[0] for a in assignments}
                   & set(RECORDED_TICKS + ('timing.step', 'model.file', 'model.description')))
    if fixed:
        raise UserError(f"--set {', '.join(fixed)}: a re-run of a recording runs its "
                        'recorded drivetrain on its recorded ticks, which fix this; give a '
                        'scenario to choose it')
    description = D.from_values(run.parameters)
    specs = P.model_specs(description)
    parameters = {k: v for k, v in run.parameters.items() if k in specs}
    values = dict(P.model_defaults(description), **P.check_values(parameters, specs))
    period = steps_per_cycle(values) * values['timing.step']
    time = run.time
    if len(run.received) != 1 or not np.array_equal(
            run.received[run.input_topic][0], run.stamps) or not np.allclose(
            time, period * np.arange(1, time.size + 1), rtol=0, atol=1e-9):
        return _node_recording(run, description, specs, parameters, changes,
                               assignments), run
    parameters['timing.duration'] = float(period * time.size)
    # The clutch and gear of each tick, where simulate wrote them (one a tick, at it).
    driver = {topic: tuple(values.tolist()) for topic, (stamps, values) in run.driver.items()
              if np.array_equal(stamps, run.stamps)}
    scenario = Scenario(duration=float(period * time.size),
                        times=tuple(period * np.arange(time.size)), topic=run.input_topic,
                        values=tuple(run.inputs), interpolation='step', parameters=parameters,
                        clutch=driver.get(CLUTCH, ()), gear=driver.get(GEAR, ()))
    overrides = {parse_assignment(a)[0] for a in assignments}
    kept = _kept(changes, specs, overrides, _epoch(run))
    return (RecordedScenario(scenario, kept) if kept else scenario), run


def _node_recording(run, description, specs, parameters, changes, assignments):
    """Return the NodeRecording of a node's chain recording (from_recording)."""
    from ..core.chain_runtime import ChainRuntime
    from ..files.config import parse_assignment
    overrides = P.check_values(dict(parse_assignment(a) for a in assignments), specs)
    epoch = _epoch(run)
    events = [Inputs(topic, (stamps - epoch) / 1e9, values)
              for topic, (stamps, values) in {**run.received, **run.driver}.items()]
    events += [Event(t, PARAMETERS, '', change)
               for t, change in _kept(changes, specs, overrides, epoch)]
    runtime = ChainRuntime(description, dict(parameters, **overrides))
    ticks = run.time
    if run.parameters.get('run.mode') == 'external':
        # The node starts its clock at the first tick it receives.
        runtime.sim.set_state(runtime.sim.y, time=float(ticks[0]))
    return NodeRecording(runtime, ticks, events, epoch)


def _epoch(run):
    return int(run.parameters.get('run.epoch_ns', 0) or 0)


def _kept(changes, specs, overrides, epoch):
    """Return [(simulation time s, change)] of the recorded changes, --set's names left out."""
    kept = []
    for time_ns, change in changes:
        change = {k: v for k, v in change.items() if k in specs and k not in overrides}
        if change:
            kept.append(((time_ns - epoch) / 1e9, change))
    return kept


@dataclass(frozen=True)
class RecordedScenario:
    """A recording of simulate with parameter changes: its Scenario and the changes, s."""

    scenario: object
    changes: list


class _Collect(Sink):
    """Keep what offline.drive reports: the outputs, the inputs as taken, the changes."""

    def __init__(self):
        self.outputs, self.inputs, self.changes, self.refusals = [], {}, [], []
        self.effect = []        # (ticks, sources, torque, throttle, ages) blocks

    def on_inputs_in_effect(self, ticks, sources, torque, throttle, ages):
        self.effect.append((np.asarray(ticks, float), np.asarray(sources), np.asarray(torque),
                            np.asarray(throttle), np.asarray(ages)))

    def on_inputs(self, topic, times, values, accepted, reasons):
        self.refusals += [r for r, ok in zip(reasons, accepted.tolist()) if not ok]
        times_, values_ = self.inputs.setdefault(topic, ([], []))
        times_.append(np.asarray(times, float))
        values_.append(np.asarray(values, float))

    def on_events(self, events):
        for event, accepted, reason in events:
            if not accepted:
                self.refusals.append(reason)
            elif event.kind == PARAMETERS:
                self.changes.append((event.time, event.value))

    def on_outputs(self, times, outputs):
        self.outputs.append(outputs)


def _in_effect(blocks, outputs, runtime):
    """
    Return E.InputsInEffect of the outputs' ticks from offline.drive's blocks, or None.

    A throttle's Mg is the engine map (of the run's start values) at the
    tick's engine speed, as the paper car's re-run reports it.
    """
    if not blocks:
        return None
    ticks, sources, torque, throttle, ages = (np.concatenate(p) for p in zip(*blocks))
    at = np.clip(np.searchsorted(ticks, np.asarray(outputs.time, float)), 0, len(ticks) - 1)
    pedal, mean = throttle[at], torque[at].astype(float)
    engine_map = P.engine_map(runtime.values)
    speeds = outputs.speeds[:, runtime.assembly.engine]
    rows = np.flatnonzero(~np.isnan(pedal))
    mean[rows] = engine_map.mean_torque_many(pedal[rows], speeds[rows])
    return E.InputsInEffect.many(sources[at], mean, pedal, ages[at])


def _joined(parts):
    """Return one ChainOutputs of the rows of several (offline.drive's blocks)."""
    first = parts[0]
    return replace(first, **{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                             for f in fields(first)
                             if not isinstance(getattr(first, f.name), tuple)})


def drive(scenario, assignments=(), changes=()):
    """
    Drive the described chain of a scenario; return (values, sim, outputs, inputs, done).

    changes: [(time s, {name: value})] applied as the node does, from the
    first tick after their time (offline.drive's rule: the tick less half a
    step is past it), the drive split there; values: those it started with.
    """
    from ..core.chain_runtime import build_chain
    values, description = run_values(scenario, assignments)
    step = values['timing.step']
    cycle_steps = steps_per_cycle(values)
    period = cycle_steps * step
    duration = values.get('timing.duration') or scenario.duration
    ticks = round(duration / period)
    if ticks < 2:
        raise UserError(f'{scenario.parameters.get("model.file") or "the scenario"}: fewer '
                        'than two ticks to simulate')
    starts = period * np.arange(ticks)
    inputs = scenario.values_at(starts)
    engine_map = P.engine_map(values)
    load = (ConstantTorque(values['load.torque']) if values['load.model'] == 'constant'
            else P.road_load(values))
    sim = simulator_for(description, step=step, load=load)
    driver = _driver_inputs(scenario, starts, sim)
    sim.driver_inputs = driver
    if scenario.topic == THROTTLE:
        throttle, torque = inputs, np.zeros(ticks)
        sim.set_engine(ThrottleTorque(float(inputs[0]), engine_map))
    else:
        throttle, torque = np.full(ticks, np.nan), inputs
        sim.set_mean_torque(float(inputs[0]))
    sim.steady_start(values['initial.speed'])
    ends = period * np.arange(1, ticks + 1) - 0.5 * step
    marks = [(int(np.searchsorted(ends, t, side='right')), change) for t, change in changes]
    start, now, parts, done = dict(values), dict(values), [], 0
    for m, change in marks + [(ticks, None)]:
        if m > done:
            out, ran = sim.drive(cycle_steps, throttle[done:m], torque[done:m], engine_map,
                                 **{k: v[done:m] for k, v in driver.items()
                                    if v is not None})
            parts.append(out)
            whole, done = ran == m - done, done + ran
            if not whole:
                break                       # a non-finite cycle: the drive stops there
        if change is not None:
            now.update(P.check_values(change, P.model_specs(description)))
            components = build_chain(description, now)
            sim.set_description(components.description)
            sim.set_load(components.load)
            engine_map = components.engine_map
    return start, sim, _joined(parts), inputs, done


#: An engagement at or below this counts as released where a scenario changes gear.
RELEASED = 1e-9


def _driver_inputs(scenario, starts, sim):
    """Return the clutch and gear of each tick for HybridSimulator.drive (checked)."""
    if not (scenario.clutch or scenario.gear):
        return {}
    if not isinstance(sim, HybridSimulator) or (
            scenario.clutch and not sim.fine.clutches) or (
            scenario.gear and not sim.fine.gearboxes):
        raise UserError('the scenario gives clutch or gear points, but the drivetrain has no '
                        'clutch or gearbox to take them (model.file)')
    clutch = scenario.clutch_at(starts) if scenario.clutch else None
    gear = scenario.gear_at(starts) if scenario.gear else None
    if gear is not None:
        box = sim.fine.gearboxes[0]
        bad = [int(g) for g in gear if not 0 <= g <= len(box.ratios)]
        if bad:
            raise UserError(f'gear = {bad[0]} is not allowed: {box.name} has gears 0 '
                            f'(neutral) to {len(box.ratios)}')
        engaged = clutch if clutch is not None else np.full(len(gear), sim.fine.clutches[
            0].engagement if sim.fine.clutches else 0.0)
        changes = np.flatnonzero(np.diff(gear)) + 1
        # A ramp from 0 leaves ~1e-16 at a tick just past its knot (the tick times are
        # k·period in floating point): that is a released pedal, not a slipping clutch.
        wrong = [k for k in changes if engaged[k] > RELEASED]
        if wrong:
            raise UserError(f'gear {gear[wrong[0] - 1]} to {gear[wrong[0]]} at '
                            f'{starts[wrong[0]]:g} s with the clutch engaged '
                            f'({engaged[wrong[0]]:g}): release it (clutch 0) to change gear')
    return {'clutch': clutch, 'gear': gear}


def simulate_chain(source, scenario, assignments=(), out=None, namespace='', recorded=None):
    """
    Run a scenario on the described chain its parameters name; return the summary dict.

    recorded: the ChainRun the scenario was made of (from_recording), or
    None; with one, the result holds the difference to it and where the
    re-run first departs from it (divergence).
    """
    from .recorder import Recorder
    if isinstance(scenario, NodeRecording):
        return _rerun_node(source, scenario, out, namespace, recorded, assignments)
    changes = ()
    if isinstance(scenario, RecordedScenario):
        scenario, changes = scenario.scenario, scenario.changes
    values, sim, outputs, inputs, done = drive(scenario, assignments, changes)
    if out is None:
        out = f'{os.path.splitext(os.path.basename(str(source)))[0]}-simulated.mcap'
    ns = namespace.rstrip('/')
    recorder = Recorder(out, parameters=dict(values, **{'run.mode': 'offline'}),
                        node_name=f'{ns}/drivetrain_sim', overwrite=True, blocking=True)
    try:
        status = recorder.status()
        if status['error']:
            raise UserError(f"cannot write the output: {status['error']}")
        topics, datas = _messages(sim, outputs, scenario.topic, inputs[:done], ns, values,
                                  driver=getattr(sim, 'driver_inputs', None))
        for topic, type_name in topics:
            recorder.add_topic(topic, type_name)
        stamps = np.round(np.asarray(outputs.time) * 1e9).astype(np.int64)
        recorder.write_block([t for t, _ in topics], stamps, datas)
        for time, change in changes:
            recorder.parameter_change(change, round(time * 1e9))
    finally:
        status = recorder.close()
    if status['state'] != 'closed':
        raise UserError(f"writing the output failed: {status['error']}")
    result = _summary(source, status, outputs, values)
    if recorded is not None:
        result.update(divergence(outputs, recorded, assignments))
    return result


def _rerun_node(source, node, out, namespace, recorded, assignments):
    """Re-run a node's recording by the node's rule (offline.drive); write it; the summary."""
    from ..core.offline import drive as drive_events
    from .recorder import Recorder
    runtime = node.runtime
    values = dict(runtime.values)       # what the run starts with: the file's parameters
    collect = _Collect()
    applied, refused = drive_events(runtime, node.ticks, node.events, collect)
    if not collect.outputs:
        raise UserError(f'{source}: fewer than two ticks to simulate')
    outputs = _joined(collect.outputs)
    if out is None:
        out = f'{os.path.splitext(os.path.basename(str(source)))[0]}-simulated.mcap'
    ns = namespace.rstrip('/')
    recorder = Recorder(out, parameters=dict(values, **{'run.mode': 'offline',
                                                        'run.epoch_ns': node.epoch_ns}),
                        node_name=f'{ns}/drivetrain_sim', overwrite=True, blocking=True)
    try:
        status = recorder.status()
        if status['error']:
            raise UserError(f"cannot write the output: {status['error']}")
        topics, datas = _messages(runtime.chain, outputs, None, None, ns, values, node.epoch_ns,
                                  _in_effect(collect.effect, outputs, runtime))
        for topic, type_name in topics:
            recorder.add_topic(topic, type_name)
        stamps = node.epoch_ns + np.round(np.asarray(outputs.time) * 1e9).astype(np.int64)
        recorder.write_block([t for t, _ in topics], stamps, datas)
        for topic, (times, numbers) in collect.inputs.items():
            # driver/gear is an Int32 as the node takes it; the rest Float64.
            whole = topic == GEAR
            layout = cdr_encode.int32_layout() if whole else cdr_encode.float64_layout()
            recorder.add_topic(f'{ns}/{topic}',
                               'std_msgs/msg/Int32' if whole else 'std_msgs/msg/Float64')
            times, numbers = np.concatenate(times), np.concatenate(numbers)
            recorder.write_block([f'{ns}/{topic}'],
                                 node.epoch_ns + np.round(times * 1e9).astype(np.int64),
                                 [layout.encode_many(len(times), data=numbers)])
        for time, change in collect.changes:
            recorder.parameter_change(change, node.epoch_ns + round(time * 1e9))
    finally:
        status = recorder.close()
    if status['state'] != 'closed':
        raise UserError(f"writing the output failed: {status['error']}")
    result = _summary(source, status, outputs, values)
    result.update(inputs_applied=applied, inputs_refused=refused)
    result.update(divergence(outputs, recorded, assignments))
    return result


def _summary(source, status, outputs, values):
    """Return the summary dict of a chain's run (simulate's --json)."""
    peaks = np.max(np.abs(outputs.torques), axis=0)
    result = {'source': str(source), 'output': status['path'], 'recorder': status,
              'ticks': int(len(outputs.time)), 'model': 'described',
              'inertias': list(outputs.names), 'springs': list(outputs.spring_names),
              'parameters': {k: v for k, v in values.items() if k != 'model.description'},
              'summary': {'duration': float(outputs.time[-1]),
                          'spring_torque_peak': dict(zip(outputs.spring_names,
                                                         map(float, peaks))),
                          'engine_speed_range': [float(outputs.speeds[:, 0].min()),
                                                 float(outputs.speeds[:, 0].max())]}}
    if getattr(outputs, 'clutch_names', ()):
        stuck = np.flatnonzero(outputs.clutch_state[:, 0] == 0)
        result['summary']['clutch'] = {
            'name': outputs.clutch_names[0],
            'slip_energy': float(outputs.slip_energy[-1, 0]),
            'first_stuck': float(outputs.time[stuck[0]]) if stuck.size else None,
            'slip_speed_peak': float(np.max(np.abs(outputs.slip_speed[:, 0])))}
    lash = lash_crossings(outputs, D.from_values(values))
    if lash:
        result['summary']['lash'] = lash
    return result


#: After a lash crossing, how long the strike's torque peak is looked for, s.
STRIKE_WINDOW = 0.1


def lash_crossings(outputs, description):
    """
    Return {spring: {crossings, strike_peak, at}} of each spring with lash (the clunk).

    A crossing is a pass through the free band b from one flank to the
    other (the twist t from t < −b/2 to t > b/2, or back); strike_peak is the
    largest |torque| within STRIKE_WINDOW after reaching the new flank,
    over every crossing, and at the time of that peak, s.
    """
    out = {}
    if description is None:
        return out
    for k, name in enumerate(outputs.spring_names):
        half = 0.5 * float(getattr(description.element(name), 'lash', 0.0) or 0.0)
        if half <= 0.0:
            continue
        twist = outputs.twists[:, k]
        side = np.where(twist > half, 1, np.where(twist < -half, -1, 0))
        contact = np.flatnonzero(side)
        strikes = contact[1:][np.diff(side[contact]) != 0]
        peak, at = 0.0, None
        step = float(np.median(np.diff(outputs.time))) if len(outputs.time) > 1 else 1.0
        for i in strikes:
            window = slice(i, i + max(1, round(STRIKE_WINDOW / step)))
            j = i + int(np.argmax(np.abs(outputs.torques[window, k])))
            if abs(outputs.torques[j, k]) > peak:
                peak, at = float(abs(outputs.torques[j, k])), float(outputs.time[j])
        out[name] = {'crossings': int(strikes.size), 'strike_peak': peak, 'at': at}
    return out


def divergence(outputs, recorded, assignments=()):
    """
    Compare a re-run with its recording, tick by tick, as simulate of the paper's car does.

    Returns difference_to_recording ({'angle'|'speed'|'torque': largest
    |difference|} over every inertia, resp. spring) and divergence
    ({identical, time, output, reason}): the first tick where any inertia's
    angle or speed or any spring's torque is not bit-identical, and which.
    """
    from ..files.config import parse_assignment
    blocks = (('angle', outputs.angles, recorded.angles, outputs.names),
              ('speed', outputs.speeds, recorded.speeds, outputs.names),
              ('torque', outputs.torques, recorded.torques, outputs.spring_names))
    n = min(len(outputs.time), len(recorded.stamps))
    if (tuple(outputs.names) != tuple(recorded.names)
            or tuple(outputs.spring_names) != tuple(recorded.spring_names)):
        return {'difference_to_recording': None,
                'divergence': {'identical': False, 'time': 0.0, 'output': 'joint names',
                               'reason': 'the re-run has other inertias or springs than the '
                                         'recording (--set of the description?)'}}
    largest, first = {}, None
    for quantity, ours, theirs, names in blocks:
        diff = np.abs(ours[:n] - theirs[:n])
        largest[quantity] = float(diff.max()) if diff.size else 0.0
        rows = np.flatnonzero((ours[:n] != theirs[:n]).any(axis=1))
        if rows.size and (first is None or rows[0] < first[0]):
            k = int(np.flatnonzero(ours[rows[0]] != theirs[rows[0]])[0])
            first = (int(rows[0]), f'{names[k]}.{quantity}')
    overridden = sorted({parse_assignment(a)[0] for a in assignments})
    if first is None:
        report = {'identical': True, 'time': float(outputs.time[n - 1]), 'output': None,
                  'reason': f'every inertia and spring bit for bit over its {n} ticks'}
    else:
        report = {'identical': False, 'time': float(outputs.time[first[0]]),
                  'output': first[1],
                  'reason': ('--set ' + ', '.join(overridden) + ' changed the drive')
                  if overridden else 'the same parameters and inputs gave another result: '
                                     'another version, or the other stepping path (compiled '
                                     'or Python, docs/kernel.md), made the recording'}
    return {'difference_to_recording': largest, 'divergence': report}


def _messages(sim, outputs, input_topic, inputs, ns, values, epoch_ns=0, effect=None,
              driver=None):
    """
    Return [(topic, type)] and the (ticks, size) byte arrays of their messages.

    drivetrain/state's inputs in effect are `effect` (E.InputsInEffect of the
    ticks) where the caller knows them (a node's recording re-run by the
    node's rule), else the scenario's input, offered a period before the
    tick it drives (so it is a period old); a throttle's Mg is the engine
    map at the tick's engine speed. No input topic (input_topic None) is
    written where the caller writes the inputs as they arrived. driver: a
    scenario's clutch column (and gear), written as driver/clutch (and driver/gear).
    """
    a = sim.assembly
    driver = driver or {}
    n = len(outputs.time)
    stamps = epoch_ns + np.round(np.asarray(outputs.time) * 1e9).astype(np.int64)
    sec, nanosec = np.divmod(stamps, _NS)
    effort = np.zeros((n, len(a.names)))
    effort[:, a.engine] += outputs.engine_torque
    effort[:, a.load] -= outputs.load_torque
    joints = cdr_encode.joint_state_layout(a.names).encode_many(
        n, sec=sec, nanosec=nanosec, position=outputs.angles, velocity=outputs.speeds,
        effort=effort)
    springs = cdr_encode.joint_state_layout(a.spring_names).encode_many(
        n, sec=sec, nanosec=nanosec, position=outputs.twists, velocity=outputs.twist_rates,
        effort=outputs.torques)
    topics = [(f'{ns}/drivetrain/joint_states', 'sensor_msgs/msg/JointState'),
              (f'{ns}/drivetrain/spring_torques', 'sensor_msgs/msg/JointState')]
    datas = [joints, springs]
    float64 = cdr_encode.float64_layout()
    for role in ('shaft', 'absorber'):
        if role in a.spring_names:
            topics.append((f'{ns}/drivetrain/{role}_torque', 'std_msgs/msg/Float64'))
            datas.append(float64.encode_many(n, data=outputs.torque(role)))
    clutches = getattr(outputs, 'clutch_names', ())
    if clutches:
        f = sim.fine
        slip_angle = np.column_stack([
            outputs.angle(c.between[0]) - outputs.angle(c.between[1]) for c in f.clutches])
        topics.append((f'{ns}/drivetrain/clutch', 'sensor_msgs/msg/JointState'))
        # A one-name layout holds a number a field, not a row of one.
        shape = (n,) if len(clutches) == 1 else (n, len(clutches))
        datas.append(cdr_encode.joint_state_layout(clutches).encode_many(
            n, sec=sec, nanosec=nanosec, position=slip_angle.reshape(shape),
            velocity=outputs.slip_speed.reshape(shape),
            effort=outputs.clutch_torque.reshape(shape)))
        topics.append((f'{ns}/drivetrain/clutch_slip_energy', 'std_msgs/msg/Float64'))
        datas.append(float64.encode_many(n, data=outputs.slip_energy[:, 0]))
    for topic, column in ((CLUTCH, driver.get('clutch')), (GEAR, driver.get('gear'))):
        if column is not None:
            # The node's types: the engagement a Float64, the gear an Int32.
            whole = topic == GEAR
            topics.append((f'{ns}/{topic}',
                           'std_msgs/msg/Int32' if whole else 'std_msgs/msg/Float64'))
            layout = cdr_encode.int32_layout() if whole else float64
            datas.append(layout.encode_many(
                n, data=np.asarray(column[:n], np.int32 if whole else float)))
    if input_topic is not None:
        topics.append((f'{ns}/{input_topic}', 'std_msgs/msg/Float64'))
        datas.append(float64.encode_many(n, data=np.asarray(inputs, float)))
    if effect is None:
        inputs = np.asarray(inputs, float)
        period = steps_per_cycle(values) * values['timing.step']
        if input_topic == THROTTLE:
            engine_map = P.engine_map(values)
            mean = engine_map.mean_torque_many(inputs, outputs.speeds[:, a.engine])
            pedal = inputs
        else:
            mean, pedal = inputs, np.full(n, np.nan)
        effect = E.InputsInEffect.many([input_topic] * n, mean, pedal, np.full(n, period))
    speed = P.road_load(values).vehicle_speed(outputs.speeds[:, a.load])
    topics.append((f'{ns}/{E.STATE_TOPIC[0]}', E.STATE_TYPE))
    datas.append(E.StateEncoder(a.names, a.spring_names).encode(
        stamps, outputs.angles, outputs.speeds, outputs.twists, outputs.twist_rates,
        outputs.torques, outputs.engine_torque, outputs.load_torque,
        np.asarray(speed, float), effect))
    return topics, datas


def text(result):
    """Format the summary for a person."""
    from .simulate import divergence_line
    s = result['summary']
    lines = [f"simulated {s['duration']:.3f} s ({result['ticks']} ticks) of the described "
             f"drivetrain ({len(result['inertias'])} inertias) from {result['source']}",
             f"  engine speed {s['engine_speed_range'][0]:.1f} .. "
             f"{s['engine_speed_range'][1]:.1f} rad/s",
             '  peak |spring torque|: ' + ', '.join(
                 f'{k} {v:.1f} N*m' for k, v in s['spring_torque_peak'].items()),
             *([f"  clutch {s['clutch']['name']}: slip energy {s['clutch']['slip_energy']:.0f} J, "
                + (f"stuck from {s['clutch']['first_stuck']:.3f} s"
                   if s['clutch']['first_stuck'] is not None else 'never stuck')]
               if 'clutch' in s else []),
             *[f"  lash {name}: {v['crossings']} crossings"
               + (f", peak |torque| {v['strike_peak']:.1f} N*m at {v['at']:.3f} s after a "
                  'crossing (the clunk)' if v['crossings'] else '')
               for name, v in s.get('lash', {}).items()],
             f"  wrote {result['output']} ({result['recorder']['written']} messages, "
             f"{result['recorder']['dropped']} dropped)"]
    diff = result.get('difference_to_recording')
    if diff is not None:
        lines.append('  largest difference to the recording: angle '
                     f"{diff['angle']:.3g} rad, speed {diff['speed']:.3g} rad/s, spring torque "
                     f"{diff['torque']:.3g} N*m")
    if result.get('divergence') is not None:
        lines.append('  ' + divergence_line(result['divergence']))
    return '\n'.join(lines)
