"""
`drivetrain-sim simulate`: the node's simulation offline, from a scenario or a recording.

No ROS graph: the Runtime the node wraps is driven by offline.drive(), and
the outputs are written to MCAP with the node's topics and message types
(ros.messages builds them, ros.recorder.Recorder writes them).

- From a scenario (YAML, see scenario.py): the inputs are offered one a
  publish period, before the tick they drive.
- From a recording (MCAP of the node): its parameters (metadata), its
  inputs and its parameter changes at their times, and its ticks (the
  joint_states stamps). The node's rule is replayed exactly: an event
  stamped t applies from the first tick after t. A lockstep (external
  clock) recording is reproduced bit for bit; a realtime one to within
  what its wall-clock input timeouts did differently (none, unless an input
  went stale). Overrides (--set) replace the parameters of the file, and
  the recording's own later changes of an overridden parameter are skipped,
  so the answer is: what this drive would have done with that setting.
"""

from dataclasses import asdict, dataclass, replace
import math
import os

import numpy as np

from ..files import output_encoding as E
from ..files.config import parse_assignment
from ..core import parameters as P
from ..core.divergence import divergence, JOINT_COLUMNS
from ..core.drive_metrics import summarize
from ..core.errors import FAILED, Interrupted, INTERRUPTED, UserError
from ..core.inputs import THROTTLE, TORQUE
from ..core.model import ParameterError
from ..core.offline import drive, Event, Inputs, PARAMETERS, scenario_inputs, Sink, ticks_of
from ..core.runtime import Runtime

#: Topics written, relative to the namespace, with their types.
OUTPUT_TOPICS = E.OUTPUT_TOPICS
INPUT_TOPICS = ((TORQUE, 'std_msgs/msg/Float64'), (THROTTLE, 'std_msgs/msg/Float64'))


class McapSink(Sink):
    """
    Write what the node would have published (and received) to MCAP; keep a summary.

    The outputs come in bulk (Sink.on_outputs): they are encoded in one numpy
    pass (output_encoding.Rows) and written as row blocks (Recorder.write_block),
    the inputs likewise, a block a topic.
    """

    def __init__(self, path, values, namespace='', epoch_ns=0):
        """Open the recording at path; topics under namespace."""
        from .recorder import Recorder
        from . import messages as ros_messages
        self.ns = namespace.rstrip('/')
        self.epoch_ns = epoch_ns
        self.runtime = None
        self.recorder = Recorder(path, parameters=dict(values, **{'run.mode': 'offline'}),
                                 node_name=f'{self.ns}/drivetrain_sim', overwrite=True,
                                 blocking=True)
        for topic, type_name in OUTPUT_TOPICS + (E.STATE_TOPIC,) + INPUT_TOPICS:
            self.recorder.add_topic(self._name(topic), type_name,
                                    ros_messages.OUTPUT_QOS if topic.startswith('drive')
                                    else ros_messages.INPUT_QOS)
        self._rows = E.Rows(with_clock=False)
        self._topics = [self._name(topic) for topic, _ in OUTPUT_TOPICS + (E.STATE_TOPIC,)]
        self._state = E.StateEncoder()
        self._effect = None       # the inputs in effect over the ticks to come
        self._times, self._shaft, self._speed, self._joints = [], [], [], []
        self.refusals = []

    def _name(self, topic):
        return f'{self.ns}/{topic}'

    def _ns(self, seconds):
        return self.epoch_ns + np.round(np.asarray(seconds) * 1e9).astype(np.int64)

    def on_inputs(self, topic, times, values, accepted, reasons):
        """Record many inputs of one topic as the node would have received them."""
        self.refusals += [r for r, ok in zip(reasons, accepted.tolist()) if not ok]
        numbers = np.asarray(values).astype(float) if np.asarray(values).dtype.kind in 'fi' \
            else np.array([float(v) if isinstance(v, (int, float)) else math.nan
                           for v in values])
        self.recorder.write_block([self._name(topic)], self._ns(times),
                                  [E.float64_many(numbers)])

    def on_events(self, events):
        """Record the parameter changes (offline.drive hands the inputs to on_inputs)."""
        for event, accepted, reason in events:
            if not accepted:
                self.refusals.append(reason)
            elif event.kind == PARAMETERS:
                self.recorder.parameter_change(event.value, int(self._ns(event.time)))

    def on_inputs_in_effect(self, ticks, sources, torque, throttle, ages):
        """Keep what drives the ticks to come, for their drivetrain/state."""
        self._effect = (np.asarray(ticks, dtype=float), sources, torque, throttle, ages)

    def on_outputs(self, times, outputs):
        """Write many ticks' outputs."""
        stamps = self._ns(times)
        speeds = self.runtime.vehicle_speed(outputs.vehicle_speed)
        rows = self._rows.encode(outputs, stamps, speeds)
        self.recorder.write_block(self._topics, stamps,
                                  [rows[:, a:b] for a, b in self._rows.parts]
                                  + [self._states(times, outputs, stamps, speeds)])
        self._times.append(np.asarray(times, dtype=float))
        self._shaft.append(np.asarray(outputs.shaft_torque, dtype=float))
        self._speed.append(np.asarray(speeds, dtype=float))
        self._joints.append(np.column_stack([getattr(outputs, c) for c in JOINT_COLUMNS]))

    def _states(self, times, outputs, stamps, speeds):
        """
        Return drivetrain/state of these ticks; the inputs in effect as drive() chose them.

        A throttle's Mg is the engine map at the tick's engine speed (the node
        reports the Mg of the period's last step, from the speed a step earlier).
        """
        ticks, sources, torque, throttle, ages = self._effect
        at = np.searchsorted(ticks, np.asarray(times, dtype=float))
        pedal, mean = throttle[at], torque[at].copy()
        engine_map = self.runtime.components.engine_map
        rows = np.flatnonzero(~np.isnan(pedal))
        mean[rows] = engine_map.mean_torque_many(pedal[rows],
                                                 np.asarray(outputs.engine_speed)[rows])
        inputs = E.InputsInEffect.many(sources[at], mean, pedal, ages[at])
        return self._state.paper(outputs, stamps, speeds, inputs)

    def columns(self):
        """Return (times, shaft torque, vehicle speed, joint rows (n, 9)) of what was written."""
        def joined(parts, width=None):
            if parts:
                return np.concatenate(parts)
            return np.empty((0, width)) if width else np.empty(0)
        return (joined(self._times), joined(self._shaft), joined(self._speed),
                joined(self._joints, 9))

    def close(self):
        """Finish the file; return the recorder's status."""
        return self.recorder.close()


