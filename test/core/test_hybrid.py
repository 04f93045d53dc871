"""
The clutch, backlash and gearbox stepper (core.hybrid) against an independent DOP853 with events.

hybrid_reference.py writes the car's equations by hand (four bodies, the
clutch's mode as an integration state, every kink of the backlash an
event, rtol 1e-11); the stepper runs the same car as a description at the
shipped step, 1 ms, its inputs held per 10-ms cycle as the node holds
them. A clutch launch and a tip-in/tip-out through the lash each agree to
1e-3 of the peak shaft torque at every step; the reference's energy balance
closes to 1e-6 of the engine's work and the stepper's own (from its outputs
at every step, trapezoids) to 1e-3; a stuck clutch is an ideal rigid
coupling to 1e-9, and lash 0 is the plain spring-damper.
"""

import numpy as np
import pytest

import hybrid_reference as R
from drivetrain_sim.core.chain_simulator import ChainSimulator
from drivetrain_sim.core.elements.assembly import assemble, Description
from drivetrain_sim.core.elements.clutch import Clutch
from drivetrain_sim.core.elements.elasto_backlash import ElastoBacklash
from drivetrain_sim.core.elements.excitation import Order
from drivetrain_sim.core.elements.gear import IdealGear
from drivetrain_sim.core.elements.gearbox import Gearbox
from drivetrain_sim.core.elements.inertia import Inertia
from drivetrain_sim.core.elements.spring_damper import SpringDamper
from drivetrain_sim.core.hybrid import HybridSimulator
from drivetrain_sim.core.loads import ConstantTorque
from drivetrain_sim.core.model import ParameterError

STEP, CYCLE = 1e-3, 10
LOAD = 5.0


def car(lash=R.LASH, engagement=0.0):
    """Describe the reference's car, its gearbox in first of two gears."""
    return Description(
        inertias=(Inertia('engine', R.JE), Inertia('flywheel', R.JF),
                  Inertia('gearbox_in', R.JIN), Inertia('gearbox_out', R.JOUT),
                  Inertia('vehicle', R.JV)),
        couplings=(
            SpringDamper('dmf', between=('engine', 'flywheel'), stiffness=R.K1, damping=R.D1),
            Clutch('clutch', between=('flywheel', 'gearbox_in'), capacity=R.CAPACITY,
                   peak=R.PEAK, engagement=engagement),
            Gearbox('gearbox', between=('gearbox_in', 'gearbox_out'), ratios=(R.RG, 2.1)),
            ElastoBacklash('propshaft', between=('gearbox_out', 'vehicle'), stiffness=R.KP,
                           damping=R.DP, ratio=R.RF, lash=lash)),
        orders=(Order('o2', order=R.ORDER, amplitude=R.AMPLITUDE),))


def fine_state(y):
    """Return the reference's state (θe, ωe, θf, ωf, θo, ωo, θv, ωv) as a fine state."""
    return np.array([y[0], y[1], y[2], y[3], R.RG * y[4], R.RG * y[5], y[4], y[5],
                     y[6], y[7]], float)


def run_both(y0, spans):
    """Run the reference and the stepper over spans (t0, t1, engagement, Mg) of one cycle."""
    ref = R.Reference(LOAD)
    pieces = ref.run(y0, spans)
    sim = HybridSimulator(car(), step=STEP, load=ConstantTorque(LOAD))
    sim.set_engagement('clutch', spans[0][2])
    sim.set_mean_torque(spans[0][3])
    sim.set_state(fine_state(y0))
    rows = []
    for _, _, engagement, mean in spans:
        sim.set_engagement('clutch', engagement)
        sim.set_mean_torque(mean)
        rows.append(sim.run(CYCLE))
    times = np.concatenate([o.time for o in rows])
    sim.first_mean = spans[0][3]
    states, modes = ref.sample(pieces, times)
    return ref, pieces, sim, rows, times, states, modes


