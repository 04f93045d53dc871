"""
Sizing an absorber: frequency response, tuning, run-ups, the paper's program.

Computes and returns objects; formatting and plots live in cli/. Imports
core only.
"""

__all__ = [
    'absorber_runup',
    'analyze',
    'chain_report',
    'chain_tuning',
    'frequency_response',
    'paper',
    'recommend',
    'rkfixed',
    'runup',
    'tuning',
]
