"""
The FMU of a drivetrain with a centrifugal pendulum absorber, against our own simulate.

config/drivetrain_rwd_pendulum.yaml (the RWD car, 1 kg of pendulums on its
flywheel tuned to order 2) built by `drivetrain-sim fmu` steps the kernel's
own pendulum path (pendulum_chain_run, what advance_pendulum_chain runs). Its
outputs under fmpy's master are held to `drivetrain-sim simulate`'s
(simulate_chain.drive) through the run-up and the tip-in: the same kernel
arithmetic from the same start (Mg and ω times the start's two directions,
ChainSimulator.start_directions, in both), so bit for bit but for the two
outputs the FMU sums in another order than numpy (ROUNDED). The swing
states are part of the FMU state (rollback, reset, two instances, the non-finite step);
the pendulum's own quantities are tunable (its row of the kernel's pendulum
buffer, not its weights), so tuning one is building with it, bit for bit.
"""

import os
import shutil

import numpy as np
import pytest

fmpy = pytest.importorskip('fmpy')
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from drivetrain_sim.core.elements.pendulum import PendulumAbsorber  # noqa: E402
from drivetrain_sim.files import fmu as F  # noqa: E402
from drivetrain_sim.files.config import read_config  # noqa: E402
from drivetrain_sim.files.scenario import load  # noqa: E402
from drivetrain_sim.ros.simulate_chain import drive  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CAR = os.path.join(REPO, 'config', 'drivetrain_rwd_pendulum.yaml')
RUNUP = os.path.join(REPO, 'config', 'scenario_runup_paper.yaml')
TIPIN = os.path.join(REPO, 'config', 'scenario_tipin.yaml')
ASSIGNMENTS = [f'model.file={CAR}']
PERIOD = 1e-3
#: The FMU's outputs and simulate's column of each (ChainOutputs).
OUTPUTS = {
    'engine.speed': lambda o: o.speed('engine'),
    'flywheel.speed': lambda o: o.speed('flywheel'),
    'vehicle.angle': lambda o: o.angle('vehicle'),
    'input_shaft.torque': lambda o: o.torque('input_shaft'),
    'propshaft.torque': lambda o: o.torque('propshaft'),
    'drivetrain.engine_torque': lambda o: o.engine_torque,
    'pendulum.swing': lambda o: o.swing('pendulum'),
    'pendulum.swing_speed': lambda o: o.swing_speed('pendulum'),
    'pendulum.torque': lambda o: o.pendulum_torque('pendulum'),
}

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get('CC') or 'cc') is None
                                and shutil.which('gcc') is None, reason='no C compiler')


def _build(tmp_path_factory, name, extra=(), version=2):
    config = read_config(None, ASSIGNMENTS + list(extra))
    path = str(tmp_path_factory.mktemp('fmu') / name)
    return F.build(path, config.values, config.description, version=version)


@pytest.fixture(scope='module')
def pendulum_fmu(tmp_path_factory):
    """Build the FMU of the shipped pendulum car."""
    return _build(tmp_path_factory, 'pendulum.fmu')


@pytest.fixture(scope='module')
def pendulum_fmu3(tmp_path_factory):
    """Build its FMI 3.0 FMU."""
    return _build(tmp_path_factory, 'pendulum3.fmu', version=3)


def simulated(scenario_path, duration=None):
    """Return simulate's (drive's) outputs of the car through a scenario, and its input."""
    scenario = load(scenario_path)
    extra = [f'timing.duration={duration}'] if duration else []
    _, _, outputs, inputs, done = drive(scenario, ASSIGNMENTS + extra)
    assert done == len(inputs)
    return scenario, outputs, inputs


def under_fmpy(path, inputs, **kwargs):
    """Run simulate_fmu on simulate's throttle of each tick, a communication step a tick."""
    # The other two inputs held at their start values (fmpy warns of an input left out).
    table = np.array([(PERIOD * k, v, 0.0, False) for k, v in enumerate(inputs)],
                     dtype=[('time', float), ('engine.throttle', float),
                            ('engine.torque', float), ('engine.use_torque', bool)])
    return simulate_fmu(path, start_time=0.0, stop_time=PERIOD * len(inputs),
                        output_interval=PERIOD, input=table, output=list(OUTPUTS), **kwargs)


def worst(result, outputs):
    """Return {output: largest |FMU - simulate| of its peak}."""
    out = {}
    for name, column in OUTPUTS.items():
        expected = column(outputs)
        out[name] = np.max(np.abs(result[name][1:] - expected)) / np.abs(expected).max()
    return out


