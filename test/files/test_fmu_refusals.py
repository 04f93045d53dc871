"""
`drivetrain-sim fmu` refuses the elements its FMU does not carry, in one line.

The FMU steps the chain of advance_chain (advance_pendulum_chain's with
pendulum absorbers): a clutch, backlash and a gearbox (hybrid.py's switching
elements) are not in the step matrices it bakes in, with or without a
pendulum beside them. A build of them must stop with one line naming them and
what is allowed, before anything is written, never with a traceback or an FMU
that runs without them; a pendulum absorber alone is built.
"""

import json
import os
import shutil
import subprocess
import sys

import pytest

from drivetrain_sim.core.errors import UserError
from drivetrain_sim.files import description as D
from drivetrain_sim.files import fmu as F
from drivetrain_sim.files.config import read_config

from testkit import CONFIG_DIR

LAUNCH = CONFIG_DIR / 'drivetrain_rwd_launch.yaml'
PENDULUM = CONFIG_DIR / 'drivetrain_rwd_pendulum.yaml'
ALLOWED = ('allowed: inertias, spring_damper couplings without lash, gears, spring and '
           'pendulum absorbers and engine orders')

# A two-inertia chain and the one coupling or absorber under test, as the YAML says it.
BASE = """
inertias:
  - {name: engine, inertia: 0.2}
  - {name: hub, inertia: 0.05}
  - {name: vehicle, inertia: 100.0}
couplings:
  - {name: shaft, between: [engine, hub], stiffness: 5000.0, damping: 1.0%s}
  - %s
absorbers: [%s]
excitation:
  orders: [{order: 2.0, amplitude: 10.0}]
engine: engine
load: vehicle
"""
LINEAR_LAST = '{name: tyre, between: [hub, vehicle], stiffness: 20000.0, damping: 10.0}'
PENDULUM_ABSORBER = ('{name: cpa, kind: pendulum_absorber, on: hub, order: 2.0, mass: 0.5, '
                     'length: 0.02, damping: 0.002, travel: 0.8}')
CASES = {
    'a clutch': ('', '{name: clutch, kind: clutch, between: [hub, vehicle], capacity: 200.0, '
                 'peak: 1.2, engagement: 1.0}', '', 'clutch'),
    'backlash': (', lash: 0.003', LINEAR_LAST, '', 'shaft'),
    'a gearbox': ('', '{name: box, kind: gearbox, between: [hub, vehicle], ratios: [3.0, 1.0], '
                  'gear: 1}', '', 'box'),
}


def described(tmp_path, lash, last, absorber):
    path = tmp_path / 'chain.yaml'
    path.write_text(BASE % (lash, last, absorber))
    return path


@pytest.mark.parametrize('kind', sorted(CASES))
def test_each_nonlinear_element_is_refused_by_name(tmp_path, kind):
    lash, last, absorber, name = CASES[kind]
    config = read_config(None, [f'model.file={described(tmp_path, lash, last, absorber)}'])
    with pytest.raises(UserError) as refused:
        F.model_of(config.values, config.description)
    message = str(refused.value)
    assert message.startswith(f'{name} ({kind}): an FMU does not carry')
    assert ALLOWED in message and '\n' not in message


@pytest.mark.parametrize('kind', sorted(CASES))
def test_each_nonlinear_element_beside_a_pendulum_absorber_is_refused_by_it_alone(tmp_path,
                                                                                  kind):
    # hybrid.py steps such a pendulum between the switches: the FMU has neither.
    lash, last, _, name = CASES[kind]
    path = described(tmp_path, lash, last, PENDULUM_ABSORBER)
    config = read_config(None, [f'model.file={path}'])
    with pytest.raises(UserError) as refused:
        F.model_of(config.values, config.description)
    message = str(refused.value)
    assert message.startswith(f'{name} ({kind}): an FMU does not carry a clutch, backlash or '
                              'a gearbox; ')
    assert 'cpa' not in message and '\n' not in message


@pytest.mark.parametrize('absorber', ['', PENDULUM_ABSORBER])
def test_the_same_chain_without_them_is_taken(tmp_path, absorber):
    # The control: the refusal is about the element, not about the chain around it;
    # a pendulum absorber alone is carried (advance_pendulum_chain).
    config = read_config(None, [f"model.file={described(tmp_path, '', LINEAR_LAST, absorber)}"])
    model = F.model_of(config.values, config.description)
    assert model.kind == 'chain' and model.names[:3] == ('engine', 'hub', 'vehicle')
    assert model.pendulum_names == (('cpa',) if absorber else ())


def test_the_shipped_cars_have_the_elements_these_tests_build_them_for():
    launch = {e.piecewise() for e in D.load(LAUNCH).elements} - {None}
    assert launch == {'clutch', 'gearbox', 'lash'}
    assert any(e.KIND == 'pendulum_absorber' for e in D.load(PENDULUM).absorbers)


def _fmu_command(out, config):
    return subprocess.run(
        [sys.executable, '-m', 'drivetrain_sim.cli', 'fmu', '--out', str(out), '--json',
         '--set', f'model.file={config}'],
        capture_output=True, text=True, timeout=120)


def test_the_command_refuses_the_shipped_launch_car_in_one_line(tmp_path):
    out = tmp_path / 'car.fmu'
    done = _fmu_command(out, LAUNCH)
    assert done.returncode == 2, done.stderr
    assert done.stdout == ''
    lines = done.stderr.splitlines()
    assert lines == ['drivetrain-sim fmu: clutch (a clutch), gearbox (a gearbox), propshaft '
                     '(backlash) and 2 more: an FMU does not carry a clutch, backlash or a '
                     f'gearbox; {ALLOWED} (docs/fmu.md)'], done.stderr
    assert not out.exists() and not (tmp_path / 'car.fmu.part').exists()


@pytest.mark.skipif(shutil.which(os.environ.get('CC') or 'cc') is None
                    and shutil.which('gcc') is None, reason='no C compiler')
def test_the_command_builds_the_shipped_pendulum_car(tmp_path):
    pytest.importorskip('fmpy')
    out = tmp_path / 'car.fmu'
    done = _fmu_command(out, PENDULUM)
    assert done.returncode == 0, done.stderr
    built = json.loads(done.stdout)
    assert built['model'] == 'chain' and out.exists()
    assert 'pendulum.damping' in built['tunable']
