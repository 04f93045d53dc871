"""
The FMU of `drivetrain-sim fmu` under fmpy's master, against our own simulate.

The FMU's binary is compiled from _kernel.c's own step, so where the same
arithmetic runs (the paper's car, simulate's run-up and tip-in) its outputs
must equal simulate's bit for bit; the described chain's start is computed
in C from the steady start's directions, so there the reference tolerance is
stated. The masters here are fmpy's (simulate_fmu, and FMU2Slave for the
status and state tests); fmpy.validation checks the model description.
"""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

fmpy = pytest.importorskip('fmpy')
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from drivetrain_sim.core import parameters as P  # noqa: E402
from drivetrain_sim.core.offline import drive, Sink  # noqa: E402
from drivetrain_sim.files import fmu as F  # noqa: E402
from drivetrain_sim.files.config import read_config  # noqa: E402
from drivetrain_sim.ros.simulate import from_scenario  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RUNUP = os.path.join(REPO, 'config', 'scenario_runup_paper.yaml')
TIPIN = os.path.join(REPO, 'config', 'scenario_tipin.yaml')
RWD = os.path.join(REPO, 'config', 'drivetrain_rwd.yaml')
#: simulate's Outputs field of each FMU output of the paper's car.
PAPER_OUTPUTS = {
    'engine.angle': 'engine_angle', 'engine.speed': 'engine_speed',
    'vehicle.angle': 'vehicle_angle', 'vehicle.speed': 'vehicle_speed',
    'absorber.angle': 'absorber_angle', 'absorber.speed': 'absorber_speed',
    'shaft.torque': 'shaft_torque', 'absorber.torque': 'absorber_torque',
    'drivetrain.engine_torque': 'engine_torque', 'drivetrain.load_torque': 'load_torque'}

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get('CC') or 'cc') is None
                                and shutil.which('gcc') is None, reason='no C compiler')


@pytest.fixture(scope='module')
def paper_fmu3(tmp_path_factory):
    """Build the FMI 3.0 FMU of the same parameters."""
    path = str(tmp_path_factory.mktemp('fmu3') / 'paper3.fmu')
    config = read_config(None, ['absorber.enabled=true'])
    return F.build(path, config.values, config.description, version=3)


@pytest.fixture(scope='module')
def paper_fmu(tmp_path_factory):
    """Build the FMU of the run-up's parameters (the built-in car with its absorber)."""
    path = str(tmp_path_factory.mktemp('fmu') / 'paper.fmu')
    config = read_config(None, ['absorber.enabled=true'])
    return F.build(path, config.values, config.description)


class _Collect(Sink):
    def __init__(self):
        self.times, self.outputs = [], []

    def on_inputs(self, topic, times, values, accepted, reasons):
        pass

    def on_outputs(self, times, outputs):
        self.times.append(np.asarray(times))
        self.outputs.append(outputs)


def simulated(scenario):
    """Return what `drivetrain-sim simulate SCENARIO` computes (its Runtime, offline.drive)."""
    runtime, ticks, events, _, _ = from_scenario(scenario)
    sink = _Collect()
    drive(runtime, ticks, events, sink)
    columns = {name: np.concatenate([getattr(o, field) for o in sink.outputs])
               for name, field in PAPER_OUTPUTS.items()}
    columns['drivetrain.vehicle_speed'] = runtime.vehicle_speed(columns['vehicle.speed'])
    return runtime, np.concatenate(sink.times), events[0], columns


def under_fmpy(path, runtime, events, duration, output):
    """Run simulate_fmu on simulate's own input of each tick, a communication step a tick."""
    # The other two inputs held at their start values (fmpy warns of an input left out).
    table = np.array([(t, v, 0.0, False) for t, v in zip(events.times, events.values)],
                     dtype=[('time', float), ('engine.throttle', float),
                            ('engine.torque', float), ('engine.use_torque', bool)])
    return simulate_fmu(path, start_time=0.0, stop_time=duration,
                        output_interval=runtime.period, input=table, output=output)