def test_the_model_description_validates_and_carries_the_pendulum(pendulum_fmu):
    assert validate_fmu(pendulum_fmu.path) == []
    md = read_model_description(pendulum_fmu.path)
    by_name = {v.name: v for v in md.modelVariables}
    for name, unit in (('swing', 'rad'), ('swing_speed', 'rad/s'), ('torque', 'N·m')):
        v = by_name[f'pendulum.{name}']
        assert (v.causality, v.variability, v.unit) == ('output', 'continuous', unit), name
    element = next(e for e in read_config(None, ASSIGNMENTS).description.absorbers
                   if isinstance(e, PendulumAbsorber))
    # Every quantity of the element is a parameter, tunable (none is in the matrices).
    assert F.PENDULUM_QUANTITIES == tuple(q.key for q in PendulumAbsorber.QUANTITIES)
    for key in F.PENDULUM_QUANTITIES:
        v = by_name[f'pendulum.{key}']
        assert (v.causality, v.variability) == ('parameter', 'tunable'), key
        assert float(v.start) == getattr(element, key), key
    # Its host's inertia is in the matrices (and the pendulums' weights): baked.
    assert by_name['flywheel.inertia'].variability == 'fixed'
    assert 'pendulum.damping' in pendulum_fmu.as_json()['tunable']


#: Outputs the FMU sums in another order than simulate's numpy (of their peak): the
#: engine torque's orders (measured 8.8e-14) and P, whose host acceleration is A·x + B·u
#: (matmul) and whose swing's sine is np.sin (measured 1.1e-13).
ROUNDED = {'drivetrain.engine_torque': 1e-12, 'pendulum.torque': 1e-12}


@pytest.mark.parametrize('scenario', [RUNUP, TIPIN])
def test_simulate_fmu_equals_simulate_bit_for_bit(pendulum_fmu, scenario):
    """The run-up (20 s) and the tip-in (10 s): the pendulum swings to its stops in both."""
    _, outputs, inputs = simulated(scenario)
    result = under_fmpy(pendulum_fmu.path, inputs)
    assert np.allclose(result['time'][1:], outputs.time, rtol=0, atol=1e-9)
    differences = worst(result, outputs)
    for name, difference in differences.items():
        assert difference <= ROUNDED.get(name, 0.0), (name, difference)
    assert np.max(np.abs(outputs.swing('pendulum'))) > 0.1       # it did swing


def kernel_drive(config, inputs):
    """Return ChainSimulator.drive's outputs (the compiled kernel) from the steady start."""
    from drivetrain_sim.core.chain_runtime import ChainRuntime
    from drivetrain_sim.core.loads import ThrottleTorque
    from drivetrain_sim.core.runtime import steps_per_cycle
    runtime = ChainRuntime(config.description, config.values)
    sim, engine_map = runtime.chain, runtime.components.engine_map
    sim.set_engine(ThrottleTorque(float(inputs[0]), engine_map))
    sim.steady_start(runtime.values['initial.speed'])
    outputs, done = sim.drive(steps_per_cycle(runtime.values), inputs, np.zeros(len(inputs)),
                              engine_map)
    assert done == len(inputs) and sim.compiled
    return outputs


def test_fmi3_gives_fmi2s_numbers_bit_for_bit(pendulum_fmu, pendulum_fmu3):
    assert validate_fmu(pendulum_fmu3.path) == []
    _, _, inputs = simulated(TIPIN, duration=3.0)
    two = under_fmpy(pendulum_fmu.path, inputs)
    three = under_fmpy(pendulum_fmu3.path, inputs)
    for name in OUTPUTS:
        assert np.array_equal(two[name], three[name]), name


def _swing(fmu, vr):
    return fmu.getReal([vr['pendulum.swing'], vr['pendulum.swing_speed'],
                        vr['pendulum.torque'], vr['flywheel.speed']])


def _instantiated(path, folder, name):
    """Return an FMU2Slave instantiated with logging on, and its value references."""
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier='drivetrain_sim',
                    instanceName=name)
    fmu.instantiate(loggingOn=True)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _started(path, folder, name, throttle):
    """Return an FMU2Slave stepping from the steady start at this throttle, and its refs."""
    fmu, vr = _instantiated(path, folder, name)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr['engine.throttle']], [throttle])    # simulate twists by its first input
    fmu.exitInitializationMode()
    return fmu, vr


