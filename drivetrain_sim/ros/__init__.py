"""
The ROS 2 shell: the node, its messages and diagnostics, the recorder, replay.

Everything that needs rclpy or ROS message packages. Imports core, files and
viz (the node's live rerun logger).
"""

__all__ = [
    'diagnostics',
    'messages',
    'node',
    'node_chain',
    'node_diagnostics',
    'node_inputs',
    'node_lifecycle',
    'node_lockstep',
    'node_loop',
    'node_main',
    'node_parameters',
    'node_publishing',
    'node_recording',
    'node_services',
    'node_driver',
    'node_usage',
    'realtime_settings',
    'recorder',
    'replay',
    'simulate',
    'simulate_chain',
    'simulation_services',
    'spinning',
    'take',
]
