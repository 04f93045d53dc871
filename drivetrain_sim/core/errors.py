"""
What a user is told when a command cannot do what was asked: one line and an exit code.

The rule (docs/usage.md, "Bad input"): a refused input is one line saying what
was wrong and what is allowed, exit code 2; a failure while running (a full
disk, nobody listening) is one line, exit code 1; Ctrl-C is exit code 130
(SIGTERM 143). Never a traceback. The tools raise UserError (or an OSError,
a ValueError, which describe() turns into the same line) and the entry points
(cli.main, node.main) print it. No ROS imports.
"""

import difflib
import errno as _errno
import os

#: Exit codes.
REFUSED = 2
FAILED = 1
INTERRUPTED = 130
TERMINATED = 143


class UserError(Exception):
    """A message for the user (one line) and the exit code that goes with it."""

    def __init__(self, message, code=REFUSED):
        """Keep the line and the exit code."""
        super().__init__(message)
        self.code = code


class Interrupted(UserError):
    """Ctrl-C (SIGINT, exit 130) or SIGTERM (exit 143) while a command ran."""

    def __init__(self, code=INTERRUPTED):
        """Say which signal; the caller's cleanup says what was kept."""
        super().__init__('interrupted' if code == INTERRUPTED else 'terminated', code)


def suggest(name, known, prefix='did you mean '):
    """Return ' (did you mean a, b?)' for the closest names of ``known``, or ''."""
    close = difflib.get_close_matches(str(name), sorted(known), n=3, cutoff=0.6)
    return f' ({prefix}{" or ".join(close)}?)' if close else ''


#: Names that were renamed: {old name: what to give instead}, said when the old one is
#: used (core/parameters.py fills it).
RENAMED = {}


def unknown_name(name, known, what='parameter'):
    """Return the line that refuses an unknown name, with the closest known ones."""
    if name in RENAMED:
        return f'{what} {name!r} was renamed: {RENAMED[name]}'
    hint = suggest(name, known)
    if not hint:
        hint = f' (known: {", ".join(sorted(known))})'
    return f'unknown {what} {name!r}{hint}'


def os_error_line(error, path=None):
    """'PATH: strerror [ENAME]' for an OSError: the path and the errno, as a user reads it."""
    path = getattr(error, 'filename', None) or path
    code = _errno.errorcode.get(error.errno, '') if error.errno else ''
    text = error.strerror or str(error) or type(error).__name__
    return (f'{os.fspath(path)}: ' if path is not None else '') + text + \
        (f' [{code}]' if code else '')


def os_error_text(error, path=None):
    """os_error_line, and for a rosbag2 directory given as a file, which file to give."""
    line = os_error_line(error, path)
    path = getattr(error, 'filename', None) or path
    if isinstance(error, IsADirectoryError) and path is not None and os.path.isdir(path):
        line += bag_hint(path)
    return line


def bag_hint(directory):
    """': give one of its MCAP files, e.g. FILE' for a rosbag2 bag directory, or ''."""
    # A rosbag2 bag is a directory with metadata.yaml and its .mcap files.
    files = sorted(f for f in os.listdir(directory) if f.endswith('.mcap'))
    return f': give one of its MCAP files, e.g. {os.path.join(directory, files[0])}' \
        if files else ''


def describe(error, path=None):
    """Return (line, exit code) for an exception a command let through, or None."""
    if isinstance(error, UserError):
        return str(error), error.code
    if isinstance(error, KeyboardInterrupt):
        return 'interrupted', INTERRUPTED
    if isinstance(error, OSError):
        return os_error_text(error, path), REFUSED
    if isinstance(error, UnicodeDecodeError):
        where = f'{path}: ' if path else ''
        return f'{where}not a text file ({error.reason} at byte {error.start})', REFUSED
    if isinstance(error, ValueError):
        return str(error), REFUSED
    return None
