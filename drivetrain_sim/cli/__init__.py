"""
The drivetrain-sim command: one module per subcommand, reports and plots.

The top layer: may import every other subpackage.
"""

__all__ = [
    'analyze',
    'demo',
    'export',
    'fmu',
    'info',
    'main',
    'paper',
    'recover',
    'replay',
    'simulate',
    'sweep',
    'tune',
    'view',
]