def test_the_model_description_validates_and_carries_every_parameter(paper_fmu):
    assert validate_fmu(paper_fmu.path) == []
    md = read_model_description(paper_fmu.path)
    by_name = {v.name: v for v in md.modelVariables}
    for spec in P.DRIVETRAIN + P.LOAD_AND_START:
        if spec.name in F.NOT_IN_FMU:
            assert spec.name not in by_name
            continue
        if isinstance(spec.default, list):
            assert f'{spec.name}[0]' in by_name, spec.name
            continue
        v = by_name[spec.name]
        assert v.causality == 'parameter', spec.name
        if spec.low is not None:
            assert (float(v.min), float(v.max)) == (spec.low, spec.high), spec.name
            assert v.unit == (spec.unit or None), spec.name
    assert by_name['excitation.amplitude'].variability == 'tunable'
    assert by_name['shaft.stiffness'].variability == 'fixed'      # it sets the matrices
    assert float(by_name['absorber.inertia'].start) == P.SPECS['absorber.inertia'].default
    assert {v.name for v in md.modelVariables if v.causality == 'input'} == {
        'engine.throttle', 'engine.torque', 'engine.use_torque'}
    assert {v.name for v in md.modelVariables if v.causality == 'output'} == \
        set(PAPER_OUTPUTS) | {'drivetrain.vehicle_speed'}


@pytest.mark.parametrize('scenario, duration', [(RUNUP, 20.0), (TIPIN, 10.0)])
def test_simulate_fmu_equals_simulate_bit_for_bit(paper_fmu, scenario, duration):
    runtime, times, events, expected = simulated(scenario)
    result = under_fmpy(paper_fmu.path, runtime, events, duration, list(expected))
    # fmpy records the start too; simulate's first row is the first tick.
    assert np.allclose(result['time'][1:], times, rtol=0, atol=1e-9)
    for name, column in expected.items():
        assert np.array_equal(result[name][1:], column), name


def test_a_bad_input_is_an_error_status_and_the_master_goes_on(paper_fmu, tmp_path, capfd):
    md = read_model_description(paper_fmu.path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = fmpy.extract(paper_fmu.path, unzipdir=str(tmp_path / 'x'))

    def run(bad):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier='drivetrain_sim',
                        instanceName='bad' if bad else 'good')
        fmu.instantiate(loggingOn=True)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([vr['engine.throttle']], [0.6])
        statuses = []
        for k in range(200):
            if bad and k in (50, 51):
                for value in (float('nan'), 1.5):
                    try:
                        fmu.setReal([vr['engine.throttle']], [value])
                    except FMICallException as error:
                        statuses.append(error.status)
            fmu.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        out = fmu.getReal([vr['shaft.torque'], vr['engine.speed']])
        fmu.terminate()
        fmu.freeInstance()
        return statuses, out

    statuses, bad = run(True)
    _, good = run(False)
    assert statuses == [3, 3, 3, 3]               # fmi2Error, each time
    assert bad == good                           # the refused values changed nothing
    log = capfd.readouterr().out
    assert ('engine.throttle = nan is not allowed: it must be a finite number in [0, 1]; '
            'it stays 0.6') in log
    assert 'engine.throttle = 1.5 is not allowed' in log


def _slave(path, folder, name):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier='drivetrain_sim',
                    instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def test_two_instances_in_one_process_do_not_share_state(paper_fmu, tmp_path):
    folder = fmpy.extract(paper_fmu.path, unzipdir=str(tmp_path / 'x'))
    a, vr = _slave(paper_fmu.path, folder, 'a')
    b, _ = _slave(paper_fmu.path, folder, 'b')
    a.setReal([vr['engine.throttle']], [0.8])
    b.setReal([vr['engine.throttle']], [0.3])
    for k in range(300):                          # interleaved, the same library loaded once
        a.doStep(k * 1e-3, 1e-3)
        b.doStep(k * 1e-3, 1e-3)
    both = a.getReal([vr['shaft.torque']]), b.getReal([vr['shaft.torque']])
    alone = []
    for throttle in (0.8, 0.3):
        c, _ = _slave(paper_fmu.path, folder, 'c')
        c.setReal([vr['engine.throttle']], [throttle])
        for k in range(300):
            c.doStep(k * 1e-3, 1e-3)
        alone.append(c.getReal([vr['shaft.torque']]))
        c.terminate()
    assert both[0] == alone[0] and both[1] == alone[1] and both[0] != both[1]
    for fmu in (a, b):
        fmu.terminate()


