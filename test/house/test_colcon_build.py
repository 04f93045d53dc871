"""
Build the package with colcon, as a ROS 2 user would, and check what it installs.

The sources are copied into a throw-away workspace under pytest's tmp_path and
colcon runs there, so no build/, install/ or log/ ever appears in the checkout.
The colcon used is the one beside the interpreter running the tests (the venv's).
The command is the README's: drivetrain_sim and its interface packages (interfaces/,
which colcon does not crawl into by itself: it stops at the first package.xml, the
checkout's root). simulation_interfaces is left out (--packages-ignore), as the README
says to where one is installed already: the venv has it (make venv built it), as an apt
ROS install would.
"""

import ast
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
PACKAGE = 'drivetrain_sim'
COLCON = Path(sys.executable).parent / 'colcon'
# Generated or local trees that are no part of the package sources.
NOT_SOURCES = shutil.ignore_patterns(
    '.git', '.venv', 'build', 'install', 'log', 'runs', '__pycache__', '*.egg-info',
    '.pytest_cache', '.hypothesis', '*.so')
TIMEOUT_S = 120


def _run(cmd, cwd, env):
    return subprocess.run(
        cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, timeout=TIMEOUT_S, check=False)


@pytest.fixture(scope='module')
def colcon_workspace(tmp_path_factory):
    """Copy the package into <tmp>/src, colcon-build it there, return the workspace."""
    if not COLCON.exists():
        pytest.fail(f'colcon not found beside {sys.executable}: install requirements.txt')
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(REPO_ROOT, ws / 'src' / PACKAGE, ignore=NOT_SOURCES)
    env = dict(os.environ)
    # No user defaults (~/.colcon), no log anywhere but in the workspace.
    env['COLCON_HOME'] = str(ws / 'colcon_home')
    env['COLCON_LOG_PATH'] = str(ws / 'log')
    cmd = [
        str(COLCON), '--log-base', str(ws / 'log'), 'build',
        # The README's command: needs colcon-package-selection (requirements.txt).
        '--base-paths', str(ws / 'src' / PACKAGE), str(ws / 'src' / PACKAGE / 'interfaces'),
        '--packages-up-to', PACKAGE, '--packages-ignore', 'simulation_interfaces',
        '--build-base', str(ws / 'build'),
        '--install-base', str(ws / 'install'),
        '--event-handlers', 'console_direct+',
        # The venv's Python (and its numpy) for the rosidl generators, not a system one;
        # C and Python code only (the README's option): rclpy needs no more.
        '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF',
        '-DPYTHON_ONLY=ON',
    ]
    result = _run(cmd, cwd=ws, env=env)
    assert result.returncode == 0, f'colcon build failed:\n{result.stdout}'
    return ws


def test_scripts_installed_where_ros2_run_looks(colcon_workspace):
    lib_dir = colcon_workspace / 'install' / PACKAGE / 'lib' / PACKAGE
    for script in ('drivetrain_node', 'drivetrain-sim'):
        path = lib_dir / script
        assert path.is_file(), f'{path} missing; installed: {sorted(os.listdir(lib_dir))}'
        assert os.access(path, os.X_OK), f'{path} is not executable'


def test_share_directory_found_after_sourcing(colcon_workspace):
    setup_bash = colcon_workspace / 'install' / 'setup.bash'
    probe = (
        'from pathlib import Path; '
        'from ament_index_python.packages import get_package_share_directory; '
        f"share = Path(get_package_share_directory('{PACKAGE}')); "
        "print(share); "
        "print((share / 'config' / 'gaz_paper.yaml').is_file())"
    )
    script = f'source "{setup_bash}" && "{sys.executable}" -c "{probe}"'
    result = _run(['bash', '-c', script], cwd=colcon_workspace, env=dict(os.environ))
    assert result.returncode == 0, result.stdout
    share, found = result.stdout.strip().splitlines()[-2:]
    expected = colcon_workspace / 'install' / PACKAGE / 'share' / PACKAGE
    assert Path(share).resolve() == expected.resolve()
    assert found == 'True', f'config/gaz_paper.yaml not under {share}'


def test_the_compiled_kernel_is_built_and_used_from_the_install(colcon_workspace):
    """Colcon builds _kernel.c: the installed package imports it, and the node path uses it."""
    setup_bash = colcon_workspace / 'install' / 'setup.bash'
    probe = ('import drivetrain_sim, drivetrain_sim.core.kernel as k; '
             'from drivetrain_sim.core.runtime import Runtime; '
             'print(drivetrain_sim.__file__); print(k.available(), Runtime().sim.compiled)')
    script = f'source "{setup_bash}" && "{sys.executable}" -c "{probe}"'
    result = _run(['bash', '-c', script], cwd=colcon_workspace, env=dict(os.environ))
    assert result.returncode == 0, result.stdout
    where, used = result.stdout.strip().splitlines()[-2:]
    assert Path(where).resolve().is_relative_to((colcon_workspace / 'install').resolve()), where
    assert used == 'True True', result.stdout


def test_launch_file_installed_and_parses(colcon_workspace):
    """The launch file is installed where `ros2 launch drivetrain_sim` looks, and parses."""
    path = colcon_workspace / 'install' / PACKAGE / 'share' / PACKAGE / 'launch' / \
        'drivetrain.launch.py'
    assert path.is_file(), f'{path} missing'
    tree = ast.parse(path.read_text(encoding='utf-8'))
    functions = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert 'generate_launch_description' in functions
    calls = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name)}
    assert {'Node', 'DeclareLaunchArgument', 'LaunchDescription'} <= calls
    declared = {n.args[0].value for n in ast.walk(tree) if isinstance(n, ast.Call)
                and isinstance(n.func, ast.Name) and n.func.id == 'DeclareLaunchArgument'}
    assert declared == {'namespace', 'node_name', 'params_file', 'use_sim_time', 'log_level'}
    try:
        # Not in the PyPI wheels, only on a ROS installation (this checkout's launch/
        # folder is no package: it imports as an empty namespace).
        from launch import LaunchDescription  # noqa: F401
        import launch_ros  # noqa: F401
    except ImportError:
        return
    import importlib.util
    spec = importlib.util.spec_from_file_location('drivetrain_launch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.generate_launch_description().entities


def test_interface_package_built_and_found_after_sourcing(colcon_workspace):
    """drivetrain_sim_interfaces is built by the same command and imports from the install."""
    setup_bash = colcon_workspace / 'install' / 'setup.bash'
    probe = ('import drivetrain_sim_interfaces.msg as m; '
             'from ament_index_python.packages import get_package_share_directory as s; '
             "print(m.__file__); print(s('drivetrain_sim_interfaces')); "
             'print(m.DrivetrainState().inertia_names)')
    script = f'source "{setup_bash}" && "{sys.executable}" -c "{probe}"'
    result = _run(['bash', '-c', script], cwd=colcon_workspace, env=dict(os.environ))
    assert result.returncode == 0, result.stdout
    module, share, names = result.stdout.strip().splitlines()[-3:]
    install = (colcon_workspace / 'install').resolve()
    assert Path(module).resolve().is_relative_to(install), module
    assert Path(share).resolve() == install / 'drivetrain_sim_interfaces' / 'share' / \
        'drivetrain_sim_interfaces'
    assert names == '[]'