def _overrides(assignments):
    values = dict(parse_assignment(a) for a in assignments)
    return P.check_values(values)


def from_scenario(scenario_path, assignments=(), overrides=None):
    """
    Runtime values, ticks and events of a scenario file (with --set or checked overrides).

    The drive lasts the scenario's duration, or timing.duration where the
    scenario's parameters or --set give one > 0 (the last point held past the
    end): a duration asked for is honoured, not overridden.
    """
    from ..files.scenario import load
    scenario = load(scenario_path)
    values = P.check_values(scenario.parameters)
    values.update(_overrides(assignments))
    values.update(overrides or {})
    runtime = Runtime(values)
    duration = values.get('timing.duration') or scenario.duration
    return (runtime, ticks_of(duration, runtime.period),
            [scenario_inputs(scenario, runtime.period)], 0, None)


@dataclass(frozen=True)
class Recording:
    """What a node recording holds for a re-run: parameters, ticks and inputs, in sim time."""

    initial: dict          # the parameters (and run.*) the node started with
    changes: list          # [(time_ns, {name: value})] as recorded (stamp domain)
    run: object            # files.recording.Run
    epoch_ns: int          # stamp = epoch + simulation time
    ticks: list            # simulation times of the outputs, s
    inputs: list           # offline.Inputs of each input topic, in simulation time


def read_recording(mcap_path, namespace=None):
    """Read a node recording into a Recording."""
    from ..files.recording import read_run
    from .recorder import read_parameters
    run = read_run(mcap_path, namespace)     # check_recording first: one line if not whole
    initial, changes = read_parameters(mcap_path)
    epoch = int(initial.get('run.epoch_ns', 0) or 0)     # read_parameters: the latest
    base = (run.start_ns - epoch) / 1e9
    inputs = [Inputs(TORQUE, base + np.asarray(run.torque_input.time, dtype=float),
                     np.asarray(run.torque_input.value, dtype=float)),
              Inputs(THROTTLE, base + np.asarray(run.throttle.time, dtype=float),
                     np.asarray(run.throttle.value, dtype=float))]
    return Recording(initial=initial, changes=changes, run=run, epoch_ns=epoch,
                     ticks=[base + t for t in run.engine_angle.time], inputs=inputs)


