#!/usr/bin/env python3
"""
Change a parameter of a running drivetrain_node (what `ros2 param set` does).

    python examples/set_parameter.py absorber.inertia 0.006 [--namespace /rig1]

The value is read as YAML (0.006, true, road). The node checks it against
the rest and applies it from the next physics step on, or refuses it with a
reason: printed, exit 0 when applied, 2 when refused, 1 when no node answers.
"""

import argparse
import sys

import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
import yaml


def main():
    """Set the parameter; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('name', help='parameter name, e.g. absorber.inertia')
    parser.add_argument('value', help='new value (YAML)')
    parser.add_argument('--namespace', default='', help="the node's namespace")
    parser.add_argument('--wait', type=float, default=20.0, help='service timeout, s')
    args = parser.parse_args()
    value = yaml.safe_load(args.value)
    if isinstance(value, int) and not isinstance(value, bool):
        value = float(value)       # the node's numeric parameters are doubles
    rclpy.init()
    node = rclpy.create_node('set_parameter')
    service = args.namespace.rstrip('/') + '/drivetrain_sim/set_parameters'
    client = node.create_client(SetParameters, service)
    try:
        if not client.wait_for_service(timeout_sec=args.wait):
            print(f'set_parameter: no {service} after {args.wait:g} s', file=sys.stderr)
            return 1
        request = SetParameters.Request(
            parameters=[Parameter(args.name, value=value).to_parameter_msg()])
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.wait)
        if not future.done():
            print(f'set_parameter: {service} did not answer', file=sys.stderr)
            return 1
        (result,) = future.result().results
        if not result.successful:
            print(f'set_parameter: refused: {result.reason}', file=sys.stderr)
            return 2
        print(f'set_parameter: {args.name} = {value!r}')
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
