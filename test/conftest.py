"""
Session-wide test environment, set before any test module imports rclpy.

DDS must stay on loopback here, and a test run picks its own ROS domain
(from its process id; DRIVETRAIN_SIM_TEST_DOMAIN overrides it), so it never
talks to a node a person runs on the Makefile's domain; under pytest-xdist
(`make test` runs a worker a core, plus one) each worker has a domain of its own, so the
nodes of one never meet, or clash by name with, the other's. Plots never
open a window.
"""

import os
from pathlib import Path
import signal
import sys

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)


def _test_domain():
    """
    Return this process's ROS domain: the run's, plus the xdist worker's index.

    1 to 89: the benchmarks a test runs in smoke mode take 90 to 99 of their own.
    """
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')      # 'gw0', 'gw1', ... or unset
    if worker:
        # The workers are children of the run's controller: its pid is the run's.
        run, index = os.getppid(), int(worker[2:])
    else:
        run, index = os.getpid(), 0
    first = int(os.environ.get('DRIVETRAIN_SIM_TEST_DOMAIN', 1 + run % 89))
    return str(1 + (first - 1 + index) % 89)


os.environ['ROS_DOMAIN_ID'] = _test_domain()
os.environ['MPLBACKEND'] = 'Agg'
# A suite started with SIGINT ignored (a background job of a script, nohup) hands that on
# to every process it starts, and the Ctrl-C tests would send a Ctrl-C nobody hears: an
# ignored signal survives exec, a handled one starts as the default in the child.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
# Without a sourced ROS, the venv holding the ROS wheels is the ament prefix.
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

# The folders mirror the package; the helpers shared across them are modules on the path
# by name (test/helpers/testkit.py, test/helpers/rerun_kit.py, test/ros/ros_harness.py):
# a test module never imports another.
sys.path[:0] = sorted(str(p) for p in Path(__file__).parent.iterdir()
                      if p.is_dir() and not p.name.startswith(('.', '_')))

# Tests run the same single-threaded BLAS the node and the CLI run.
from drivetrain_sim import single_threaded_blas  # noqa: E402
import pytest  # noqa: E402

single_threaded_blas()

# Hypothesis draws the same examples on every run (seeded from each test), so a failure
# in CI is replayed by running the suite again, and prints the blob that reproduces it.
# DRIVETRAIN_SIM_HYPOTHESIS=explore draws fresh examples (and keeps failures in .hypothesis/).
try:
    from hypothesis import settings as _hypothesis_settings
except ImportError:          # the pure tests run without it too
    _hypothesis_settings = None
if _hypothesis_settings is not None:
    _hypothesis_settings.register_profile('repeatable', derandomize=True, print_blob=True,
                                          database=None)
    _hypothesis_settings.register_profile('explore', print_blob=True)
    _hypothesis_settings.load_profile(
        'explore' if os.environ.get('DRIVETRAIN_SIM_HYPOTHESIS') == 'explore' else 'repeatable')


def pytest_collection_modifyitems(config, items):
    """Mark the tests that need rclpy over DDS: test/ros/ and any using the ros fixture."""
    for item in items:
        if 'ros' in item.path.parent.parts[-1:] or 'ros' in getattr(item, 'fixturenames', ()):
            item.add_marker(pytest.mark.ros)


@pytest.fixture(scope='module')
def ros():
    """Initialise rclpy for a module of tests that talk over DDS (usefixtures('ros'))."""
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()
