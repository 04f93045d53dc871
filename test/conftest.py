"""
Session-wide test environment, set before any test module imports rclpy.

DDS must stay on loopback here, and a test run gets its own ROS domain unless
the caller (e.g. the Makefile) already chose one; individual tests may still
pick their own. Plots never open a window.
"""

import os
import sys

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['MPLBACKEND'] = 'Agg'
# Without a sourced ROS, the venv holding the ROS wheels is the ament prefix.
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