#: What a recording's ticks fix, so --set cannot change it for a re-run.
RECORDED_TICKS = ('timing.duration', 'timing.mode', 'publish_rate')


def from_recording(mcap_path, assignments=(), namespace=None, overrides=None, recording=None):
    """Runtime, ticks and events of a node recording (or of its Recording, read already)."""
    rec = recording if recording is not None else read_recording(mcap_path, namespace)
    overrides = dict(_overrides(assignments), **(overrides or {}))
    fixed = sorted(set(overrides) & set(RECORDED_TICKS))
    if fixed:
        # Not silently overridden: a recording's re-run is on its recorded ticks.
        raise UserError(f"--set {', '.join(fixed)}: a re-run of a recording runs on its "
                        'recorded ticks, which fix this; give a scenario to choose it')
    values = {k: v for k, v in rec.initial.items() if k in P.SPECS}
    values.update(overrides)
    events = list(rec.inputs)
    for time_ns, change in rec.changes:
        kept = {k: v for k, v in change.items() if k in P.SPECS and k not in overrides}
        if kept:
            events.append(Event((time_ns - rec.epoch_ns) / 1e9, PARAMETERS, '', kept))
    runtime = Runtime(values)
    if rec.initial.get('run.mode') == 'external':
        # The node starts its clock at the first tick it receives.
        runtime.sim.set_state(runtime.sim.y, time=rec.ticks[0])
    run = rec.run
    recorded = np.column_stack([getattr(run, c).value for c in JOINT_COLUMNS])
    return runtime, rec.ticks, events, rec.epoch_ns, (run.namespace, recorded)


def _refuse_a_recording(source):
    """Refuse an MCAP file under another name (NAME.mcap.part) as a scenario, in one line."""
    from mcap.writer import MCAP0_MAGIC
    from ..files.recording import check_recording
    if str(source).endswith('.mcap.part'):
        check_recording(source)         # points at `drivetrain-sim recover`
    try:
        with open(source, 'rb') as file:
            head = file.read(len(MCAP0_MAGIC))
    except OSError:
        return                          # the scenario reader says what is wrong
    if head == MCAP0_MAGIC:
        raise UserError(f'{source}: an MCAP recording, not a scenario (YAML): give it a name '
                        'ending in .mcap to simulate its inputs')


def default_output(source):
    """Return the output of simulate when none is given: SOURCE-simulated.mcap here."""
    stem = os.path.splitext(os.path.basename(str(source)))[0]
    return f'{stem}-simulated.mcap'


def _described(source, is_recording, assignments):
    """Return the scenario when it (or --set) names a described drivetrain, else None."""
    named = any(a.split('=', 1)[0].strip() in ('model.file', 'model.description')
                for a in assignments)
    if is_recording:
        from .recorder import read_parameters
        try:
            recorded = read_parameters(source)[0].get('model.description')
        except Exception:  # noqa: B902 - a bad file is for from_recording to describe
            recorded = None
        if recorded:
            return 'recording'
        if named:
            raise UserError(f'{source}: a recording of the paper\'s car; a described '
                            'drivetrain (model.file) is re-run from its own recording or a '
                            'scenario')
        return None
    from ..files.scenario import load
    scenario = load(source)
    if named or scenario.parameters.get('model.file') or scenario.parameters.get(
            'model.description'):
        return scenario
    return None


