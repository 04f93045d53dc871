"""
Launch drivetrain_node under a namespace, with a parameter file, sim time and a log level.

    ros2 launch drivetrain_sim drivetrain.launch.py namespace:=rig1 \
        params_file:=/path/to/params.yaml use_sim_time:=true log_level:=debug

Arguments and their defaults (`ros2 launch drivetrain_sim drivetrain.launch.py
--show-args` lists them too):

- namespace: '' (none);
- node_name: drivetrain_sim (a params file's section must name it, or use '/**:');
- params_file: '' = the node's built-in car (what `drivetrain_node` alone runs);
  the paper's car is `params_file:=$(ros2 pkg prefix drivetrain_sim)/share/
  drivetrain_sim/config/gaz_paper.yaml`;
- use_sim_time: false (true: lockstep with /clock, timing.mode external);
- log_level: info (debug adds the node's reports).

`ros2 launch` needs the launch and launch_ros packages of a ROS 2 installation;
the PyPI wheels the venv holds do not include them (docs/examples.md).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _node(context):
    """Return the node with the arguments' values (an empty params_file: none)."""
    value = {name: LaunchConfiguration(name).perform(context) for name in
             ('namespace', 'node_name', 'params_file', 'use_sim_time', 'log_level')}
    parameters = [value['params_file']] if value['params_file'] else []
    parameters.append({'use_sim_time': value['use_sim_time'].strip().lower() == 'true'})
    return [Node(package='drivetrain_sim', executable='drivetrain_node',
                 name=value['node_name'], namespace=value['namespace'],
                 parameters=parameters, output='screen',
                 ros_arguments=['--log-level', value['log_level']])]


def generate_launch_description():
    """Return the node with its namespace, name, parameter file, sim time and log level."""
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and its topics (none)'),
        DeclareLaunchArgument('node_name', default_value='drivetrain_sim',
                              description='the node name (a params file section names it)'),
        DeclareLaunchArgument('params_file', default_value='',
                              description="ROS 2 parameter YAML file ('': the node's "
                                          'built-in car; the paper: config/gaz_paper.yaml)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='true: lockstep with /clock (timing.mode external)'),
        DeclareLaunchArgument('log_level', default_value='info',
                              description='debug, info, warn, error or fatal'),
        OpaqueFunction(function=_node),
    ])