def test_steps_that_are_no_whole_number_of_physics_steps_are_refused_and_state_rolls_back(
        paper_fmu, tmp_path):
    folder = fmpy.extract(paper_fmu.path, unzipdir=str(tmp_path / 'x'))
    fmu, vr = _slave(paper_fmu.path, folder, 'a')
    fmu.setReal([vr['engine.throttle']], [0.7])
    with pytest.raises(FMICallException) as error:
        fmu.doStep(0.0, 7e-4)                      # 1.4 physics steps of 0.5 ms
    assert error.value.status == 3
    fmu.doStep(0.0, 5e-3)                         # the master goes on, from t = 0
    state = fmu.getFMUstate()
    fmu.doStep(5e-3, 5e-3)
    first = fmu.getReal([vr['shaft.torque'], vr['absorber.angle']])
    fmu.setFMUstate(state)                        # a rig's rollback
    fmu.doStep(5e-3, 5e-3)
    assert fmu.getReal([vr['shaft.torque'], vr['absorber.angle']]) == first
    fmu.freeFMUstate(state)
    fmu.reset()                                   # back to the start values
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    assert fmu.getReal([vr['engine.angle'], vr['engine.speed']]) == [0.0, 60.0]
    fmu.terminate()


def test_a_baked_parameter_is_refused_with_how_to_rebuild_and_a_tunable_one_acts(
        paper_fmu, tmp_path, capfd):
    folder = fmpy.extract(paper_fmu.path, unzipdir=str(tmp_path / 'x'))
    md = read_model_description(paper_fmu.path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier='drivetrain_sim')
    fmu.instantiate(loggingOn=True)
    with pytest.raises(FMICallException):
        fmu.setReal([vr['shaft.stiffness']], [5000.0])
    assert '--set shaft.stiffness=5000' in capfd.readouterr().out
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    # At the start Mg is 0 (throttle 0) and the phase 0: Te is the amplitude MB·cos 0.
    amplitude = P.SPECS['excitation.amplitude'].default
    assert amplitude > 0.0
    assert fmu.getReal([vr['drivetrain.engine_torque']]) == [amplitude]
    fmu.setReal([vr['excitation.amplitude']], [0.25 * amplitude])
    assert fmu.getReal([vr['drivetrain.engine_torque']]) == [0.25 * amplitude]
    fmu.terminate()


def test_a_described_drivetrain_matches_simulate_bit_for_bit(tmp_path):
    """The RWD car through the tip-in: the chain kernel from the same start's floats."""
    from drivetrain_sim.files.scenario import load
    from drivetrain_sim.ros.simulate_chain import drive as chain_drive
    scenario = load(TIPIN)
    assignments = [f'model.file={RWD}']
    values, sim, outputs, inputs, done = chain_drive(scenario, assignments)
    config = read_config(None, assignments + ['absorber.enabled=true'])
    built = F.build(str(tmp_path / 'rwd.fmu'), config.values, config.description)
    assert validate_fmu(built.path) == []
    period = 1e-3
    table = np.array(list(zip(period * np.arange(len(inputs)), inputs)),
                     dtype=[('time', float), ('engine.throttle', float)])
    names = ['propshaft.torque', 'engine.speed', 'vehicle.angle']
    result = simulate_fmu(built.path, start_time=0.0, stop_time=scenario.duration,
                          output_interval=period, input=table, output=names)
    expected = [outputs.torque('propshaft'), outputs.speed('engine'), outputs.angle('vehicle')]
    for name, column in zip(names, expected):
        # Both start at Mg·(per N·m) + ω·(per rad/s) of ChainSimulator.start_directions.
        assert np.array_equal(result[name][1:], column), name


def test_no_compiler_is_one_line(tmp_path):
    env = dict(os.environ, CC=str(tmp_path / 'no-such-cc'))
    done = subprocess.run([sys.executable, '-m', 'drivetrain_sim.cli', 'fmu', '--out',
                           str(tmp_path / 'x.fmu')], capture_output=True, text=True, env=env)
    assert done.returncode == 2
    assert done.stderr.count('\n') == 1 and 'no C compiler found' in done.stderr, done.stderr
    assert not (tmp_path / 'x.fmu').exists()


