"""
Exact stepping of the three-mass drivetrain (the paper's eq. (1), errata applied).

The linear part is discretized exactly with a matrix exponential. The
periodic engine torque MB·cos(φe) is part of the state, as a unit
oscillator (cos φe, sin φe), and the mean torque Mg and the load torque on
J2 are two constant states, so one 10×10 matrix advances everything by a
step::

    z = (φ1, φ1', φ2, φ2', φn, φn', cos φe, sin φe, Mg, Tload)
    z[k+1] = expm(F·h) · z[k]

For a fixed excitation frequency and inputs held between steps this is the
exact solution of eq. (1) at the step times: the step size changes nothing
but rounding. What the paper does not have is held over a step, at its value
at the step's predicted midpoint (second-order accurate): a load that depends
on the vehicle's speed, an engine torque that depends on the engine's (a
throttle through its map), and, with an engine-order excitation
(ωe = order·φ1'), the frequency ωe, whose excitation columns then come from
excitation.ExcitationTable. With an engine
order the phase is also locked to the crank after every step, φe = order·φ1
+ its start value, which is what φe' = order·φ1' integrates to: a phase
integrated on its own from the held ωe would lag by order·φ1''·h/2 per
second of a run-up.

One Simulator serves the node, the CLI and the tests.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy.linalg import expm

from .excitation import ExcitationTable
from .model import check_finite, check_positive, state_matrix

STATE_SIZE = 10
_COS, _SIN, _MEAN, _LOAD = 6, 7, 8, 9
# Unit-oscillator norm drifts by rounding only; renormalizing this often keeps
# it at 1 to machine precision over hours of simulated time.
_RENORMALIZE_EVERY = 4096
# Largest block of steps the vectorized path expands at once (memory bound).
_BLOCK = 1024


class ConstantTorque:
    """A torque that does not depend on speed, N·m: the paper's Mg, or its load Mc."""

    depends_on_speed = False

    def __init__(self, torque=0.0):
        """Hold the torque, N·m, reduced to the propeller shaft."""
        check_finite('torque', torque)
        self.value = float(torque)

    def torque(self, shaft_speed):
        """Return the resisting torque, whatever the speed."""
        return self.value


@dataclass(frozen=True)
class Outputs:
    """Derived quantities of a state or of a sequence of states (arrays)."""

    time: np.ndarray
    engine_angle: np.ndarray
    engine_speed: np.ndarray
    vehicle_angle: np.ndarray
    vehicle_speed: np.ndarray
    absorber_angle: np.ndarray
    absorber_speed: np.ndarray
    shaft_torque: np.ndarray
    absorber_torque: np.ndarray
    engine_torque: np.ndarray
    load_torque: np.ndarray


def generator(params):
    """Return F, the continuous-time matrix of z' = F·z, at ωe = 0."""
    a, b = state_matrix(params)
    f = np.zeros((STATE_SIZE, STATE_SIZE))
    f[:6, :6] = a
    f[:6, _COS] = params.excitation_amplitude * b[:, 0]
    f[:6, _MEAN] = b[:, 0]
    f[:6, _LOAD] = -b[:, 1]
    return f


def discretize(params, step, frequency, f=None):
    """Return expm(F·step), the exact one-step map of the augmented state z."""
    f = generator(params) if f is None else f.copy()
    f[_COS, _SIN] = -frequency
    f[_SIN, _COS] = frequency
    return expm(f * step)


def outputs(params, z, time):
    """
    Shaft torque C(φ1−φ2)+d(φ1'−φ2'), absorber torque Cn(φ1−φn)+dn(φ1'−φn') etc.

    z is one augmented state (10,) or a sequence (n, 10). The absorber
    torque is zero when the absorber is disabled.
    """
    z = np.asarray(z)
    c, d = params.shaft_stiffness, params.shaft_damping
    cn, dn = ((params.absorber_stiffness, params.absorber_damping)
              if params.absorber_enabled else (0.0, 0.0))
    twist, twist_rate = z[..., 0] - z[..., 2], z[..., 1] - z[..., 3]
    a_twist, a_rate = z[..., 0] - z[..., 4], z[..., 1] - z[..., 5]
    return Outputs(
        time=np.asarray(time, dtype=float),
        engine_angle=z[..., 0], engine_speed=z[..., 1],
        vehicle_angle=z[..., 2], vehicle_speed=z[..., 3],
        absorber_angle=z[..., 4], absorber_speed=z[..., 5],
        shaft_torque=c * twist + d * twist_rate,
        absorber_torque=cn * a_twist + dn * a_rate,
        engine_torque=z[..., _MEAN] + params.excitation_amplitude * z[..., _COS],
        load_torque=z[..., _LOAD])


