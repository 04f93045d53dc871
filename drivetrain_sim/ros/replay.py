"""
`drivetrain-sim replay FILE.mcap`: publish a recording's inputs to a running node.

The inputs (engine/torque, engine/throttle) go out at their original times,
paced by the steady clock (scaled by --rate), under the target namespace.
With --clock the recorded ticks go out too, as /clock (simulation time: the
recorded stamps less the run's epoch), so a node with use_sim_time follows in
lockstep. Each tick then waits for the node's output stamped with it (up to
TICK_TIMEOUT), and each input goes out after the tick before its time and a
short gap before the next: the node takes every input between the same two
ticks as the recording's node did, however fast or slow it runs. (Without
that handshake, ticks queued in the node would let a later input overtake
them: a node's executor serves its input subscriptions first.) Once both
directions are matched here, the first tick waits MATCH_SETTLE more: the
node's side of each match (its best-effort /clock reader, its joint_states
writer) can come after this side's, and a tick or answer sent before it is
lost. A tick cannot simply be sent again: a node that got it answers the
repeat too, and its recording would hold that output twice.

Every wait is bounded and ends in one line (errors.UserError, exit 1): no
node subscribing within WAIT_FOR_SUBSCRIBERS, a tick not answered within
TICK_TIMEOUT, a parameter service not answering within SERVICE_TIMEOUT.
The recorded parameter changes are replayed with parameters=True (the
target node's set_parameters service, at their times: in lockstep between
the same two ticks); without it they are counted and the CLI says they
were not replayed.

A described drivetrain's recording (model.description among its start
parameters) is replayed the same way: its inputs, ticks and changes are
the topics and records of any node recording. Its inputs would drive
another car silently in a node of another drivetrain, so before anything
is sent the target's parameter names are listed (its list_parameters
service) and each element quantity of the recorded description
(propshaft.stiffness, …) must be among them; else one line names the
first missing and nothing is replayed. Its driver/clutch (Float64) and
driver/gear (Int32), where the node took them, go out as the engine inputs
do, at their recorded times, refused ones too (the node refuses them again).
"""

import threading
import time

from ..core.errors import FAILED, UserError
from ..core.inputs import TORQUE
from .simulate import read_recording
from .spinning import BackgroundSpin

#: Pause after an input before the next /clock, s: the input is taken first.
INPUT_GAP = 0.002
#: Longest wait for the node's output of a tick, s.
TICK_TIMEOUT = 2.0
#: Wait after the matches seen here before the first tick, for the node's side of them, s.
MATCH_SETTLE = 0.5
#: Longest wait for a node subscribing to what is replayed, s.
WAIT_FOR_SUBSCRIBERS = 5.0
#: Longest wait for the node's parameter service (its discovery, then each answer), s.
SERVICE_TIMEOUT = 5.0
#: The node replayed to, by its name.
NODE_NAME = 'drivetrain_sim'


def events(path, namespace=None, clock=False, parameters=False):
    """
    Return [(time s, kind, value)] of a recording: 'torque', 'throttle', 'clock', 'parameters'.

    A described chain's driver inputs are 'clutch' and 'gear'; 'parameters'
    events ({name: value}) come only with parameters=True.
    """
    rec = read_recording(path, namespace)
    return _schedule(rec, clock, parameters, _driver(path, rec, namespace))


#: The driver's inputs of a described chain: (kind in the counts, topic).
DRIVER = (('clutch', 'driver/clutch'), ('gear', 'driver/gear'))
#: Input kinds that go out before the next /clock with INPUT_GAP.
INPUT_KINDS = ('torque', 'throttle', 'parameters') + tuple(k for k, _ in DRIVER)


def _schedule(rec, clock, parameters, driver=None):
    out = [(e.time, 'torque' if e.topic == TORQUE else 'throttle', e.value)
           for block in rec.inputs for e in block.events()]
    for kind, topic in DRIVER:
        times, values = (driver or {}).get(topic, ((), ()))
        out += [((int(t) - rec.epoch_ns) / 1e9, kind, v)
                for t, v in zip(list(times), values.tolist() if len(values) else [])]
    if clock:
        out += [(t, 'clock', None) for t in rec.ticks]
    if parameters:
        out += [((time_ns - rec.epoch_ns) / 1e9, 'parameters', change)
                for time_ns, change in rec.changes]
    # An input stamped t arrived after the tick at t (the node stamps it with the last
    # tick): at a tie the tick goes first, and the input drives the next one.
    return sorted(out, key=lambda e: (e[0], e[1] != 'clock'))