def test_the_torque_input_drives_mg_as_simulates_torque_ticks_do(paper_fmu):
    """engine.use_torque with engine.torque: the Runtime's constant-torque ticks, to the bit."""
    runtime = from_scenario(TIPIN)[0]            # the car at its steady start
    torque = np.where(np.arange(2000) < 800, 120.0, -40.0)
    out, done, fault = runtime.drive(runtime.cycle_steps, np.full(len(torque), np.nan), torque)
    assert done == len(torque) and not fault
    table = np.array([(1e-3 * k, 0.0, q, True) for k, q in enumerate(torque)],
                     dtype=[('time', float), ('engine.throttle', float),
                            ('engine.torque', float), ('engine.use_torque', bool)])
    result = simulate_fmu(paper_fmu.path, start_time=0.0, stop_time=2.0, output_interval=1e-3,
                          input=table, output=['shaft.torque', 'drivetrain.engine_torque'])
    assert np.array_equal(result['shaft.torque'][1:], out.shaft_torque)
    assert np.array_equal(result['drivetrain.engine_torque'][1:], out.engine_torque)


def test_an_input_is_held_over_a_long_step_as_over_its_short_steps(paper_fmu, tmp_path):
    """One doStep of 50 ms is fifty of 1 ms with the input held: the same bits."""
    folder = fmpy.extract(paper_fmu.path, unzipdir=str(tmp_path / 'x'))
    long_, vr = _slave(paper_fmu.path, folder, 'long')
    short, _ = _slave(paper_fmu.path, folder, 'short')
    for fmu in (long_, short):
        fmu.setReal([vr['engine.throttle']], [0.9])
    long_.doStep(0.0, 0.05)
    for k in range(50):
        short.doStep(k * 1e-3, 1e-3)
    names = [vr[n] for n in PAPER_OUTPUTS]
    assert long_.getReal(names) == short.getReal(names)
    assert long_.getReal([vr['engine.speed']]) != [60.0]      # it did move
    for fmu in (long_, short):
        fmu.terminate()


def test_the_fmi3_model_description_validates_and_names_the_same_variables(
        paper_fmu, paper_fmu3):
    assert paper_fmu3.version == 3 and validate_fmu(paper_fmu3.path) == []
    md2, md3 = read_model_description(paper_fmu.path), read_model_description(paper_fmu3.path)
    assert md3.fmiVersion == '3.0'
    two = {v.name: (v.causality, v.variability, v.start, v.unit) for v in md2.modelVariables}
    three = {v.name: (v.causality, v.variability, v.start, v.unit) for v in md3.modelVariables}
    assert three.pop('time')[0] == 'independent'
    assert three == two
    references = [v.valueReference for v in md3.modelVariables]
    assert len(set(references)) == len(references)      # one space in FMI 3.0


@pytest.mark.parametrize('scenario, duration', [(RUNUP, 20.0), (TIPIN, 10.0)])
def test_fmi3_simulate_fmu_equals_simulate_bit_for_bit(paper_fmu3, scenario, duration):
    runtime, times, events, expected = simulated(scenario)
    result = under_fmpy(paper_fmu3.path, runtime, events, duration, list(expected))
    for name, column in expected.items():
        assert np.array_equal(result[name][1:], column), name


def test_fmi3_bad_input_step_and_rollback(paper_fmu3, tmp_path, capfd):
    md = read_model_description(paper_fmu3.path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = fmpy.extract(paper_fmu3.path, unzipdir=str(tmp_path / 'x'))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier='drivetrain_sim',
                    instanceName='three')
    fmu.instantiate(loggingOn=True)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.setFloat64([vr['engine.throttle']], [0.7])
    with pytest.raises(FMICallException) as error:
        fmu.setFloat64([vr['engine.throttle']], [float('inf')])
    assert error.value.status == 3
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 3e-4)                          # not a whole number of steps
    assert fmu.doStep(0.0, 5e-3) == (False, False, False, 5e-3)
    state = fmu.getFMUState()
    fmu.doStep(5e-3, 5e-3)
    first = fmu.getFloat64([vr['shaft.torque'], vr['time']])
    fmu.setFMUState(state)
    fmu.doStep(5e-3, 5e-3)
    assert fmu.getFloat64([vr['shaft.torque'], vr['time']]) == first
    assert first[1] == 0.01
    assert 'engine.throttle = inf is not allowed' in capfd.readouterr().out
    fmu.freeFMUState(state)
    fmu.terminate()
    fmu.freeInstance()


