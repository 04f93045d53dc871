"""
Launch drivetrain_node with a parameter file under a namespace (a ROS 2 installation).

    ros2 launch drivetrain_sim drivetrain.launch.py namespace:=rig1 \
        params_file:=/path/to/params.yaml

`ros2 launch` needs the launch and launch_ros packages of a ROS 2 installation;
the PyPI wheels the venv holds do not include them (docs/examples.md).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Return the node with its parameter file and namespace as launch arguments."""
    share = get_package_share_directory('drivetrain_sim')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and its topics'),
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'gaz_paper.yaml'),
                              description='ROS 2 parameter YAML file (default: the paper)'),
        Node(package='drivetrain_sim', executable='drivetrain_node', name='drivetrain_sim',
             namespace=LaunchConfiguration('namespace'),
             parameters=[LaunchConfiguration('params_file')], output='screen'),
    ])
