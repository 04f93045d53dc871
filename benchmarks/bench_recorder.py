"""
Benchmark: the recorder's cost per message in the caller and end to end, vs inline writing.

Usage: .venv/bin/python benchmarks/bench_recorder.py [--cycles N] [--paced-seconds S]
[--smoke] [--results DIR]

The message mix is the node's per output cycle: two sensor_msgs/JointState
(joint_states, absorber_state) and four std_msgs/Float64. Messages are built
before timing starts (building them is the node's cost either way). Peers,
in the same process and run:

- inline: the bare mcap Writer (chunked, zstd) with serialize_message called
  in the caller, i.e. what a loop without a recorder thread would pay;
- recorder: Recorder.write() in the caller; serialization (and the exact-CDR
  cut), chunking, compression and I/O on the recorder's thread.

Burst: every message written as fast as the caller can. "caller" is the
time spent in the write calls per message; "end to end" runs from the first
write to a closed file on disk. Paced: a 1 kHz loop on absolute deadlines
writing one cycle (6 messages) per period for a few seconds; the table gives
the time per cycle spent in the writes (p50, p99, max) and how late the loop
woke (p50, p95, p99, max) and how often it lost a whole period and
resynchronised, with nothing written as the baseline. The recorder thread
competes for the GIL (it lets go every 32 messages), which is what the
paced lateness shows; on this VM the p99 and max of even the baseline are
scheduling noise (single gaps of tens of ms), so compare p50 and p95.

Goals: Recorder.write() costs the caller at most a quarter of inline
writing; end to end it is within 1.5x of inline (the hand-off loses
nothing); in the paced loop its p95 lateness stays within 100 µs of the
loop that writes nothing.
"""

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
# Without a sourced ROS, the venv holding the ROS wheels is the ament prefix.
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

import _results  # noqa: E402 (benchmarks/, the script's own folder)
from drivetrain_sim.files.msg_definitions import message_definition  # noqa: E402
from drivetrain_sim.ros.recorder import Recorder  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

GOAL_CALLER = 0.25      # Recorder.write() / inline, caller µs a message
GOAL_END_TO_END = 1.5   # Recorder / inline, end to end µs a message
GOAL_P95_LATE = 100.0   # µs, paced p95 lateness beyond the loop writing nothing
from std_msgs.msg import Float64  # noqa: E402

TOPICS = [('/drivetrain/joint_states', 'sensor_msgs/msg/JointState'),
          ('/drivetrain/shaft_torque', 'std_msgs/msg/Float64'),
          ('/drivetrain/absorber_torque', 'std_msgs/msg/Float64'),
          ('/drivetrain/absorber_state', 'sensor_msgs/msg/JointState'),
          ('/drivetrain/vehicle_speed', 'std_msgs/msg/Float64'),
          ('/engine/throttle', 'std_msgs/msg/Float64')]


def cycle_messages(i):
    """Return the 6 (topic, message) of output cycle i, as the node builds them."""
    t = i * 1e-3
    joints = JointState()
    joints.header.stamp.sec, joints.header.stamp.nanosec = i // 1000, (i % 1000) * 1_000_000
    joints.name = ['engine', 'vehicle', 'absorber']
    joints.position = [196.0 * t, 195.9 * t, 196.0 * t + 0.01]
    joints.velocity = [196.0 + 0.1 * i % 3, 195.9, 196.2]
    joints.effort = [250.0, 198.0, -2.0]
    absorber = JointState()
    absorber.header.stamp = joints.header.stamp
    absorber.name = ['absorber_twist']
    absorber.position, absorber.velocity, absorber.effort = [0.01], [0.2], [-2.0]
    values = [Float64(data=198.0 + i * 1e-3), Float64(data=-2.0), Float64(data=12.5),
              Float64(data=0.3)]
    msgs = [joints, values[0], values[1], absorber, values[2], values[3]]
    return [(topic, msg) for (topic, _), msg in zip(TOPICS, msgs)]


