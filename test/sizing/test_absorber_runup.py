"""
The side-by-side run-up (sizing.absorber_runup) and its `tune --runup` report.

The RWD car at full throttle through 1000..7000 rpm, engine order 2 alone:
the order's amplitude in the input shaft by order tracking. The pendulum
(1 kg, order 2) takes the order-2 resonance near 3600 rpm down to less
than a fifth of the bare car's (measured 1.19 against 7.06 N·m), the
spring absorber of the same inertia tuned to it to about half (3.43 N·m);
above the resonance the pendulum keeps it down (ten times less at 5000
rpm) where the spring absorber, tuned to one frequency, does not.
"""

import numpy as np
import pytest

from drivetrain_sim.files import description
from drivetrain_sim.sizing.absorber_runup import compare_runup


@pytest.fixture(scope='module')
def comparison():
    d = description.load('config/drivetrain_rwd_pendulum.yaml')
    return compare_runup(d, 2.0, (1000.0, 6000.0), spring='input_shaft', seconds=30.0)


def test_the_pendulum_follows_the_order_where_the_spring_absorber_cannot(comparison):
    peaks = comparison.peaks
    assert peaks['pendulum absorber'] < 0.2 * peaks['no absorber']
    assert peaks['spring absorber'] < 0.6 * peaks['no absorber']
    assert peaks['pendulum absorber'] < peaks['spring absorber']
    at = int(np.argmin(np.abs(comparison.rpm - 5000.0)))
    a = {v: x[at] for v, x in comparison.amplitudes.items()}
    assert a['pendulum absorber'] < 0.1 * a['no absorber']
    assert a['spring absorber'] > 0.5 * a['no absorber']
    assert comparison.swing_max < comparison.pendulum.travel
    assert min(comparison.end_rpm.values()) > 6500.0


def test_the_comparison_is_a_report_and_json(comparison):
    from drivetrain_sim.cli.tune import runup_text
    j = comparison.as_json()
    assert set(j['amplitude_nm']) == {'no absorber', 'spring absorber', 'pendulum absorber'}
    text = '\n'.join(runup_text(j))
    assert 'pendulum absorber' in text and 'tuned to' in text
