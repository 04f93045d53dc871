"""
The development environment that `make venv` builds, and the test-session settings.

The install checks apply to the editable install of this checkout (`make venv`);
elsewhere, e.g. under `colcon test`, they are skipped.
"""

from importlib import metadata
import json
import os
from pathlib import Path
import sys

from ament_index_python.packages import get_package_share_directory
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]


def _editable_install_of_this_checkout():
    try:
        dist = metadata.distribution('drivetrain_sim')
    except metadata.PackageNotFoundError:
        return False
    direct_url = json.loads(dist.read_text('direct_url.json') or '{}')
    return (direct_url.get('dir_info', {}).get('editable', False)
            and direct_url.get('url') == REPO_ROOT.as_uri())


editable_only = pytest.mark.skipif(
    not _editable_install_of_this_checkout(),
    reason='drivetrain_sim is not installed editable from this checkout (make venv)')


def test_dds_stays_on_loopback():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_STATIC_PEERS' not in os.environ
    assert 0 <= int(os.environ['ROS_DOMAIN_ID']) <= 232
    assert os.environ['MPLBACKEND'] == 'Agg'


@editable_only
def test_console_scripts_on_venv_bin():
    bin_dir = Path(sys.executable).parent
    for script in ('drivetrain-sim', 'drivetrain_node'):
        path = bin_dir / script
        assert path.is_file() and os.access(path, os.X_OK), f'{path} missing'


@editable_only
def test_share_directory_is_this_checkout():
    share = Path(get_package_share_directory('drivetrain_sim'))
    assert (share / 'package.xml').resolve() == REPO_ROOT / 'package.xml'
    assert (share / 'config').resolve() == REPO_ROOT / 'config'