def cycles(duration, engagement, mean):
    """Spans of one cycle each, engagement(t) and Mg(t) held at their start."""
    period = STEP * CYCLE
    return [(k * period, (k + 1) * period, engagement(k * period), mean(k * period))
            for k in range(int(round(duration / period)))]


@pytest.fixture(scope='module')
def launch():
    """Engine idling at 80 rad/s, car at rest in first, the clutch engaged over 1 s."""
    spans = cycles(1.6, lambda t: float(np.clip((t - 0.2) / 1.0, 0.0, 1.0)), lambda t: 40.0)
    return run_both([0.0, 80.0, 0.0, 80.0, 0.0, 0.0, 0.0, 0.0], spans)


@pytest.fixture(scope='module')
def tip_in():
    """Coasting in first at 100 rad/s on the back flank; tip-in to 120 N·m, tip-out to −10."""
    we = 100.0
    wo = we / R.RG
    spans = cycles(1.5, lambda t: 1.0,
                   lambda t: -5.0 if t < 0.3 else 120.0 if t < 1.0 else -10.0)
    return run_both([0.0, we, 0.0, we, 0.0, wo, 0.5 * R.LASH, wo / R.RF], spans)


def shaft_torques(states):
    """Return the reference's propeller shaft torque at its states."""
    return np.array([R.lash_torque(y[4] / R.RF - y[6], y[5] / R.RF - y[7]) for y in states])


@pytest.mark.parametrize('case', ['launch', 'tip_in'])
def test_the_shaft_torque_agrees_with_the_reference_to_1e_3_of_the_peak(case, request):
    """At every step of the run, not only at the peak."""
    _, _, _, rows, _, states, _ = request.getfixturevalue(case)
    reference = shaft_torques(states)
    ours = np.concatenate([o.torque('propshaft') for o in rows])
    peak = np.max(np.abs(reference))
    assert peak > 500.0   # the run really loads the shaft
    assert np.max(np.abs(ours - reference)) <= 1e-3 * peak


def test_the_launch_slips_then_sticks_as_the_reference_does(launch):
    """The clutch state at every step is the reference's (but within a step of a switch)."""
    _, _, sim, rows, times, _, modes = launch
    ours = np.concatenate([o.clutch_state[:, 0] for o in rows])
    differ = np.flatnonzero(ours != modes)
    switches = times[np.flatnonzero(np.diff(modes)) + 1]
    assert len(switches) >= 1 and modes[-1] == 0   # it slipped, then stuck
    assert all(np.min(np.abs(times[k] - switches)) <= 1.5 * STEP for k in differ)


def test_the_slip_energy_is_the_reference_s(launch):
    """Dissipated in the clutch: the stepper's Gauss-point sums against the quadrature."""
    _, pieces, sim, _, _, _, _ = launch
    slip = pieces[-1][1].y[11, -1]
    assert slip > 100.0
    assert sim.slip_energy[0] == pytest.approx(slip, rel=1e-4)