def test_the_swing_is_in_the_fmu_state_rollback_and_reset(pendulum_fmu, tmp_path):
    folder = fmpy.extract(pendulum_fmu.path, unzipdir=str(tmp_path / 'x'))
    fmu, vr = _started(pendulum_fmu.path, folder, 'a', 0.8)
    at_start = _swing(fmu, vr)
    assert at_start[:2] == [0.0, 0.0]                 # the steady start: at rest
    fmu.doStep(0.0, 0.2)
    state = fmu.getFMUstate()
    fmu.doStep(0.2, 0.05)
    first = _swing(fmu, vr)
    assert first[0] != 0.0
    fmu.setFMUstate(state)                             # a rig's rollback
    fmu.doStep(0.2, 0.05)
    assert _swing(fmu, vr) == first
    fmu.freeFMUstate(state)
    fmu.reset()                                        # every variable to its start
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    assert fmu.getReal([vr['engine.throttle']]) == [0.0]
    fmu.setReal([vr['engine.throttle']], [0.8])
    fmu.exitInitializationMode()
    assert _swing(fmu, vr) == at_start
    fmu.terminate()


def test_two_instances_swing_on_their_own(pendulum_fmu, tmp_path):
    """Interleaved in one process (the library loaded once), each gives what it gives alone."""
    folder = fmpy.extract(pendulum_fmu.path, unzipdir=str(tmp_path / 'x'))
    runs = (('a', 0.8, 0.002), ('b', 0.3, 0.02))          # b: a tuned row of its own

    def started(name, throttle, damping):
        fmu, vr = _started(pendulum_fmu.path, folder, name, throttle)
        fmu.setReal([vr['pendulum.damping']], [damping])
        return fmu, vr

    together = [started(*run) for run in runs]
    for k in range(300):
        for fmu, _ in together:
            fmu.doStep(k * PERIOD, PERIOD)
    both = [_swing(fmu, vr) for fmu, vr in together]
    alone = []
    for run in runs:
        fmu, vr = started(*run)
        for k in range(300):
            fmu.doStep(k * PERIOD, PERIOD)
        alone.append(_swing(fmu, vr))
        fmu.terminate()
    assert both == alone and both[0] != both[1]
    for fmu, _ in together:
        fmu.terminate()


def test_a_step_whose_swing_goes_non_finite_is_refused_and_rolled_back(
        pendulum_fmu, tmp_path, capfd):
    """Stops far too stiff for the step: the swing's RK4 blows up; the FMU keeps its state."""
    folder = fmpy.extract(pendulum_fmu.path, unzipdir=str(tmp_path / 'x'))
    fmu, vr = _started(pendulum_fmu.path, folder, 'stiff', 0.8)
    fmu.doStep(0.0, 0.1)
    before = _swing(fmu, vr)
    names = ['pendulum.mass', 'pendulum.length', 'pendulum.travel', 'pendulum.stop_stiffness']
    sane = fmu.getReal([vr[n] for n in names])
    fmu.setReal([vr[n] for n in names], [1e-6, 1e-5, 1e-3, 1e9])
    with pytest.raises(FMICallException) as error:
        fmu.doStep(0.1, 0.05)
    assert error.value.status == 3
    fmu.setReal([vr[n] for n in names], sane)
    assert _swing(fmu, vr) == before                 # left at its state before that step
    fmu.doStep(0.1, 0.05)                            # the master goes on from there
    after = _swing(fmu, vr)
    assert np.all(np.isfinite(after)) and after != before
    fmu.terminate()
    assert 'the state went non-finite' in capfd.readouterr().out


def test_tuning_the_pendulum_is_building_with_it_bit_for_bit(pendulum_fmu, tmp_path_factory):
    """Its row computed in C (ratio, m r², m·R**2) is kernel.pack_pendulums' of the build's."""
    tuned = {'pendulum.order': 2.1, 'pendulum.mass': 1.3, 'pendulum.length': 0.021,
             'pendulum.damping': 0.01, 'pendulum.travel': 0.7, 'pendulum.stop_stiffness': 3000.0}
    rebuilt = _build(tmp_path_factory, 'tuned.fmu', [f'{k}={v}' for k, v in tuned.items()])
    _, _, inputs = simulated(TIPIN, duration=3.0)
    set_at_start = under_fmpy(pendulum_fmu.path, inputs, start_values=tuned)
    built_with = under_fmpy(rebuilt.path, inputs)
    untuned = under_fmpy(pendulum_fmu.path, inputs)
    for name in OUTPUTS:
        assert np.array_equal(set_at_start[name], built_with[name]), name
    assert np.max(np.abs(untuned['pendulum.swing'] - built_with['pendulum.swing'])) > 0.01