class InlineWriter:
    """The peer: mcap Writer + serialize_message in the caller, nothing else."""

    def __init__(self, path):
        self.file = open(path, 'wb')
        self.writer = Writer(self.file, chunk_size=1024 * 1024,
                             compression=CompressionType.ZSTD)
        self.writer.start(profile='ros2', library='bench inline')
        schemas, self.channels = {}, {}
        for topic, type_name in TOPICS:
            if type_name not in schemas:
                schemas[type_name] = self.writer.register_schema(
                    type_name, 'ros2msg', message_definition(type_name).encode())
            self.channels[topic] = self.writer.register_channel(
                topic, 'cdr', schemas[type_name], {'offered_qos_profiles': ''})

    def write(self, topic, msg, log_time_ns):
        self.writer.add_message(self.channels[topic], log_time_ns, serialize_message(msg),
                                log_time_ns)
        return True

    def close(self):
        self.writer.finish()
        self.file.close()


def make_recorder(path):
    rec = Recorder(path, parameters={'bench': True}, queue_size=10**7)
    for topic, type_name in TOPICS:
        rec.add_topic(topic, type_name)
    return rec


def count_messages(path):
    with open(path, 'rb') as file:
        return make_reader(file).get_summary().statistics.message_count


def burst(kind, directory, cycles, run):
    """Return (caller µs/msg, end-to-end µs/msg, messages in the file)."""
    messages = [(topic, msg, i * 1_000_000) for i in range(cycles)
                for topic, msg in cycle_messages(i)]
    path = os.path.join(directory, f'burst-{kind}-{run}.mcap')
    sink = InlineWriter(path) if kind == 'inline' else make_recorder(path)
    write = sink.write
    start = time.perf_counter()
    for topic, msg, stamp in messages:
        write(topic, msg, stamp)
    in_caller = time.perf_counter() - start
    sink.close()
    total = time.perf_counter() - start
    if kind == 'recorder':
        status = sink.status()
        assert status['state'] == 'closed' and status['dropped'] == 0, status
    n = len(messages)
    found = count_messages(path)
    assert found == n, (kind, found, n)
    return in_caller / n * 1e6, total / n * 1e6, found


