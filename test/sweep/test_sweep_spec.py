"""
Sweep specs: which designs an axis, a grid and a sample give; what is refused; metrics.

The designs are held to independent constructions (numpy's linspace and
geomspace, the strata of a Latin hypercube, a seed's reproducibility); the
refusals to the one line they must say. In process: no run is computed.
"""

import numpy as np
import pytest

from drivetrain_sim.sweep import metrics as sweep_metrics
from drivetrain_sim.sweep.spec import parse, SpecError


def designs(axes, **more):
    """Return the designs of a spec with these axes and one drive."""
    return parse(dict(axes=axes, drives=['drive.yaml'], **more)).designs


def test_grid_axes_make_the_full_factorial_first_axis_slowest():
    """Two grids (one logarithmic) and a list: every combination once, in order."""
    got = designs({'absorber.stiffness': {'grid': [100.0, 400.0], 'count': 3, 'scale': 'log'},
                   'absorber.damping': [0.1, 0.2],
                   'absorber.inertia': {'grid': [0.004, 0.006], 'count': 2}})
    stiff = np.geomspace(100.0, 400.0, 3)
    expected = [(c, d, j) for c in stiff for d in (0.1, 0.2) for j in (0.004, 0.006)]
    assert len(got) == 12
    for design, (c, d, j) in zip(got, expected):
        assert design['absorber.stiffness'] == pytest.approx(c, rel=1e-15)
        assert (design['absorber.damping'], design['absorber.inertia']) == (d, j)
    # The ends of a grid are the numbers written, whatever the scale's rounding.
    assert got[0]['absorber.stiffness'] == 100.0 and got[-1]['absorber.stiffness'] == 400.0


def test_a_latin_hypercube_puts_one_point_in_every_stratum_of_every_axis():
    """Count points: each axis's range cut in count equal strata holds one point each."""
    got = designs({'absorber.damping': {'sample': [0.0, 1.0]},
                   'absorber.inertia': {'sample': [0.002, 0.008]}},
                  sample={'method': 'latin_hypercube', 'count': 10, 'seed': 7})
    for name, (low, high) in (('absorber.damping', (0.0, 1.0)),
                              ('absorber.inertia', (0.002, 0.008))):
        strata = np.floor((np.array([d[name] for d in got]) - low) / (high - low) * 10)
        assert sorted(strata.astype(int)) == list(range(10))


def test_a_sample_is_the_same_for_a_seed_and_another_for_another_seed():
    """Sobol, scrambled by the seed: reproducible, and within the range."""
    axes = {'absorber.stiffness': {'sample': [150.0, 250.0]}}
    a = designs(axes, sample={'method': 'sobol', 'count': 8, 'seed': 1})
    b = designs(axes, sample={'method': 'sobol', 'count': 8, 'seed': 1})
    c = designs(axes, sample={'method': 'sobol', 'count': 8, 'seed': 2})
    assert a == b and a != c
    values = [d['absorber.stiffness'] for d in a]
    assert all(150.0 <= v <= 250.0 for v in values) and len(set(values)) == 8


def test_a_value_listed_twice_is_one_design():
    """Duplicates would be rows of the same numbers counted twice."""
    got = designs({'absorber.stiffness': [150.0, 200.0, 150.0]})
    assert [d['absorber.stiffness'] for d in got] == [150.0, 200.0]


