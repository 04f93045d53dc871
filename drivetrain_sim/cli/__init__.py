"""
The drivetrain-sim command: one module per subcommand, reports and plots.

The top layer: may import every other subpackage.
"""

__all__ = [
    'demo',
    'export',
    'info',
    'main',
    'paper_report',
    'sizing_report',
    'sweep',
    'sweep_plot',
]
