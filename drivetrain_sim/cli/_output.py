"""
The one overwrite rule of every command that writes a file (docs/usage.md, "Files").

A command never replaces an existing file unless it is given --force; the
check comes before any work, so a refused command has computed nothing and
changed nothing. A command whose output names come from its inputs (a
recording's .rrd beside it) applies the same rule to those names.
"""

import os

from ..core.errors import UserError

#: The rule as each writing command's --help says it.
RULE = ('an existing file is never replaced unless --force is given (checked before any '
        'work)')


def add_force(parser, what):
    """Add --force to a writing command's parser; `what` names the files it may replace."""
    parser.add_argument('--force', action='store_true',
                        help=f'replace {what} if it exists; without it {RULE}')


def refused(path):
    """Return the line that refuses to replace an existing file."""
    return f'{path} exists: give --force to replace it, or another name'


def refuse_existing(paths, force):
    """Refuse (UserError, exit 2) when one of the paths exists and --force was not given."""
    if force:
        return
    for path in paths:
        # A device or a pipe (/dev/full, /dev/stdout) is written to, not replaced.
        if path is not None and os.path.isfile(path):
            raise UserError(refused(path))