def simulate(source, out=None, assignments=(), namespace=None, progress=None):
    """
    Run `source` (a scenario .yaml or a recording .mcap); return the summary dict.

    progress: None, or a callable(done, total) called with the ticks done
    (the CLI draws its progress bar with it). An existing `out` is replaced
    once the run is whole; the CLI refuses it before calling this, without
    --force (cli/_output.py).

    Raises errors.UserError: refused before anything runs when the output
    cannot be written (code 2); after the run when the disk failed under it
    (code 1, saying what the file holds); on Ctrl-C or SIGTERM
    (errors.Interrupted) the file is finished but kept as OUT.part, so that a
    short run never stands under the final name.
    """
    is_recording = str(source).endswith('.mcap')
    if not is_recording:
        _refuse_a_recording(source)
    chain = _described(source, is_recording, assignments)
    if chain is not None:
        from . import simulate_chain as described
        recorded = None
        if is_recording:
            chain, recorded = described.from_recording(source, assignments, namespace)
            namespace = recorded.namespace
        return described.simulate_chain(source, chain, assignments, out=out,
                                        namespace=namespace or '', recorded=recorded)
    if is_recording:
        runtime, ticks, events, epoch, recorded = from_recording(source, assignments,
                                                                 namespace)
        ns = recorded[0]
    else:
        runtime, ticks, events, epoch, recorded = from_scenario(source, assignments)
        ns = namespace or ''
    if out is None:
        out = default_output(source)
    start = runtime.sim.time
    sink = McapSink(out, runtime.values, ns, epoch)
    interrupted = None
    try:
        sink.runtime = runtime
        opened = sink.recorder.status()
        if opened['error']:
            sink.close()
            raise UserError(f"cannot write the output: {opened['error']}")
        applied, refused = drive(runtime, ticks, events, sink, progress=progress or None)
    except (KeyboardInterrupt, Interrupted) as error:
        interrupted = error
    finally:
        status = sink.recorder.close(partial=interrupted is not None)
    if interrupted is not None:
        code = interrupted.code if isinstance(interrupted, Interrupted) else INTERRUPTED
        raise UserError(f"{'interrupted' if code == INTERRUPTED else 'terminated'} at "
                        f't = {runtime.sim.time:.3f} s of {ticks[-1]:.3f} s: the part '
                        f"simulated is in {status['file']} ({status['written']} messages), "
                        f'not under {out}', code)
    if status['state'] != 'closed':
        raise UserError(f"writing the output failed: {status['error']}; the file holds "
                        f"{status['written']} messages, {status['dropped']} were lost"
                        + (f" (`drivetrain-sim recover {status['file']}` makes it whole)"
                           if status['written'] and status['file'] != status['path'] else ''),
                        FAILED)
    times, shaft, speed, joint_rows = sink.columns()
    if len(times) < 2:
        raise ParameterError(f'{source}: fewer than two ticks to simulate')
    # The span simulated, from the start state to the last tick (not first to last tick).
    summary = replace(summarize(times, shaft, speed), duration=float(times[-1] - start))
    result = {'source': str(source), 'output': status['path'], 'recorder': status,
              'ticks': len(times), 'inputs_applied': applied, 'inputs_refused': refused,
              'parameters': dict(runtime.values),
              'summary': asdict(summary)}
    if is_recording:
        # Both are (positions, speeds, efforts) of the three joints, 9 columns.
        simulated = joint_rows
        rec = recorded[1][:len(simulated)]
        diff = np.abs(simulated - rec) if rec.shape == simulated.shape else None
        result['difference_to_recording'] = (
            None if diff is None else {n: float(diff[:, i].max())
                                       for i, n in enumerate(JOINT_COLUMNS)})
        result['divergence'] = divergence(
            times, simulated, recorded[1], events, runtime.values,
            overridden=[parse_assignment(a)[0] for a in assignments])
    return result


def divergence_line(parted):
    """Return the report line of a re-run's divergence: identical, or where it first parted."""
    if parted['identical']:
        return 'identical to the recording: ' + parted['reason']
    return (f"identical to the recording up to t = {parted['time']:.6f} s, "
            f"where {parted['output']} first differs: {parted['reason']}")


def text(result):
    """Format the summary for a person."""
    s = result['summary']
    lines = [f"simulated {s['duration']:.3f} s ({result['ticks']} ticks) from "
             f"{result['source']}",
             '  absorber: ' + ', '.join(f'{k}={v}' for k, v in result['parameters'].items()
                                        if k.startswith('absorber.')),
             f"  peak shaft torque {s['shaft_torque_max']:.1f} N*m, min "
             f"{s['shaft_torque_min']:.1f} N*m, dynamic factor K = {s['dynamic_factor']:.3f}",
             f"  largest fluctuation {s['fluctuation_max']:.1f} N*m at "
             f"{s['speed_at_fluctuation_max']:.1f} km/h "
             f"(t = {s['time_at_fluctuation_max']:.2f} s)",
             f"  inputs applied {result['inputs_applied']}, refused {result['inputs_refused']}",
             f"  wrote {result['output']} ({result['recorder']['written']} messages, "
             f"{result['recorder']['dropped']} dropped)"]
    diff = result.get('difference_to_recording')
    if diff is not None:
        lines.append('  largest difference to the recording: shaft torque '
                     f"{diff['shaft_torque']:.3g} N*m, engine angle "
                     f"{diff['engine_angle']:.3g} rad")
    if result.get('divergence') is not None:
        lines.append('  ' + divergence_line(result['divergence']))
    return '\n'.join(lines)
