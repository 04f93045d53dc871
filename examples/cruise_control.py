#!/usr/bin/env python3
"""
A cruise controller closing the loop around drivetrain_node, in lockstep via /clock.

    drivetrain_node --ros-args -p use_sim_time:=true &
    python examples/cruise_control.py --speed 6.0 --duration 10 [--namespace /rig1]

The node runs in external mode: it advances only when this script publishes
/clock. Each tick (--tick s of simulated time) the script publishes /clock,
waits for the drivetrain/joint_states stamped with it, reads the vehicle
speed v = φ2'·r/i0, and publishes the throttle of a PI controller with
anti-windup for the next tick. Nothing depends on wall time, so two runs on
fresh nodes give the same numbers bit for bit; the printed digest (SHA-256 of
every tick's time, speed and throttle as exact floats) shows it. The one
assumption: each throttle reaches the node before the next /clock (the
script leaves --gap s of wall time between them).
"""

import argparse
import hashlib
import json
import sys
import time

from builtin_interfaces.msg import Time
import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

#: The node's default wheel radius (m) and final drive ratio (docs/interface.md).
WHEEL_RADIUS, FINAL_DRIVE = 0.34, 4.1


class Controller:
    """PI on vehicle speed, pedal clamped to [0, 1]; the integral stops while clamped."""

    def __init__(self, setpoint, kp, ki, tick):
        """Hold the set point (m/s), the gains (1/(m/s), 1/m) and the tick (s)."""
        self.setpoint, self.kp, self.ki, self.tick = setpoint, kp, ki, tick
        self.integral = 0.0

    def update(self, speed):
        """Return the pedal for the next tick at the measured speed, m/s."""
        error = self.setpoint - speed
        candidate = self.kp * error + self.ki * (self.integral + error * self.tick)
        if 0.0 <= candidate <= 1.0:
            self.integral += error * self.tick
        return min(1.0, max(0.0, candidate))


def main():
    """Run the loop; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--speed', type=float, default=6.0, help='set point, m/s')
    parser.add_argument('--duration', type=float, default=10.0, help='simulated s')
    parser.add_argument('--tick', type=float, default=0.01, help='control period, s')
    parser.add_argument('--kp', type=float, default=2.0, help='proportional gain, 1/(m/s)')
    parser.add_argument('--ki', type=float, default=1.0, help='integral gain, 1/m')
    parser.add_argument('--gap', type=float, default=0.002,
                        help='wall time between a throttle and the next /clock, s')
    parser.add_argument('--namespace', default='', help="the node's namespace")
    parser.add_argument('--wait', type=float, default=20.0, help='timeout, s')
    args = parser.parse_args()
    prefix = args.namespace.rstrip('/') + '/' if args.namespace else ''
    rclpy.init()
    node = rclpy.create_node('cruise_control')
    latest = {}
    node.create_subscription(JointState, prefix + 'drivetrain/joint_states',
                             lambda m: latest.__setitem__(
                                 m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m), 100)
    throttle = node.create_publisher(Float64, prefix + 'engine/throttle', 10)
    clock = node.create_publisher(Clock, '/clock', 10)
    controller = Controller(args.speed, args.kp, args.ki, args.tick)
    digest, rows = hashlib.sha256(), 0
    try:
        deadline = time.monotonic() + args.wait
        while not (clock.get_subscription_count() and throttle.get_subscription_count()):
            if time.monotonic() > deadline:
                print('cruise_control: no node in external mode (use_sim_time) found',
                      file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        ticks = round(args.duration / args.tick)
        speed = pedal = 0.0
        for k in range(ticks + 1):
            t_ns = round(k * args.tick * 1e9)
            tick = Clock(clock=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9))
            deadline = time.monotonic() + args.wait
            while t_ns not in latest:
                # /clock is best effort: the first ticks may go out before the node has
                # matched this publisher. A repeated tick advances nothing (same time).
                clock.publish(tick)
                if time.monotonic() > deadline:
                    print(f'cruise_control: no output at t = {t_ns / 1e9:g} s', file=sys.stderr)
                    return 1
                end = time.monotonic() + 0.5
                while t_ns not in latest and time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.01)
            speed = latest.pop(t_ns).velocity[1] * WHEEL_RADIUS / FINAL_DRIVE
            pedal = controller.update(speed)
            throttle.publish(Float64(data=pedal))
            digest.update(f'{t_ns} {speed!r} {pedal!r}\n'.encode())
            rows += 1
            time.sleep(args.gap)
        print(json.dumps({'ticks': rows, 'final_speed_m_s': speed, 'final_throttle': pedal,
                          'setpoint_m_s': args.speed, 'sha256': digest.hexdigest()}))
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
