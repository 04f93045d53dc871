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
them: a node's executor serves its input subscriptions first.)
"""

import time

from .inputs import TORQUE
from .simulate import read_recording

#: Pause after an input before the next /clock, s: the input is taken first.
INPUT_GAP = 0.002
#: Longest wait for the node's output of a tick, s.
TICK_TIMEOUT = 2.0


def events(path, namespace=None, clock=False):
    """Return [(time s, kind, value)] of a recording: kind 'torque', 'throttle' or 'clock'."""
    rec = read_recording(path, namespace)
    out = [(e.time, 'torque' if e.topic == TORQUE else 'throttle', e.value)
           for block in rec.inputs for e in block.events()]
    if clock:
        out += [(t, 'clock', None) for t in rec.ticks]
    # An input stamped t arrived after the tick at t (the node stamps it with the last
    # tick): at a tie the tick goes first, and the input drives the next one.
    return sorted(out, key=lambda e: (e[0], e[1] != 'clock'))


def replay(path, namespace='', source_namespace=None, clock=False, rate=1.0,
           wait_for_subscribers=5.0):
    """Publish the recording's inputs (and /clock); return the counts published."""
    import threading
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from .ros_messages import CLOCK_OUT_QOS, nanoseconds, OUTPUT_QOS, stamp
    schedule = events(path, source_namespace, clock)
    rclpy.init()
    node = rclpy.create_node('drivetrain_replay', namespace=namespace or '/')
    answered = {'stamp': -1}
    done = threading.Condition()

    def on_output(msg):
        with done:
            answered['stamp'] = max(answered['stamp'], nanoseconds(msg.header.stamp))
            done.notify_all()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    try:
        pubs = {'torque': node.create_publisher(Float64, 'engine/torque', 10),
                'throttle': node.create_publisher(Float64, 'engine/throttle', 10)}
        if clock:
            pubs['clock'] = node.create_publisher(Clock, '/clock', CLOCK_OUT_QOS)
            node.create_subscription(JointState, 'drivetrain/joint_states', on_output,
                                     OUTPUT_QOS)
        spinner.start()
        deadline = time.monotonic() + wait_for_subscribers
        while time.monotonic() < deadline and not all(
                p.get_subscription_count() for p in pubs.values()):
            time.sleep(0.01)
        counts = dict.fromkeys(pubs, 0)
        if not schedule:
            return counts
        t0, start = schedule[0][0], time.monotonic()
        previous = None
        for t, kind, value in schedule:
            due = start + (t - t0) / rate
            if kind == 'clock' and previous in ('torque', 'throttle'):
                due = max(due, time.monotonic() + INPUT_GAP)
            pause = due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            if kind == 'clock':
                tick_ns = round(t * 1e9)
                pubs['clock'].publish(Clock(clock=stamp(tick_ns)))
                with done:
                    done.wait_for(lambda: answered['stamp'] >= tick_ns, TICK_TIMEOUT)
            else:
                pubs[kind].publish(Float64(data=value))
            counts[kind] += 1
            previous = kind
        return counts
    finally:
        executor.shutdown()
        if spinner.is_alive():
            spinner.join()
        node.destroy_node()
        rclpy.try_shutdown()