def test_tuning_the_pendulum_mid_run_does_what_simulates_live_change_does(pendulum_fmu,
                                                                          tmp_path):
    """pendulum.order and damping changed at 1 s: from the next step on, as simulate's change."""
    change = {'pendulum.order': 2.05, 'pendulum.damping': 0.01}
    scenario = load(TIPIN)
    assignments = ASSIGNMENTS + ['timing.duration=2.0']
    _, _, expected, inputs, _ = drive(scenario, assignments, changes=[(1.0, change)])
    _, _, unchanged, _, _ = drive(scenario, assignments)
    folder = fmpy.extract(pendulum_fmu.path, unzipdir=str(tmp_path / 'x'))
    fmu, vr = _started(pendulum_fmu.path, folder, 'tuned', inputs[0])
    swing = []
    for k, throttle in enumerate(inputs):
        if k == 1000:
            fmu.setReal([vr[n] for n in change], list(change.values()))
        fmu.setReal([vr['engine.throttle']], [throttle])
        fmu.doStep(k * PERIOD, PERIOD)
        swing.append(fmu.getReal([vr['pendulum.swing']])[0])
    fmu.terminate()
    swing, column = np.array(swing), expected.swing('pendulum')
    peak = np.abs(column).max()
    assert np.array_equal(swing, column)
    assert np.max(np.abs(swing[1000:] - unchanged.swing('pendulum')[1000:])) > 1e-3 * peak


def test_a_pendulum_quantity_out_of_its_range_is_refused_in_a_log_line(pendulum_fmu, tmp_path,
                                                                       capfd):
    folder = fmpy.extract(pendulum_fmu.path, unzipdir=str(tmp_path / 'x'))
    fmu, vr = _instantiated(pendulum_fmu.path, folder, 'ranges')
    with pytest.raises(FMICallException):
        fmu.setReal([vr['pendulum.travel']], [5.0])
    with pytest.raises(FMICallException):
        fmu.setReal([vr['flywheel.inertia']], [0.2])
    log = capfd.readouterr().out
    assert 'pendulum.travel = 5 is not allowed: it must be a finite number in [0.001, 3]' in log
    assert '--set flywheel.inertia=0.2' in log
    fmu.terminate()


def test_setting_a_full_load_point_to_its_value_changes_nothing(pendulum_fmu, tmp_path):
    """The engine map is rebuilt from the parameters alone, never from an output's row."""
    folder = fmpy.extract(pendulum_fmu.path, unzipdir=str(tmp_path / 'x'))
    runs = []
    for touch in (False, True):
        fmu, vr = _started(pendulum_fmu.path, folder, 'map', 0.5)
        if touch:
            name = 'engine.full_load.torques[2]'
            fmu.setReal([vr[name]], fmu.getReal([vr[name]]))
        fmu.doStep(0.0, 0.5)
        runs.append(_swing(fmu, vr) + fmu.getReal([vr['engine.speed']]))
        fmu.terminate()
    assert runs[0] == runs[1]


def test_two_pendulums_each_their_own_row_outputs_and_tuning(tmp_path):
    """A second pendulum (order 4, on the engine), tuned at the start: the kernel's, bitwise."""
    import pathlib
    import yaml
    text = yaml.safe_load(pathlib.Path(CAR).read_text(encoding='utf-8'))
    text['absorbers'].append({'name': 'second', 'kind': 'pendulum_absorber', 'on': 'engine',
                              'order': 4.0, 'mass': 0.3, 'length': 0.005, 'damping': 0.001})
    car = tmp_path / 'two.yaml'
    car.write_text(yaml.safe_dump(text))
    config = read_config(None, [f'model.file={car}'])
    built = F.build(str(tmp_path / 'two.fmu'), config.values, config.description)
    assert built.model.pendulum_names == ('pendulum', 'second')
    tuned = {'second.order': 4.1, 'second.damping': 0.004, 'pendulum.length': 0.019}
    inputs, model = np.full(2000, 0.7), built.model
    outputs = kernel_drive(
        read_config(None, [f'model.file={car}'] + [f'{k}={v}' for k, v in tuned.items()]),
        inputs)
    names = [f'{p}.{q}' for p in model.pendulum_names for q in ('swing', 'swing_speed')]
    table = np.array([(PERIOD * k, v, 0.0, False) for k, v in enumerate(inputs)],
                     dtype=[('time', float), ('engine.throttle', float),
                            ('engine.torque', float), ('engine.use_torque', bool)])
    result = simulate_fmu(built.path, stop_time=2.0, output_interval=PERIOD, input=table,
                          start_values=tuned, output=names + ['second.torque'])
    for j, name in enumerate(model.pendulum_names):
        assert np.array_equal(result[f'{name}.swing'][1:], outputs.swings[:, j]), name
        assert np.array_equal(result[f'{name}.swing_speed'][1:], outputs.swing_speeds[:, j])
    column = outputs.pendulum_torque('second')
    assert np.max(np.abs(result['second.torque'][1:] - column)) <= 1e-12 * np.abs(column).max()
    assert np.abs(outputs.swing('second')).max() > 1e-3          # the second one swings too
