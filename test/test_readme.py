"""The README documents what the code declares (names are part of the product)."""

from pathlib import Path

from drivetrain_sim import parameters as P

README = (Path(__file__).resolve().parent.parent / 'README.md').read_text(encoding='utf-8')


def test_every_parameter_is_in_the_readme_table():
    """Each declared parameter has a row of the README's parameter table."""
    missing = [name for name in P.SPECS if f'| `{name}` |' not in README]
    assert not missing


def test_every_topic_and_service_is_in_the_readme():
    """The interface names of design.md §4 appear in the README's interface table."""
    for name in ('engine/torque', 'engine/throttle', 'drivetrain/joint_states',
                 'drivetrain/shaft_torque', 'drivetrain/absorber_torque',
                 'drivetrain/absorber_state', 'drivetrain/vehicle_speed', '/diagnostics',
                 '/clock', 'drivetrain/reset'):
        assert f'`{name}`' in README, name
