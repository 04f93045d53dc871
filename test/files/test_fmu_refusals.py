"""
`drivetrain-sim fmu` refuses the elements its FMU does not carry, in one line.

The FMU steps the linear chain of advance_chain alone: a clutch, backlash, a
gearbox (hybrid.py's switching elements) and a pendulum absorber (its swing a
state of its own) are not in the step matrices it bakes in. A build of them
must stop with one line naming them and what is allowed, before anything is
written, never with a traceback or an FMU that runs without them.
"""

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
ALLOWED = ('allowed: inertias, spring_damper couplings without lash, gears, spring absorbers '
           'and engine orders')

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
CASES = {
    'a clutch': ('', '{name: clutch, kind: clutch, between: [hub, vehicle], capacity: 200.0, '
                 'peak: 1.2, engagement: 1.0}', '', 'clutch'),
    'backlash': (', lash: 0.003', LINEAR_LAST, '', 'shaft'),
    'a gearbox': ('', '{name: box, kind: gearbox, between: [hub, vehicle], ratios: [3.0, 1.0], '
                  'gear: 1}', '', 'box'),
    'a pendulum absorber': ('', LINEAR_LAST, '{name: cpa, kind: pendulum_absorber, on: hub, '
                            'order: 2.0, mass: 0.5, length: 0.02, damping: 0.002, '
                            'travel: 0.8}', 'cpa'),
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


def test_the_same_chain_without_them_is_taken(tmp_path):
    # The control: the refusal is about the element, not about the chain around it.
    config = read_config(None, [f"model.file={described(tmp_path, '', LINEAR_LAST, '')}"])
    model = F.model_of(config.values, config.description)
    assert model.kind == 'chain' and model.names[:3] == ('engine', 'hub', 'vehicle')


def test_the_shipped_nonlinear_cars_are_described_with_what_the_fmu_refuses():
    launch = {e.piecewise() for e in D.load(LAUNCH).elements} - {None}
    assert launch == {'clutch', 'gearbox', 'lash'}
    assert any(e.KIND == 'pendulum_absorber' for e in D.load(PENDULUM).absorbers)


@pytest.mark.parametrize('config, named', [
    (LAUNCH, 'clutch (a clutch), gearbox (a gearbox), propshaft (backlash) and 2 more: '),
    (PENDULUM, 'pendulum (a pendulum absorber): ')])
def test_the_command_refuses_the_shipped_nonlinear_cars_in_one_line(tmp_path, config, named):
    out = tmp_path / 'car.fmu'
    done = subprocess.run(
        [sys.executable, '-m', 'drivetrain_sim.cli', 'fmu', '--out', str(out),
         '--set', f'model.file={config}'],
        capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stdout == ''
    lines = done.stderr.splitlines()
    assert lines == [f'drivetrain-sim fmu: {named}an FMU does not carry a clutch, backlash, '
                     f'a gearbox or a pendulum absorber; {ALLOWED} (docs/fmu.md)'], done.stderr
    assert not out.exists() and not (tmp_path / 'car.fmu.part').exists()