@pytest.mark.parametrize('spec, message', [
    ({'axes': {'absorber.inertai': [0.005]}}, "closest: 'absorber.inertia'"),
    ({'axes': {'shaft.damping': [-1.0]}}, 'shaft.damping = -1.0 N·m·s/rad is not allowed'),
    ({'axes': {'absorber.stiffness': {'grid': [0.0, 100.0], 'count': 3}}},
     'absorber.stiffness = 0.0 N·m/rad is not allowed'),
    ({'axes': {'absorber.damping': {'sample': [0.0, 0.1]}}}, 'sampled axes need sample'),
    ({'axes': {'absorber.damping': [0.1]}, 'sample': {'count': 4}}, 'no axis is {sample'),
    ({'axes': {'absorber.damping': {'sample': [0.0, 0.1]}}, 'sample': {'count': 0}},
     'the axis is empty'),
    ({'axes': {'absorber.damping': {'grid': [0.2, 0.1], 'count': 2}}}, 'low must be < high'),
    ({'axes': {'absorber.damping': [0.1]}, 'metrics': ['peak_torque']},
     "unknown metric 'peak_torque'"),
    ({'axes': {}}, 'give at least one parameter axis'),
    ({'axes': {'engine.full_load.torques': [[1.0, 2.0]]}}, 'a list parameter cannot be'),
    ({'axes': {'absorber.damping': [0.1]}, 'drive': ['x.yaml']}, "closest: 'drives'"),
])
def test_a_bad_spec_says_what_is_wrong_in_one_line(spec, message):
    """Each refusal names the fault and what is allowed."""
    spec.setdefault('drives', ['drive.yaml'])
    with pytest.raises(SpecError) as refused:
        parse(spec, source='s.yaml')
    assert message in str(refused.value) and '\n' not in str(refused.value)


def test_a_glob_that_matches_nothing_is_refused_a_missing_literal_file_is_not(tmp_path):
    """A literal path stays (its rows record the error); an empty glob is a spec error."""
    (tmp_path / 'a.yaml').write_text('')
    spec = parse({'axes': {'absorber.damping': [0.1]}, 'drives': ['*.yaml', 'gone.mcap']},
                 base_dir=str(tmp_path))
    assert spec.drives == (str(tmp_path / 'a.yaml'), str(tmp_path / 'gone.mcap'))
    with pytest.raises(SpecError, match="'recordings/\\*.mcap' matches no file"):
        parse({'axes': {'absorber.damping': [0.1]}, 'drives': ['recordings/*.mcap']},
              base_dir=str(tmp_path))


def test_a_registered_metric_is_measured_and_can_be_named_in_a_spec():
    """The registry is the extension point: a new name works at once."""
    @sweep_metrics.register('shaft_torque_min_test', 'N·m', 'least shaft torque')
    def least(series, summary):
        return float(np.min(series.shaft_torque))
    try:
        spec = parse({'axes': {'absorber.damping': [0.1]}, 'drives': ['d.yaml'],
                      'metrics': ['shaft_torque_min_test']})
        t = np.linspace(0.0, 1.0, 1001)
        series = sweep_metrics.DriveSeries(t, 100.0 + 10.0 * np.sin(40 * t), 0 * t, 0 * t)
        got = sweep_metrics.measure(series, spec.metrics)
        assert got['shaft_torque_min_test'] == pytest.approx(90.0, abs=1e-3)
    finally:
        del sweep_metrics.METRICS['shaft_torque_min_test']


def test_the_example_spec_names_24_designs_over_its_two_drives():
    """config/sweep_example.yaml: 3 stiffnesses × 2 dampings × 4 sampled inertias; drives exist."""
    from pathlib import Path
    from drivetrain_sim.files.scenario import load as load_scenario
    from drivetrain_sim.sweep.spec import load
    config = Path(__file__).resolve().parents[2] / 'config'
    spec = load(config / 'sweep_example.yaml')
    assert len(spec.designs) == 24
    assert sorted({d['absorber.stiffness'] for d in spec.designs}) == [150.0, 200.0, 250.0]
    assert spec.drives == (str(config / 'scenario_runup_paper.yaml'),
                           str(config / 'scenario_tipin.yaml'))
    tipin = load_scenario(spec.drives[1])
    assert tipin.value_at(4.0) == 0.9 and tipin.value_at(8.0) == 0.2


def test_parameters_that_are_not_a_mapping_are_refused_in_one_line():
    """A list under parameters: is one SpecError (it was a traceback from flatten)."""
    with pytest.raises(SpecError, match='parameters: a mapping of parameter names'):
        parse({'parameters': [1, 2], 'axes': {'absorber.stiffness': [150.0, 250.0]},
               'drives': ['x.yaml']})
