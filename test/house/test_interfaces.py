"""
The interface packages of interfaces/ are built into the venv, and hash as upstream's.

simulation_interfaces here is the part of the standard the node serves, written
for this repository; a client built against the upstream package must see the
same types. ROS 2 compares types by their RIHS01 hash (REP 2011: a SHA-256 of
the type description: field names, types, defaults and referenced types, not
comments or constants). UPSTREAM_HASHES were computed from the upstream
sources, ros-simulation/simulation_interfaces at its kilted branch (1.6.1,
commit c6459b7546ab9067ba1b034ffee142ecf0b97b73): its nine .msg/.srv/.action
files for these types, built with this CMakeLists.txt by rosidl's own
rosidl_generator_type_description 4.9.5 (the venv's), read from the JSON
files it writes. The built package's own JSON (share/simulation_interfaces/)
must give the same; test_simulation_services.py checks what the running node
advertises over DDS against the same table.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

from ament_index_python.packages import get_package_share_directory
from upstream_hashes import UPSTREAM_HASHES

REPO = Path(__file__).resolve().parents[2]


def _built_hashes(package):
    share = Path(get_package_share_directory(package))
    hashes = {}
    for path in share.glob('*/*.json'):
        for entry in json.loads(path.read_text())['type_hashes']:
            hashes[entry['type_name']] = entry['hash_string']
    return hashes


def test_simulation_interfaces_hash_as_upstream():
    built = _built_hashes('simulation_interfaces')
    ours = {name: value for name, value in built.items()
            if name.startswith('simulation_interfaces/')}
    assert ours == UPSTREAM_HASHES
    # Their dependencies are the venv's wheels: the same hashes in both builds.
    assert built['builtin_interfaces/msg/Time'] == \
        'RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197'


def test_the_types_import_with_their_defaults_and_constants():
    from simulation_interfaces.action import SimulateSteps
    from simulation_interfaces.msg import Result, SimulationState, SimulatorFeatures
    from simulation_interfaces.srv import StepSimulation
    assert StepSimulation.Request().steps == 1
    assert (SimulationState.STATE_STOPPED, SimulationState.STATE_PLAYING,
            SimulationState.STATE_PAUSED, SimulationState.STATE_QUITTING) == (0, 1, 2, 3)
    assert (Result.RESULT_FEATURE_UNSUPPORTED, Result.RESULT_OK, Result.RESULT_NOT_FOUND,
            Result.RESULT_INCORRECT_STATE, Result.RESULT_OPERATION_FAILED) == (0, 1, 2, 3, 4)
    assert (SimulatorFeatures.STEP_SIMULATION_SINGLE,
            SimulatorFeatures.STEP_SIMULATION_ACTION) == (31, 33)
    assert set(SimulateSteps.Feedback.get_fields_and_field_types()) == {
        'completed_steps', 'remaining_steps'}


def test_drivetrain_state_carries_any_number_of_inertias():
    from drivetrain_sim_interfaces.msg import DrivetrainState
    names = ['engine', 'gearbox', 'vehicle', 'absorber']
    msg = DrivetrainState(inertia_names=names, inertia_angles=[0.1] * 4,
                          inertia_speeds=[1.0] * 4)
    assert list(msg.inertia_names) == names and len(msg.inertia_speeds) == 4
    fields = DrivetrainState.get_fields_and_field_types()
    assert fields['header'] == 'std_msgs/Header'
    assert fields['inertia_angles'] == fields['coupling_torques'] == 'sequence<double>'


def test_installed_into_the_venv_prefix():
    for package in ('simulation_interfaces', 'drivetrain_sim_interfaces'):
        share = Path(get_package_share_directory(package))
        assert share.parent.parent == Path(sys.prefix), share


def test_no_wheel_export_names_a_missing_include_directory():
    """The mend of tools/build_interfaces.py holds (and running it again changes nothing)."""
    missing = []
    for path in Path(sys.prefix).glob('share/*/cmake/export_*__rosidl_generator_pyExport.cmake'):
        for line in path.read_text().splitlines():
            if 'INTERFACE_INCLUDE_DIRECTORIES' in line:
                entries = line.split('"')[1].split(';')
                missing += [(path.name, e) for e in entries if e and not os.path.isdir(e)]
    assert not missing
    done = subprocess.run([sys.executable, str(REPO / 'tools' / 'build_interfaces.py'),
                           '--mend-only'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'mended' not in done.stdout


def test_the_mend_points_the_build_machines_directories_here(tmp_path):
    import sysconfig

    import numpy
    cmake = tmp_path / 'share' / 'x_msgs' / 'cmake'
    cmake.mkdir(parents=True)
    export = cmake / 'export_x_msgs__rosidl_generator_pyExport.cmake'
    # As the wheels ship it (their build machine's paths), with one entry that exists.
    export.write_text(
        'set_target_properties(x_msgs::x_msgs__rosidl_generator_py PROPERTIES\n'
        '  INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;'
        '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include;'
        f'{tmp_path}"\n)\n')
    done = subprocess.run([sys.executable, str(REPO / 'tools' / 'build_interfaces.py'),
                           '--prefix', str(tmp_path), '--mend-only'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    entries = export.read_text().split('"')[1].split(';')
    assert entries == [sysconfig.get_paths()['include'], numpy.get_include(), str(tmp_path)]
