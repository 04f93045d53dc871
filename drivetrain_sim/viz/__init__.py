"""
rerun: the live loggers (the paper car's, a chain's), the drivetrain schematic, the offline views.

Imports core, sizing and files; never rclpy.
"""

__all__ = [
    'chain_live',
    'chain_schematic',
    'chain_view',
    'live',
    'schematic',
    'view',
]
