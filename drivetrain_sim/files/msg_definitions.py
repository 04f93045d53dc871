"""
Message definitions as rosbag2 stores them in MCAP schemas (encoding ``ros2msg``).

rosbag2 (``rosbag2_cpp::LocalMessageDefinitionSource``) builds a schema's data
from the installed ``.msg`` files, found through the ament index at
``get_package_share_directory(pkg)/msg/Type.msg``:

- the root type's ``.msg`` text first, exactly as installed, without a delimiter;
- then every dependency once, depth first, each as a newline, a line of 80 ``=``,
  a line ``MSG: <dependency as written in the .msg>`` (``std_msgs/Header``,
  ``rcl_interfaces/Parameter`` for a same-package ``Parameter``) and its text.
  The dependencies of one definition go in sorted order (rosbag2 keeps them in
  a ``std::set``), and a definition's own dependencies follow right after it.

A field type is the first word of a line (an array suffix such as ``[]`` or
``[<=3]`` stripped); the primitive types (``bool``, ``byte``, ``char``,
``float32/64``, ``[u]int8..64``, ``string``) have no definition. Bounded
strings (``string<=5``) and ``wstring`` do not match rosbag2's pattern either,
so they add no dependency here (neither has a ``.msg``).

``topic_type_hash(type)`` returns the RIHS01 type hash rosbag2 puts in a
channel's ``topic_type_hash`` metadata (from the ``.json`` type description
installed beside the ``.msg``), or ``''`` when there is none.

No ROS graph is needed: only ``ament_index_python`` and the installed files.
"""

import functools
import json
import os
import sys
import re

from ament_index_python.packages import get_package_share_directory
from ament_index_python.packages import PackageNotFoundError

#: The line rosbag2 puts before each dependency's definition (80 '=').
DELIMITER = '=' * 80

#: Types without a definition of their own (rosbag2's PRIMITIVE_TYPES).
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))

# rosbag2's MSG_FIELD_TYPE_REGEX: the first word of a line, an array suffix skipped.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')

#: Recursion bound, as rosbag2's (a definition cycle is an error, not a hang).
MAX_DEPTH = 50


class DefinitionNotFoundError(LookupError):
    """No installed .msg file defines a type (or its package is not installed)."""


def split_type_name(type_name):
    """
    Split ``pkg/msg/Type`` or ``pkg/Type`` into (package, interface kind, type).

    Raises ValueError for a name that is neither.
    """
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise ValueError(f'not a ROS message type name: {type_name!r} '
                         "(expected 'pkg/msg/Type' or 'pkg/Type')")
    package, kind, name = match.groups()
    return package, kind or 'msg', name


def full_type_name(type_name):
    """Return the ``pkg/msg/Type`` form of ``pkg/Type`` or ``pkg/msg/Type``."""
    package, kind, name = split_type_name(type_name)
    return f'{package}/{kind}/{name}'


def _interface_file(type_name, extension):
    package, kind, name = split_type_name(type_name)
    try:
        share = get_package_share_directory(package)
    except (PackageNotFoundError, ValueError, LookupError, OSError) as error:
        # Without a sourced ROS (AMENT_PREFIX_PATH unset), the ROS wheels of this
        # Python's environment keep their interfaces in sys.prefix/share/<pkg>.
        share = os.path.join(sys.prefix, 'share', package)
        if not os.path.isdir(share):
            raise DefinitionNotFoundError(
                f'{type_name}: package {package!r} not found in the ament index '
                f'(AMENT_PREFIX_PATH) nor in {share}: {error}') from None
    return os.path.join(share, kind, name + extension)


@functools.lru_cache(maxsize=None)
def msg_text(type_name):
    """Return the installed ``.msg`` text of a type, exactly as the file holds it."""
    path = _interface_file(type_name, '.msg')
    try:
        with open(path, encoding='utf-8', newline='') as file:
            return file.read()
    except OSError as error:
        raise DefinitionNotFoundError(
            f'{type_name}: no message definition at {path}: {error.strerror}') from None