@pytest.mark.parametrize('case', ['launch', 'tip_in'])
def test_the_energy_balance_closes(case, request):
    """
    Engine work = kinetic and spring energy change + damping + slip + load work.

    In the reference to 1e-6 of the engine's work (its quadratures); in the
    stepper's outputs at every 1-ms step, by trapezoids, to 1e-3 of it.
    """
    ref, pieces, sim, rows, times, states, _ = request.getfixturevalue(case)
    end = pieces[-1][1].y[:, -1]
    start = np.concatenate([pieces[0][1].y[:8, 0], np.zeros(4)])
    work = end[8]
    balance = work - end[9] - (ref.energy(end) - ref.energy(start)) - end[10] - end[11]
    assert abs(balance) <= 1e-6 * abs(work)
    # The stepper's: every power from its outputs, integrated by trapezoids.
    first = sim.outputs_of(np.concatenate([fine_state(start[:8]), [sim.first_mean, LOAD]]),
                           0.0)
    out = {k: np.concatenate([[getattr(first, k)], *[getattr(o, k) for o in rows]])
           for k in ('speeds', 'torques', 'twists', 'twist_rates', 'engine_torque')}
    dt = np.diff(np.concatenate([[0.0], times]))

    def integral(power):
        return float(np.sum(0.5 * (power[1:] + power[:-1]) * dt))

    speeds, torques = out['speeds'], out['torques']
    engine = integral(out['engine_torque'] * speeds[:, 0])
    load = integral(LOAD * speeds[:, 4])
    dmf, shaft = torques[:, 0], torques[:, 1]
    spring_shaft = np.array([R.lash_spring(t)[0] for t in out['twists'][:, 1]])
    damping = integral(R.D1 * out['twist_rates'][:, 0] ** 2
                       + (shaft - spring_shaft) * out['twist_rates'][:, 1])
    kinetic = 0.5 * (speeds ** 2 @ np.array([R.JE, R.JF, R.JIN, R.JOUT, R.JV]))
    potential = 0.5 * R.K1 * out['twists'][:, 0] ** 2 + np.array(
        [R.lash_spring(t)[1] for t in out['twists'][:, 1]])
    stored = kinetic[-1] + potential[-1] - kinetic[0] - potential[0]
    ours = engine - load - stored - damping - sim.slip_energy[0]
    assert abs(ours) <= 1e-3 * abs(work)
    assert dmf.shape == shaft.shape


def test_a_stuck_clutch_is_a_rigid_coupling_to_1e_9():
    """Engaged and never slipping, the car is the chain with an ideal gear of ratio 1 there."""
    d = car(lash=0.0, engagement=1.0)
    sim = HybridSimulator(d, step=STEP)
    rigid = Description(d.inertias, (d.couplings[0], IdealGear(
        'clutch', between=('flywheel', 'gearbox_in'), ratio=1.0), IdealGear(
        'gearbox', between=('gearbox_in', 'gearbox_out'), ratio=R.RG), d.couplings[3]),
        orders=d.orders)
    plain = ChainSimulator(rigid, step=STEP, compiled=False)
    for s in (sim, plain):
        s.set_mean_torque(60.0)
        s.steady_start(150.0)
    ours, theirs = sim.run(500, every=50), plain.run(500, every=50)
    assert np.all(ours.clutch_state == 0)
    scale = np.max(np.abs(theirs.speeds))
    assert np.max(np.abs(ours.speeds - theirs.speeds)) <= 1e-9 * scale
    assert np.max(np.abs(ours.torques - theirs.torques)) <= 1e-9 * np.max(np.abs(theirs.torques))


def test_lash_zero_is_the_plain_spring_damper():
    """A backlash of 0 pulls as a SpringDamper does (no limit on its damper)."""
    e = ElastoBacklash('s', between=('a', 'b'), stiffness=100.0, damping=50.0)
    plain = SpringDamper('s', between=('a', 'b'), stiffness=100.0, damping=50.0)
    assert e.torque_at(0.01, -3.0) == 100.0 * 0.01 + 50.0 * -3.0
    assert e.springs() == plain.springs()


def test_elasto_backlash_never_pulls_and_is_continuous_at_contact():
    """As in MSL: zero in the gap, never the sign against the contact, no jump."""
    e = ElastoBacklash('s', between=('a', 'b'), stiffness=1000.0, damping=30.0, lash=0.02)
    assert e.torque_at(0.005, 10.0) == 0.0                  # in the gap
    assert e.torque_at(0.011, -5.0) == 0.0                  # would pull: 0
    assert e.torque_at(0.01 + 1e-9, 10.0) == pytest.approx(2e-6)   # contact: from 0
    assert e.torque_at(-0.03, 0.1) == pytest.approx(1000.0 * -0.02 + 30.0 * 0.1)


