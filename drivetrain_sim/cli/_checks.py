"""
Options checked before a command computes: one line naming what was typed.

argparse checks that a number is a number; whether it is allowed is said
here, in the option's own terms (`--max-inertia -1`, not a quantity derived
from it), and a pair given in the wrong order is refused, never swapped.
"""

import math

from ..core.errors import UserError


def typed(value):
    """Return a number as the user would have typed it (40, not 40.0)."""
    return '%g' % value


def positive(option, value, unit='', example=None):
    """Refuse an option's value that is not a finite number > 0 (None: not given)."""
    if value is None or (value > 0.0 and math.isfinite(value)):
        return
    hint = f', e.g. {option} {example}' if example is not None else ''
    raise UserError(f'{option} {typed(value)} is not allowed: it must be a number > 0'
                    + (f' ({unit})' if unit else '') + hint)


def increasing_pair(option, pair, unit, example):
    """Refuse LO HI unless 0 < LO < HI, both finite; never swap them (None: not given)."""
    if pair is None:
        return
    low, high = pair
    given = f'{option} {typed(low)} {typed(high)}'
    if not all(math.isfinite(v) for v in pair) or not low > 0.0:
        raise UserError(f'{given} is not allowed: LO and HI must be numbers > 0 ({unit}), '
                        f'e.g. {option} {example}')
    if not low < high:
        # The order is the user's to fix: swapped silently, a typo would pass unseen.
        fixed = f'{typed(high)} {typed(low)}' if low > high else example
        raise UserError(f'{given} is not allowed: LO must be below HI ({unit}), '
                        f'e.g. {option} {fixed}')
