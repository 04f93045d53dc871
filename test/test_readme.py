"""The README and docs/ document what the code declares (names are part of the product)."""

from pathlib import Path

from drivetrain_sim import parameters as P

REPO = Path(__file__).resolve().parent.parent
README = (REPO / 'README.md').read_text(encoding='utf-8')
INTERFACE = (REPO / 'docs' / 'interface.md').read_text(encoding='utf-8')


def test_every_parameter_is_in_the_parameter_table():
    """Each declared parameter has a row of the parameter table in docs/interface.md."""
    missing = [name for name in P.SPECS if f'| `{name}` |' not in INTERFACE]
    assert not missing


def test_every_topic_and_service_is_in_the_readme():
    """Every topic and service the node declares appears in the README's interface table."""
    for name in ('engine/torque', 'engine/throttle', 'drivetrain/joint_states',
                 'drivetrain/shaft_torque', 'drivetrain/absorber_torque',
                 'drivetrain/absorber_state', 'drivetrain/vehicle_speed', '/diagnostics',
                 '/clock', 'drivetrain/reset'):
        assert f'`{name}`' in README, name