def replay(path, namespace='', source_namespace=None, clock=False, rate=1.0,
           wait_for_subscribers=WAIT_FOR_SUBSCRIBERS, parameters=False,
           tick_timeout=TICK_TIMEOUT):
    """
    Publish the recording's inputs (and /clock, and parameter changes); return the counts.

    The counts are by kind; 'parameter changes not replayed' counts the
    recorded changes left out (parameters=False). Raises errors.UserError
    when nobody listens or the node stops answering (see the module docstring).
    """
    if not rate > 0:
        raise UserError(f'rate {rate!r} is not allowed: it must be a number > 0')
    rec = read_recording(path, source_namespace)
    schedule = _schedule(rec, clock, parameters, _driver(path, rec, source_namespace))
    if not schedule:
        # "published 0 torque, 0 throttle" and exit 0 would look like a replay.
        raise UserError(f'{path}: nothing to replay: it holds no engine/torque or '
                        'engine/throttle message (a run on the node parameters alone)'
                        + ('' if clock else '; --clock replays its ticks alone'))
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    # No rclpy signal handlers: Ctrl-C stays a KeyboardInterrupt (cli/main.py run: exit 130).
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        counts = _replay(rclpy, schedule, namespace, clock, rate, wait_for_subscribers,
                         parameters, tick_timeout, rec.initial)
    finally:
        rclpy.try_shutdown()
    if not parameters and rec.changes:
        counts['parameter changes not replayed'] = len(rec.changes)
    return counts


def _driver(path, rec, namespace):
    """Return {topic: (stamps ns, values)} of a described chain's driver inputs ({}: none)."""
    if not rec.initial.get('model.description'):
        return {}
    from ..files.chain_recording import read_chain
    return read_chain(path, namespace).driver


def _replay(rclpy, schedule, namespace, clock, rate, wait_for_subscribers, parameters,
            tick_timeout, recording):
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, Int32
    from .messages import CLOCK_OUT_QOS, nanoseconds, OUTPUT_QOS, stamp
    node = rclpy.create_node('drivetrain_replay', namespace=namespace or '/')
    answered = {'stamp': -1}
    done = threading.Condition()

    def on_output(msg):
        with done:
            answered['stamp'] = max(answered['stamp'], nanoseconds(msg.header.stamp))
            done.notify_all()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = BackgroundSpin(executor)
    try:
        pubs = {'torque': node.create_publisher(Float64, 'engine/torque', 10),
                'throttle': node.create_publisher(Float64, 'engine/throttle', 10)}
        kinds = {kind for _, kind, _ in schedule}
        types = {'clutch': Float64, 'gear': Int32}
        pubs.update({kind: node.create_publisher(types[kind], topic, 10)
                     for kind, topic in DRIVER if kind in kinds})
        if clock:
            pubs['clock'] = node.create_publisher(Clock, '/clock', CLOCK_OUT_QOS)
            answers = node.create_subscription(JointState, 'drivetrain/joint_states',
                                               on_output, OUTPUT_QOS)
        described = element_names(recording)
        client = _parameter_client(node, namespace) if parameters or described else None
        spinner.start()
        used = {kind for _, kind, _ in schedule if kind in pubs}
        drivers = {k for k, _ in DRIVER}
        _wait_for_subscribers(node, {k: pubs[k] for k in used - drivers},
                              wait_for_subscribers)
        if clock:
            # The ticks' answers come on joint_states: its publisher must be matched too.
            deadline = time.monotonic() + wait_for_subscribers
            while not answers.get_publisher_count() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not answers.get_publisher_count():
                raise UserError(f'nobody publishes {answers.topic_name} (waited '
                                f'{wait_for_subscribers:g} s): the node answers each tick '
                                'there; nothing was replayed', FAILED)
            time.sleep(MATCH_SETTLE)
        if client is not None and (described or any(kind == 'parameters'
                                                    for _, kind, _ in schedule)) \
                and not client.wait_for_services(SERVICE_TIMEOUT):
            raise UserError(f'{_remote(namespace)}: its parameter services did not appear '
                            f'within {SERVICE_TIMEOUT:g} s: '
                            + ('nothing was replayed' if described
                               else 'no parameter change replayed'), FAILED)
        if described:
            _check_drivetrain(client, described, namespace)
        # The driver topics once the node is known to run this chain (it has them then).
        _wait_for_subscribers(node, {k: pubs[k] for k in used & drivers},
                              wait_for_subscribers)
        counts = dict.fromkeys(pubs, 0)
        if parameters:
            counts['parameter changes'] = 0
        if not schedule:
            return counts
        t0, start = schedule[0][0], time.monotonic()
        previous = None
        for t, kind, value in schedule:
            due = start + (t - t0) / rate
            if kind == 'clock' and previous in INPUT_KINDS:
                due = max(due, time.monotonic() + INPUT_GAP)
            pause = due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            if kind == 'clock':
                tick_ns = round(t * 1e9)
                pubs['clock'].publish(Clock(clock=stamp(tick_ns)))
                with done:
                    if not done.wait_for(lambda: answered['stamp'] >= tick_ns, tick_timeout):
                        topic = node.resolve_topic_name('drivetrain/joint_states')
                        raise UserError(
                            f'the node did not answer the tick at t = {t:.6f} s within '
                            f'{tick_timeout:g} s (no {topic} stamped with it; is it '
                            'running with use_sim_time:=true?); '
                            f"{counts['clock']} ticks were replayed", FAILED)
                counts[kind] += 1
            elif kind == 'parameters':
                _set_parameters(client, value, t, namespace)
                counts['parameter changes'] += 1
            else:
                message = Int32(data=int(value)) if kind == 'gear' else Float64(data=value)
                pubs[kind].publish(message)
                counts[kind] += 1
            previous = kind
        return counts
    finally:
        spinner.stop()
        node.destroy_node()