def test_the_linearization_is_the_stuck_clutch_lash_in_contact_and_the_gear_selected():
    """assemble() of a car with a clutch, lash and a gearbox: its rigid, linear chain."""
    a = assemble(car())
    assert a.coordinates == ('engine', 'flywheel', 'vehicle')
    first = a.transform[a.names.index('gearbox_out'), 1]
    assert first == pytest.approx(1.0 / R.RG)


@pytest.mark.parametrize('kwargs, word', [
    (dict(capacity=-1.0), 'capacity'),
    (dict(capacity=100.0, peak=0.5), 'peak'),
    (dict(capacity=100.0, slip_speeds=(0.0, 10.0), friction=(0.9, 0.8)), 'friction'),
])
def test_bad_clutches_are_one_line(kwargs, word):
    """The element and the key are named."""
    with pytest.raises(ParameterError, match=f'c.*{word}'):
        Clutch('c', between=('a', 'b'), **kwargs)


def test_a_gear_beyond_the_box_is_refused():
    """Gear 3 of two ratios: one line with what is allowed."""
    with pytest.raises(ParameterError, match='0 .neutral. to 2'):
        Gearbox('box', between=('a', 'b'), ratios=(3.5, 2.1), gear=3)


def test_a_clutch_past_its_slip_energy_limit_is_reported_once_with_its_numbers():
    """plausibility.judge_clutches through a ChainRuntime running the launch car."""
    from drivetrain_sim.core.chain_runtime import ChainRuntime
    from drivetrain_sim.files import description
    d = description.load('config/drivetrain_rwd_launch.yaml')
    runtime = ChainRuntime(d, {'clutch.engagement': 0.5, 'clutch.energy_limit': 500.0,
                               'engine.mean_torque': 150.0, 'initial.speed': 150.0,
                               'load.final_drive_ratio': 1.0})
    first = []
    for k in range(400):
        runtime.cycle(0.0)
        first += list(runtime.plausible().warnings)
    energy = runtime.chain.slip_energy[0]
    assert energy > 500.0
    said = [w for w in first if w.startswith('clutch clutch dissipated')]
    assert len(said) == 1 and 'limit clutch.energy_limit = 0.5 kJ' in said[0]


def test_the_driver_s_clutch_and_gear_through_the_chain_runtime():
    """Latest wins, refusals in one line, a gear change only with the clutch released."""
    from drivetrain_sim.core.chain_runtime import ChainRuntime
    from drivetrain_sim.files import description
    runtime = ChainRuntime(description.load('config/drivetrain_rwd_launch.yaml'),
                           {'initial.speed': 84.0, 'input_timeout': 0.5})
    chain = runtime.chain
    runtime.offer('driver/clutch', 0.6, 0.0)
    runtime.cycle(0.01)
    assert chain.description.element('clutch').engagement == 0.6
    with pytest.raises(ParameterError, match='refused: the clutch is engaged .0.6.'):
        runtime.offer('driver/gear', 2, 0.02)
    for bad, message in ((1.5, r'driver/clutch = 1\.5 is not allowed'),
                         (float('nan'), 'driver/clutch = nan is not allowed')):
        with pytest.raises(ParameterError, match=message):
            runtime.offer('driver/clutch', bad, 0.03)
    with pytest.raises(ParameterError, match=r'driver/gear = 7 is not allowed: a whole number '
                                             '0 .neutral. to 5'):
        runtime.offer('driver/gear', 7, 0.03)
    runtime.offer('driver/clutch', 0.0, 0.04)
    runtime.cycle(0.05)
    runtime.offer('driver/gear', 2, 0.06)
    runtime.cycle(0.07)
    assert chain.description.element('gearbox').gear == 2
    assert runtime.driver.refused == 4
    # Stale: the engagement falls back to the parameter clutch.engagement (0).
    runtime.offer('driver/clutch', 1.0, 0.08)
    runtime.cycle(0.1)
    assert chain.description.element('clutch').engagement == 1.0
    runtime.cycle(0.9)
    assert chain.description.element('clutch').engagement == 0.0
