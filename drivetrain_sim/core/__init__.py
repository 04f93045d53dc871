"""
The model and running it, numpy and scipy only.

Parameters and matrices of eq. (1), the stepper (exact and collocation, the
compiled kernel), loads, inputs, timing, the Runtime every shell drives, bulk
offline drives and the metrics of a drive. Imports no other subpackage and
nothing of ROS, rerun, MCAP or YAML (test/house/test_layout.py).
"""

__all__ = [
    'analysis',
    'chain_analysis',
    'chain_runtime',
    'chain_simulator',
    'chain_step',
    'collocation',
    'divergence',
    'driver_inputs',
    'drive_metrics',
    'elements',
    'errors',
    'hybrid',
    'hybrid_compiled',
    'hybrid_modes',
    'inputs',
    'kernel',
    'loads',
    'model',
    'offline',
    'order_map',
    'pendulum_step',
    'parameters',
    'plausibility',
    'runtime',
    'simulator',
    'timing',
]
