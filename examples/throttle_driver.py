#!/usr/bin/env python3
"""
Drive a running drivetrain_node with a throttle ramp on engine/throttle.

    python examples/throttle_driver.py --from 0.3 --to 0.8 --duration 10 [--namespace /rig1]

Waits (up to --wait s) until the node's engine/throttle subscription is
matched, then publishes the ramp at 50 Hz by this process's clock, and keeps
publishing the last value for --hold s (inputs are best effort: one message
may be lost, a held value is not). Exit 0 when the ramp was sent, 1 when no
node listened.
"""

import argparse
import sys
import time

import rclpy
from std_msgs.msg import Float64


def main():
    """Publish the ramp; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--from', dest='start', type=float, default=0.3, help='first pedal')
    parser.add_argument('--to', dest='end', type=float, default=0.8, help='last pedal')
    parser.add_argument('--duration', type=float, default=10.0, help='ramp length, s')
    parser.add_argument('--namespace', default='', help="the node's namespace")
    parser.add_argument('--wait', type=float, default=20.0, help='discovery timeout, s')
    parser.add_argument('--hold', type=float, default=0.2,
                        help='how long the last value is published after the ramp, s')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('throttle_driver')
    topic = args.namespace.rstrip('/') + '/engine/throttle' if args.namespace \
        else 'engine/throttle'
    pub = node.create_publisher(Float64, topic, 10)
    try:
        deadline = time.monotonic() + args.wait
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                print(f'throttle_driver: no node subscribes {pub.topic_name} after '
                      f'{args.wait:g} s', file=sys.stderr)
                return 1
            time.sleep(0.05)
        start = time.monotonic()
        while True:
            elapsed = time.monotonic() - start
            share = min(1.0, elapsed / args.duration)
            pub.publish(Float64(data=args.start + (args.end - args.start) * share))
            if elapsed >= args.duration + args.hold:
                break
            time.sleep(0.02)
        print(f'throttle_driver: sent {args.start:g} -> {args.end:g} over '
              f'{args.duration:g} s on {pub.topic_name}')
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