def paced(kind, directory, seconds, period=1e-3):
    """Return per-cycle write times, wake-up lateness (µs) and resyncs of a 1 kHz loop."""
    cycles = int(seconds / period)
    prebuilt = [cycle_messages(i) for i in range(cycles)]
    sink = None
    if kind == 'inline':
        sink = InlineWriter(os.path.join(directory, 'paced-inline.mcap'))
    elif kind == 'recorder':
        sink = make_recorder(os.path.join(directory, 'paced-recorder.mcap'))
    work, late, missed = [], [], 0
    next_wake = time.perf_counter() + period
    for i in range(cycles):
        delay = next_wake - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        woke = time.perf_counter()
        late.append((woke - next_wake) * 1e6)
        if sink is not None:
            stamp = i * 1_000_000
            for topic, msg in prebuilt[i]:
                sink.write(topic, msg, stamp)
        done = time.perf_counter()
        work.append((done - woke) * 1e6)
        next_wake += period
        if done - next_wake > period:       # a whole period lost: resync, do not burst
            missed += 1
            next_wake = done + period
    if sink is not None:
        sink.close()
    return work, late, missed


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--cycles', type=int, default=20000,
                        help='output cycles of the burst runs (6 messages each)')
    parser.add_argument('--paced-seconds', type=float, default=3.0,
                        help='length of each paced 1 kHz run')
    _results.add_arguments(parser)
    args = parser.parse_args(argv)
    full = (args.cycles, args.paced_seconds) == (20000, 3.0)
    if args.smoke:
        args.cycles, args.paced_seconds = 1000, 0.3
    report = _results.Results('bench_recorder', _results.mode(args, full))
    with tempfile.TemporaryDirectory() as directory:
        serialize = []
        sample = [msg for _, msg in cycle_messages(1)]
        for _ in range(3):
            start = time.perf_counter()
            for _ in range(2000):
                for msg in sample:
                    serialize_message(msg)
            serialize.append((time.perf_counter() - start) / (2000 * len(sample)) * 1e6)
        results = {}
        for run, kind in enumerate(('inline', 'recorder') * 2):   # interleaved, best of 2
            caller, total, n = burst(kind, directory, args.cycles, run)
            best = results.get(kind)
            if best is None or caller < best[0]:
                results[kind] = (caller, min(total, best[1]) if best else total, n)
            elif total < best[1]:
                results[kind] = (best[0], total, n)
        pacing = {kind: paced(kind, directory, args.paced_seconds)
                  for kind in ('none', 'inline', 'recorder')}
        for kind in ('none', 'inline', 'recorder'):      # a second round, merged
            work, late, missed = paced(kind, directory, args.paced_seconds)
            pacing[kind] = (pacing[kind][0] + work, pacing[kind][1] + late,
                            pacing[kind][2] + missed)

    inline, rec = results['inline'], results['recorder']
    n = rec[2]
    print(f'burst: {n} messages ({args.cycles} cycles of 2 JointState + 4 Float64), '
          f'zstd, 1 MiB chunks; serialize_message alone {min(serialize):.2f} µs/msg')
    print()
    print(f'{"":28}{"caller µs/msg":>15}{"end to end µs/msg":>19}{"msgs/s to disk":>16}')
    for name, (caller, total, _) in (('inline Writer+serialize', inline),
                                     ('Recorder.write', rec)):
        print(f'{name:28}{caller:15.2f}{total:19.2f}{1e6 / total:16,.0f}')
    print(f'{"ratio recorder / inline":28}{rec[0] / inline[0]:15.2f}'
          f'{rec[1] / inline[1]:19.2f}{inline[1] / rec[1]:16.2f}')
    print()
    cycles = 2 * int(args.paced_seconds / 1e-3)
    print(f'paced: 1 kHz loop on absolute deadlines, {cycles} cycles of 6 messages each '
          '(two rounds, interleaved)')
    print()
    print(f'{"":28}{"write µs/cycle p50":>19}{"p99":>9}{"max":>9}'
          f'{"late µs p50":>13}{"p95":>8}{"p99":>8}{"max":>9}{"resyncs":>9}')
    for kind, label in (('none', 'nothing written'), ('inline', 'inline Writer+serialize'),
                        ('recorder', 'Recorder.write')):
        work, late, missed = pacing[kind]
        print(f'{label:28}{statistics.median(work):19.1f}{percentile(work, 0.99):9.1f}'
              f'{max(work):9.1f}{statistics.median(late):13.0f}{percentile(late, 0.95):8.0f}'
              f'{percentile(late, 0.99):8.0f}{max(late):9.0f}{missed:9d}')
    p95 = {kind: percentile(pacing[kind][1], 0.95) for kind in pacing}
    print()
    print('Goals:')
    for what, measured, target, ok in (
            ('Recorder.write() in the caller against inline writing, µs a message',
             f'{rec[0]:.2f} vs {inline[0]:.2f} ({rec[0] / inline[0]:.2f}x)',
             f'<= {GOAL_CALLER:g}x', rec[0] / inline[0] <= GOAL_CALLER),
            ('Recorder end to end against inline writing, µs a message',
             f'{rec[1]:.2f} vs {inline[1]:.2f} ({rec[1] / inline[1]:.2f}x)',
             f'<= {GOAL_END_TO_END:g}x', rec[1] / inline[1] <= GOAL_END_TO_END),
            ('paced 1-kHz loop with the recorder, p95 lateness beyond writing nothing',
             f'{p95["recorder"] - p95["none"]:+.0f} µs', f'<= {GOAL_P95_LATE:g} µs',
             p95['recorder'] - p95['none'] <= GOAL_P95_LATE)):
        print(f'  {what}: {measured} ({target}) -> ' + report.goal(what, ok, measured, target))
    _results.save(report, args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
