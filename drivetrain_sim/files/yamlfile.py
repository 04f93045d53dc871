"""
Reading the package's YAML (parameter files, scenarios, --set values) the one way.

PyYAML follows YAML 1.1, whose floats need a dot and a signed exponent: it
reads ``6e-3`` and ``1E3`` as strings, where rcl's parser (the node's) and
YAML 1.2 read numbers. Loader adds YAML 1.2's float form, so a file means the
same to the CLI as to the node. A file that is not YAML, or not text, is one
line naming the file, its line and what the parser expected (errors.UserError).
No ROS imports.
"""

import re

import yaml

from ..core.errors import UserError

#: YAML 1.2 core schema floats (and ints with an exponent), which YAML 1.1 reads as strings.
_FLOAT_12 = re.compile(r'^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$')


class Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats (``5e-3``, ``1E3``, ``.5``) as numbers."""


Loader.yaml_implicit_resolvers = {
    key: list(resolvers) for key, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
for _first in '-+0123456789.':
    # After the 1.1 resolvers: an int stays an int, only what they leave a string changes.
    Loader.yaml_implicit_resolvers.setdefault(_first, []).append(
        ('tag:yaml.org,2002:float', _FLOAT_12))


def loads(text, source='value'):
    """Parse YAML text with Loader; a syntax error is a UserError naming ``source``."""
    try:
        return yaml.load(text, Loader=Loader)
    except yaml.YAMLError as error:
        raise UserError(f'{source}: not valid YAML: {_what(error)}') from None


def load(path, what='YAML file'):
    """Read a YAML file; UserError for a file that is not YAML text (OSError passes)."""
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.load(stream, Loader=Loader)
    except UnicodeDecodeError as error:
        hint = ' (an MCAP recording?)' if str(path).endswith('.mcap') else ''
        raise UserError(f'{path}: not a {what}: not UTF-8 text{hint} '
                        f'(byte {error.start})') from None
    except yaml.YAMLError as error:
        raise UserError(f'{path}: not a {what}: {_what(error)}') from None


def _what(error):
    """One line of a YAML error: the problem and where (line and column, from 1)."""
    mark = getattr(error, 'problem_mark', None)
    problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
    where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
    return f'{problem}{where}'