def test_tuning_the_road_load_mid_run_does_what_the_runtimes_live_change_does(paper_fmu,
                                                                              tmp_path):
    """load.grade and load.vehicle_mass set between steps: the kernel's road scalars anew."""
    from drivetrain_sim.core.runtime import Runtime
    runtime = Runtime(read_config(None, ['absorber.enabled=true']).values)
    pedal = np.full(500, 0.5)
    first, _, _ = runtime.drive(runtime.cycle_steps, pedal, np.zeros(500))
    runtime.apply({'load.grade': 0.05, 'load.vehicle_mass': 1600.0})
    second, _, _ = runtime.drive(runtime.cycle_steps, pedal, np.zeros(500))
    folder = fmpy.extract(paper_fmu.path, unzipdir=str(tmp_path / 'x'))
    fmu, vr = _slave(paper_fmu.path, folder, 'tuned')
    fmu.setReal([vr['engine.throttle']], [0.5])
    shaft = []
    for k in range(1000):
        if k == 500:
            fmu.setReal([vr['load.grade'], vr['load.vehicle_mass']], [0.05, 1600.0])
        fmu.doStep(k * 1e-3, 1e-3)
        shaft.append(fmu.getReal([vr['shaft.torque']])[0])
    expected = np.concatenate([first.shaft_torque, second.shaft_torque])
    assert np.array_equal(shaft[:500], expected[:500])
    # After the change the load torque at the change is computed in C, not by RoadLoad:
    # the same formula, rounded apart at most by an ulp, then carried for 0.5 s.
    assert np.max(np.abs(np.array(shaft[500:]) - expected[500:])) <= 1e-9 * np.abs(
        expected).max()
    untuned = simulate_fmu(paper_fmu.path, stop_time=1.0, output_interval=1e-3,
                           start_values={'engine.throttle': 0.5}, output=['shaft.torque'])
    assert np.array_equal(untuned['shaft.torque'][1:501], expected[:500])
    assert np.max(np.abs(untuned['shaft.torque'][501:] - expected[500:])) > 1.0  # it acted
    fmu.terminate()


def test_the_papers_own_case_steps_by_the_exact_map_as_simulate_does(tmp_path):
    """config/gaz_paper.yaml (fixed ωe, constant load and Mg): Simulator's expm(F·h)."""
    from drivetrain_sim.core.runtime import Runtime
    config = read_config(os.path.join(REPO, 'config', 'gaz_paper.yaml'))
    built = F.build(str(tmp_path / 'gaz.fmu'), config.values, config.description)
    assert built.model.exact is not None
    runtime = Runtime(config.values)
    mg = config.values['engine.mean_torque']
    out, _, _ = runtime.drive(runtime.cycle_steps, np.full(2000, np.nan), np.full(2000, mg))
    result = simulate_fmu(built.path, stop_time=2.0, output_interval=runtime.period,
                          start_values={'engine.use_torque': True, 'engine.torque': mg},
                          output=['shaft.torque', 'absorber.angle'])
    # simulate multiplies by numpy's power of the map a cycle, the FMU by the map a
    # step: both exact, summed in another order (7e-12 of the peak measured over 2 s).
    peak = np.abs(out.shaft_torque).max()
    assert np.max(np.abs(result['shaft.torque'][1:] - out.shaft_torque)) <= 1e-10 * peak
    assert np.max(np.abs(result['absorber.angle'][1:] - out.absorber_angle)) <= 1e-10 * \
        np.abs(out.absorber_angle).max()


@pytest.mark.skipif(shutil.which('ldd') is None, reason='ldd (glibc) is not here')
def test_the_binary_needs_no_python(paper_fmu, tmp_path):
    folder = fmpy.extract(paper_fmu.path, unzipdir=str(tmp_path / 'x'))
    library = os.path.join(folder, 'binaries', F.platform(), 'drivetrain_sim.so')
    needed = subprocess.run(['ldd', library], capture_output=True, text=True,
                            check=True).stdout
    assert 'libm.so' in needed and 'libc.so' in needed
    assert 'python' not in needed.lower(), needed
