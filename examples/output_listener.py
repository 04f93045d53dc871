#!/usr/bin/env python3
"""
Listen to a running drivetrain_node: shaft torque and vehicle speed.

    python examples/output_listener.py --count 1000 [--namespace /rig1]

Prints one JSON line when --count messages of drivetrain/shaft_torque have
arrived: how many, the lowest and highest shaft torque (N·m), the last
vehicle speed (m/s) and the engine speed range (rad/s, from joint_states).
Exit 1 when nothing arrives within --wait s.
"""

import argparse
import json
import sys
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


def main():
    """Listen; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=1000, help='shaft torques to take')
    parser.add_argument('--namespace', default='', help="the node's namespace")
    parser.add_argument('--wait', type=float, default=20.0, help='timeout, s')
    args = parser.parse_args()
    prefix = args.namespace.rstrip('/') + '/' if args.namespace else ''
    # Deep and best effort: every sample of a 1-kHz stream, never slowing the node.
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                     reliability=ReliabilityPolicy.BEST_EFFORT)
    rclpy.init()
    node = rclpy.create_node('output_listener')
    torques, speeds, engine = [], [], []
    node.create_subscription(Float64, prefix + 'drivetrain/shaft_torque',
                             lambda m: torques.append(m.data), qos)
    node.create_subscription(Float64, prefix + 'drivetrain/vehicle_speed',
                             lambda m: speeds.append(m.data), qos)
    node.create_subscription(JointState, prefix + 'drivetrain/joint_states',
                             lambda m: engine.append(m.velocity[0]), qos)
    try:
        deadline = time.monotonic() + args.wait
        while len(torques) < args.count:
            if time.monotonic() > deadline:
                print(f'output_listener: {len(torques)} of {args.count} shaft torques after '
                      f'{args.wait:g} s', file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.1)
        taken = torques[:args.count]
        print(json.dumps({'messages': len(taken), 'shaft_torque_min': min(taken),
                          'shaft_torque_max': max(taken),
                          'vehicle_speed_last': speeds[-1] if speeds else None,
                          'engine_speed_min': min(engine) if engine else None,
                          'engine_speed_max': max(engine) if engine else None}))
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
