"""
rerun: the live logger, the drivetrain schematic, the offline view.

Imports core, sizing and files; never rclpy.
"""

__all__ = [
    'chain_view',
    'live',
    'schematic',
    'view',
]