def _remote(namespace):
    return (namespace or '').rstrip('/') + '/' + NODE_NAME


def _wait_for_subscribers(node, pubs, timeout):
    """Wait (bounded) until each publisher has a subscriber; UserError naming the missing."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not all(
            p.get_subscription_count() for p in pubs.values()):
        time.sleep(0.01)
    missing = [p.topic_name for p in pubs.values() if not p.get_subscription_count()]
    if missing:
        raise UserError(f"nobody subscribes to {', '.join(missing)} (waited {timeout:g} s): "
                        'start the node first (replay --namespace NS for a node under NS); '
                        'nothing was replayed', FAILED)


def element_names(initial):
    """Return the element quantities (ROS names) of a recording's description; () for none."""
    from ..core.parameters import element_specs
    from ..files.description import from_values
    if not initial.get('model.description'):
        return ()
    return tuple(element_specs(from_values({'model.description':
                                            initial['model.description']})))


def _check_drivetrain(client, names, namespace):
    """Refuse (UserError) a target node that lacks one of the recorded chain's parameters."""
    future = client.list_parameters()
    finished = threading.Event()
    future.add_done_callback(lambda _: finished.set())
    if not finished.wait(SERVICE_TIMEOUT):
        raise UserError(f'{_remote(namespace)}: no answer to list_parameters within '
                        f'{SERVICE_TIMEOUT:g} s: nothing was replayed', FAILED)
    known = set(future.result().result.names)
    missing = [name for name in names if name not in known]
    if missing:
        raise UserError(f'{_remote(namespace)} runs another drivetrain than the recording: '
                        f'it has no parameter {missing[0]} (of {len(missing)} of the '
                        "recorded description's element quantities missing); start it with "
                        "the recording's model.file: nothing was replayed", FAILED)


def _parameter_client(node, namespace):
    from rclpy.parameter_client import AsyncParameterClient
    return AsyncParameterClient(node, _remote(namespace))


def _set_parameters(client, change, t, namespace):
    """Set one recorded change on the node and wait (bounded) for its answer."""
    from rclpy.parameter import Parameter
    future = client.set_parameters([Parameter(name, value=value)
                                    for name, value in change.items()])
    finished = threading.Event()
    future.add_done_callback(lambda _: finished.set())
    if not finished.wait(SERVICE_TIMEOUT):
        raise UserError(f'{_remote(namespace)}: no answer to the parameter change at '
                        f't = {t:.6f} s within {SERVICE_TIMEOUT:g} s', FAILED)
    refused = [r.reason for r in future.result().results if not r.successful]
    if refused:
        raise UserError(f'{_remote(namespace)} refused the recorded parameter change at '
                        f"t = {t:.6f} s: {'; '.join(refused)}", FAILED)