class Simulator:
    """
    State and exact stepping of the drivetrain; see the module docstring.

    step: the physics step h, s. load: the torque resisting J2, an object
    with torque(φ2') and depends_on_speed (ConstantTorque by default, zero).
    The mean engine torque Mg is such an object too, of φ1' (set_engine;
    set_mean_torque makes it constant). Both are evaluated at every step.
    """

    def __init__(self, params, step=1e-4, load=None):
        """Start at rest with zero twist; see steady_start() for the paper's start."""
        check_positive('step', step)
        self.h = float(step)
        self.load = load if load is not None else ConstantTorque(0.0)
        self.engine = ConstantTorque(params.mean_torque)
        self._params = params
        self._cache = {}
        self._generator = None
        self._table = None
        self._phase_offset = 0.0
        self._time_origin = 0.0
        self.time = 0.0
        self._steps = 0
        self.z = np.zeros(STATE_SIZE)
        self.z[_COS] = 1.0
        self._held_speeds = (0.0, 0.0)
        self.z[_MEAN] = self.engine.torque(0.0)
        self.z[_LOAD] = self.load.torque(0.0)

    # -- parameters and inputs -------------------------------------------
    @property
    def params(self):
        """Return the Drivetrain parameters in force."""
        return self._params

    def set_params(self, params):
        """
        Change parameters from the next step on; angles and speeds stay as they are.

        The discretization is rebuilt (lazily); the mean torque takes the new
        params.mean_torque. Enabling the absorber starts it aligned with the
        flywheel, as it was held while disabled.
        """
        if params.absorber_enabled and not self._params.absorber_enabled:
            self._align_absorber()
        phase = self.phase
        self._params = params
        self._lock_phase_here(phase)
        self._cache.clear()
        self._generator = None
        self._table = None
        self.set_mean_torque(params.mean_torque)

    def set_mean_torque(self, torque):
        """Set a constant Mg, N·m, from the next step on (no re-discretization)."""
        self.set_engine(ConstantTorque(torque))

    def set_engine(self, engine):
        """Take Mg from engine.torque(φ1') from the next step on (see the class docstring)."""
        self.engine = engine
        self.z[_MEAN] = engine.torque(self._held_speeds[0])

    @property
    def mean_torque(self):
        """Mg in force, N·m."""
        return float(self.z[_MEAN])

    def set_load(self, load):
        """Replace the load model from the next step on."""
        self.load = load
        self.z[_LOAD] = load.torque(self._held_speeds[1])

    # -- state -----------------------------------------------------------
    def steady_start(self, speed=0.0):
        """
        Put the chain in its steady state at a constant speed, t = 0, φe = 0.

        The shaft carries the mean torque, twist Mg/C, and the absorber no
        torque. This is the start the paper's Figure 4 program assumes: it
        integrates the deviations from it, from zero.
        """
        check_finite('speed', speed)
        p = self._params
        self.z[:6] = (p.mean_torque / p.shaft_stiffness, speed, 0.0, speed,
                      p.mean_torque / p.shaft_stiffness, speed)
        self.z[_COS], self.z[_SIN] = 1.0, 0.0
        self._lock_phase_here(0.0)
        self._set_time(0.0)
        self._refresh_load()

    def set_state(self, y, phase=0.0, time=0.0):
        """Set (φ1, φ1', φ2, φ2', φn, φn') in rad, rad/s, the excitation phase and time."""
        y = np.asarray(y, dtype=float)
        if y.shape != (6,) or not np.all(np.isfinite(y)):
            raise ValueError(f'state must be 6 finite numbers, got {y!r}')
        self.z[:6] = y
        self.z[_COS], self.z[_SIN] = math.cos(phase), math.sin(phase)
        self._lock_phase_here(phase)
        self._set_time(time)
        self._refresh_load()

    @property
    def y(self):
        """Return a copy of (φ1, φ1', φ2, φ2', φn, φn')."""
        return self.z[:6].copy()

    @property
    def phase(self):
        """Excitation phase φe, rad, in (−π, π]."""
        return math.atan2(self.z[_SIN], self.z[_COS])

    def is_finite(self):
        """Tell whether every state is a finite number."""
        return bool(np.all(np.isfinite(self.z)))

    def outputs(self):
        """Return the Outputs of the present state."""
        return outputs(self._params, self.z, self.time)

    # -- stepping --------------------------------------------------------
    def excitation_frequency(self):
        """ωe for the next step: fixed, or order·φ1' at the step's midpoint, rad/s."""
        p = self._params
        if p.excitation_order > 0.0:
            return p.excitation_order * self._held_speeds[0]
        return p.excitation_frequency

    def step_matrix(self):
        """Return the one-step map in force for the next step (cached per ωe)."""
        frequency = self.excitation_frequency()
        phi = self._cache.get(frequency)
        if phi is None:
            if len(self._cache) > 8:
                self._cache.clear()
            if self._generator is None:
                self._generator = generator(self._params)
            phi = discretize(self._params, self.h, frequency, self._generator)
            self._cache[frequency] = phi
        return phi

    def _power(self, n):
        """Return the map of n steps at a fixed ωe (cached: the node asks for the same n)."""
        key = ('power', self.excitation_frequency(), n)
        phi_n = self._cache.get(key)
        if phi_n is None:
            phi_n = np.linalg.matrix_power(self.step_matrix(), n)
            self._cache[key] = phi_n
        return phi_n

    def step(self):
        """Advance one physics step h."""
        previous = (self.z[1], self.z[3])
        if self._params.excitation_order > 0.0:
            self.z = self._order_table().step(self.z, self.excitation_frequency())
        else:
            self.z = self.step_matrix() @ self.z
        self._after_steps(1, previous)

    def _order_table(self):
        if self._table is None:
            if self._generator is None:
                self._generator = generator(self._params)
            f = self._generator
            self._table = ExcitationTable(
                self._params, self.h, lambda w: discretize(self._params, self.h, w, f))
        return self._table

    def advance(self, n):
        """Advance n steps; return the final state's Outputs."""
        n = int(n)
        if self._is_time_invariant() and n > 0:
            self.z = self._power(n) @ self.z
            self._after_steps(n)
        else:
            for _ in range(int(n)):
                self.step()
        return self.outputs()

    def run(self, n, every=1):
        """
        Advance n steps; return Outputs at every `every`-th step (excluding the start).

        With a time-invariant map (fixed ωe, load independent of speed) the
        steps are taken in vectorized blocks of matrix powers, the same map
        applied the same number of times.
        """
        n, every = int(n), int(every)
        if n % every:
            raise ValueError(f'n = {n} must be a multiple of every = {every}')
        count = n // every
        zs = np.empty((count, STATE_SIZE))
        times = np.empty(count)
        if self._is_time_invariant() and count:
            stride = self._power(every)
            powers = _powers(stride, min(count, _BLOCK))
            done = 0
            while done < count:
                m = min(_BLOCK, count - done)
                zs[done:done + m] = powers[:m] @ self.z
                self.z = zs[done + m - 1].copy()
                times[done:done + m] = self.time + self.h * every * np.arange(1, m + 1)
                self._after_steps(m * every)
                done += m
        else:
            for k in range(count):
                for _ in range(every):
                    self.step()
                zs[k] = self.z
                times[k] = self.time
        return outputs(self._params, zs, times)

    # -- internals -------------------------------------------------------
    def _is_time_invariant(self):
        return (self._params.excitation_order == 0.0 and not self.load.depends_on_speed
                and not self.engine.depends_on_speed)

    def _after_steps(self, n, previous=None):
        self._steps += n
        # Time from a step count, so an hour-long run accumulates no rounding.
        self.time = self._time_origin + self._steps * self.h
        if not self._params.absorber_enabled:
            self._align_absorber()
        self._refresh_load(previous)
        order = self._params.excitation_order
        if order > 0.0:
            phase = order * self.z[0] + self._phase_offset
            self.z[_COS], self.z[_SIN] = math.cos(phase), math.sin(phase)
        elif self._steps % _RENORMALIZE_EVERY < n:
            norm = math.hypot(self.z[_COS], self.z[_SIN])
            if norm > 0.0:
                self.z[_COS:_SIN + 1] /= norm

    def _lock_phase_here(self, phase):
        """Keep φe − order·φ1 at its present value from here on (engine order only)."""
        self._phase_offset = phase - self._params.excitation_order * self.z[0]

    def _set_time(self, time):
        self._time_origin = float(time)
        self._steps = 0
        self.time = self._time_origin

    def _align_absorber(self):
        self.z[4], self.z[5] = self.z[0], self.z[1]

    def _refresh_load(self, previous=None):
        """
        Evaluate what is held over the next step: Mg, the load and the speed ωe follows.

        They are taken at the step's predicted midpoint, φ' + (φ' − φ'_previous)/2
        (speeds one step apart), which makes the hold second-order accurate;
        without a previous step (a start or a reset), at the present speeds.
        """
        v1, v2 = self.z[1], self.z[3]
        if previous is not None:
            v1, v2 = 1.5 * v1 - 0.5 * previous[0], 1.5 * v2 - 0.5 * previous[1]
        self._held_speeds = (v1, v2)
        if self.engine.depends_on_speed:
            self.z[_MEAN] = self.engine.torque(v1)
        if self.load.depends_on_speed:
            self.z[_LOAD] = self.load.torque(v2)


def _powers(matrix, count):
    """Stack of matrix**1 .. matrix**count, shape (count, n, n)."""
    out = np.empty((count,) + matrix.shape)
    out[0] = matrix
    for k in range(1, count):
        out[k] = matrix @ out[k - 1]
    return out
