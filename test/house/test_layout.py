"""
The package's layout holds: each subpackage imports only what docs/layout.md allows.

Two checks, one by reading and one by running: every import statement of every
module (top level or inside a function) is read from the source and its target
judged against the table below; and the pure parts are imported in a fresh
interpreter, which must end without rclpy, rerun, mcap or yaml in sys.modules.
"""

import ast
import json
from pathlib import Path
import subprocess
import sys

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / 'drivetrain_sim'

#: The subpackages each subpackage may import (docs/layout.md).
ALLOWED = {
    'core': set(),
    'sizing': {'core'},
    'files': {'core'},
    'viz': {'core', 'sizing', 'files'},
    'ros': {'core', 'files', 'viz'},
    'sweep': {'core', 'sizing', 'files', 'ros'},
    'cli': {'core', 'sizing', 'files', 'viz', 'ros', 'sweep'},
}
ROS = {'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'sensor_msgs',
       'diagnostic_msgs', 'rosgraph_msgs', 'std_srvs', 'launch', 'launch_ros'}
#: Third-party top-level modules each subpackage must not import.
FORBIDDEN = {
    'core': ROS | {'rerun', 'mcap', 'yaml', 'matplotlib', 'rosbags', 'dask', 'distributed',
                   'pyarrow'},
    'sizing': ROS | {'rerun', 'mcap', 'yaml', 'matplotlib', 'rosbags'},
    'files': ROS | {'rerun', 'matplotlib'},
    'viz': ROS,
    'ros': set(),
    'sweep': {'rerun', 'matplotlib'},
    'cli': set(),
}


def _modules():
    return sorted(p for p in PACKAGE.rglob('*.py') if p.parent != PACKAGE)


def _package(path):
    """Return the module's package inside drivetrain_sim, e.g. ('core', 'elements')."""
    try:
        return path.relative_to(PACKAGE).parent.parts
    except ValueError:                                 # a module outside the package
        return (path.parent.name,)


def _top(path):
    """Return the subpackage a module belongs to (a nested package belongs to its top one)."""
    try:
        return path.relative_to(PACKAGE).parts[0]
    except ValueError:                                 # a module outside the package
        return path.parent.name


def _imports(path):
    """Return (subpackages, third-party top-level names) a module imports."""
    sub = _top(path)
    package = _package(path)
    internal, external = set(), set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - node.level + 1]
            target = base + tuple(node.module.split('.') if node.module else ())
            internal.add(target[0] if target else '')
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [node.module] if isinstance(node, ast.ImportFrom) else \
                [a.name for a in node.names]
            for name in names:
                parts = name.split('.')
                if parts[0] == 'drivetrain_sim':
                    internal.add(parts[1] if len(parts) > 1 else '')
                else:
                    external.add(parts[0])
    return internal - {sub, ''}, external


def test_every_module_lives_in_a_declared_subpackage():
    """The package's top level holds only __init__; every folder is in the table."""
    top = sorted(p.name for p in PACKAGE.glob('*.py'))
    assert top == ['__init__.py'], top
    folders = {_top(p) for p in _modules()}
    assert folders == set(ALLOWED), folders ^ set(ALLOWED)


@pytest.mark.parametrize('path', _modules(), ids=lambda p: f'{p.parent.name}/{p.name}')
def test_imports_follow_the_declared_direction(path):
    """A module imports only the subpackages and third-party packages its folder allows."""
    internal, external = _imports(path)
    sub = _top(path)
    assert internal <= ALLOWED[sub], f'{sub}/{path.name} imports {internal - ALLOWED[sub]}'
    assert not external & FORBIDDEN[sub], f'{sub}/{path.name} imports ' \
        f'{external & FORBIDDEN[sub]}'


def test_the_direction_check_sees_a_wrong_import(tmp_path):
    """The reader above would catch core importing ros, directly or from a function."""
    bad = tmp_path / 'core' / 'bad.py'
    bad.parent.mkdir()
    bad.write_text('def f():\n    from ..ros import node\n    import rclpy\n')
    internal, external = _imports(bad)
    assert internal == {'ros'} and 'rclpy' in external


@pytest.mark.parametrize('sub', sorted(ALLOWED))
def test_each_subpackage_lists_its_public_modules(sub):
    """__all__ of a subpackage names exactly its modules without a leading underscore."""
    namespace = {}
    exec(compile((PACKAGE / sub / '__init__.py').read_text(encoding='utf-8'), sub, 'exec'),
         namespace)
    public = sorted([p.stem for p in (PACKAGE / sub).glob('*.py') if not p.stem.startswith('_')]
                    + [p.parent.name for p in (PACKAGE / sub).glob('*/__init__.py')])
    assert sorted(namespace['__all__']) == public


def test_the_pure_parts_load_without_ros_rerun_mcap_or_yaml():
    """Importing every module of core and sizing in a fresh interpreter loads none of them."""
    names = ['.'.join(('drivetrain_sim',) + p.relative_to(PACKAGE).parent.parts + (p.stem,))
             for p in _modules() if _top(p) in ('core', 'sizing') and p.stem != '__init__']
    code = ('import importlib, json, sys\n'
            f'for name in {names!r}:\n'
            '    importlib.import_module(name)\n'
            'print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout))
    assert 'numpy' in loaded and 'drivetrain_sim' in loaded       # it did import them
    assert not loaded & (ROS | {'rerun', 'mcap', 'yaml', 'matplotlib'}), loaded & (
        ROS | {'rerun', 'mcap', 'yaml', 'matplotlib'})