def dependencies(text, package):
    """
    Return the sorted non-primitive field types of one ``.msg`` text.

    Names without a package are completed with ``package`` (the one the text
    belongs to), as rosbag2 does; the result keeps each name as written
    (``std_msgs/Header``, not ``std_msgs/msg/Header``).
    """
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name):
    """
    Return the complete ``ros2msg`` definition of a type, as rosbag2 writes it.

    ``type_name`` is ``pkg/msg/Type`` (as rosbag2 names schemas) or ``pkg/Type``.
    Raises DefinitionNotFoundError when the type or a dependency has no
    installed ``.msg``, ValueError for a malformed name or a cycle.
    """
    seen = set()

    def append(name, depth):
        if depth <= 0:
            raise ValueError(f'definition of {type_name} nests deeper than {MAX_DEPTH}')
        text = msg_text(name)
        parts = [text]
        for dependency in dependencies(text, split_type_name(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                parts.append(f'\n{DELIMITER}\nMSG: {dependency}\n')
                parts.append(append(dependency, depth - 1))
        return ''.join(parts)

    return append(type_name, MAX_DEPTH)


def split_definition(text):
    """
    Split a ``ros2msg`` schema text into [(type name, its own text), ...].

    The root comes first with the name ``''``. The inverse of
    message_definition (joining the parts back gives the text).
    """
    pieces = text.split(f'\n{DELIMITER}\nMSG: ')
    result = [('', pieces[0])]
    for piece in pieces[1:]:
        name, _, body = piece.partition('\n')
        result.append((name, body))
    return result


@functools.lru_cache(maxsize=None)
def topic_type_hash(type_name):
    """
    Return the RIHS01 hash of a type from its installed ``.json``, or ``''``.

    rosbag2 (Jazzy and later) records it as channel metadata ``topic_type_hash``.
    """
    try:
        path = _interface_file(type_name, '.json')
        with open(path, encoding='utf-8') as file:
            description = json.load(file)
    except (DefinitionNotFoundError, OSError, ValueError):
        return ''
    wanted = full_type_name(type_name)
    for entry in description.get('type_hashes', ()):
        if entry.get('type_name') == wanted:
            return entry.get('hash_string', '')
    return ''


#: Sizes of the primitive types in CDR, bytes.
PRIMITIVE_SIZES = {
    'bool': 1, 'byte': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2, 'uint16': 2,
    'int32': 4, 'uint32': 4, 'float32': 4, 'int64': 8, 'uint64': 8, 'float64': 8}

_FIELD_LINE = re.compile(
    r'^([a-zA-Z0-9_/]+)(?:<=\d+)?(?:\[(<=)?(\d*)\])?$')


def fields(type_name):
    """
    Return the fields of a type's ``.msg``: [(base type, count), ...] in order.

    ``base type`` is a primitive name, ``'string'``, ``'wstring'`` or a full
    ``pkg/msg/Type``; ``count`` is None for a single value, an int for a fixed
    array ``T[N]`` and ``-1`` for a sequence (``T[]``, ``T[<=N]``). Constants are
    left out; bounds on strings are dropped (they do not change the encoding).
    """
    package = split_type_name(type_name)[0]
    result = []
    for line in msg_text(type_name).splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        type_token, _, rest = line.partition(' ')
        rest = rest.strip()
        name = rest.split(None, 1)[0] if rest else ''
        if not name or '=' in name or rest[len(name):].lstrip().startswith('='):
            continue                      # a constant (NAME=VALUE), or not a field
        match = _FIELD_LINE.match(type_token)
        if match is None:
            raise ValueError(f'{type_name}: cannot parse field type {type_token!r}')
        base, bounded, size = match.groups()
        if base in PRIMITIVE_SIZES or base in ('string', 'wstring'):
            pass
        elif '/' in base:
            base = full_type_name(base)
        else:
            base = f'{package}/msg/{base}'
        if '[' not in type_token:
            count = None
        elif bounded or size == '':
            count = -1
        else:
            count = int(size)
        result.append((base, count))
    return result
