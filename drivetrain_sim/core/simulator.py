"""
Stepping of the three-mass drivetrain (the paper's eq. (1), errata applied).

The state is augmented with the excitation, as a unit oscillator
(cos φe, sin φe), and with the mean torque Mg and the load torque on J2::

    z = (φ1, φ1', φ2, φ2', φn, φn', cos φe, sin φe, Mg, Tload)

The paper's case (fixed ωe, torques that do not depend on the motion) is
linear and time-invariant: one 10×10 matrix exponential, z[k+1] =
expm(F·h)·z[k], is its exact solution at the step times, so the step size
changes nothing but rounding.

What the paper does not have makes the torques depend on the state: an
engine order (ωe = order·φ1', the phase locked to the crank, φe = order·φ1 +
its start value), a road load of the vehicle's speed, a throttle through
the engine's full-load map. Those drives step by exponential collocation
(collocation.py): the linear part still exact, the torques integrated at
fourth order. Mg and Tload in z are then the torques at the present state.

The state-dependent path runs in the compiled kernel (kernel.py) where it is
built and knows the torque models, many steps a call; the Python step here
is the reference it is tested against. One Simulator serves the node, the
CLI and the tests.
"""

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import expm

from . import collocation
from . import kernel as _compiled
from .loads import ConstantTorque, ThrottleTorque
from .model import check_finite, check_positive, Drivetrain, state_matrix

__all__ = ['ConstantTorque', 'Outputs', 'Simulator', 'discretize', 'generator', 'outputs',
           'STATE_SIZE']

STATE_SIZE = 10
_COS, _SIN, _MEAN, _LOAD = 6, 7, 8, 9
# Unit-oscillator norm drifts by rounding only; renormalizing this often keeps
# it at 1 to machine precision over hours of simulated time.
_RENORMALIZE_EVERY = 4096
# Largest block of steps the vectorized path expands at once (memory bound).
_BLOCK = 1024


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


def generator(params: Drivetrain) -> np.ndarray:
    """Return F, the continuous-time matrix of z' = F·z, at ωe = 0."""
    a, b = state_matrix(params)
    f = np.zeros((STATE_SIZE, STATE_SIZE))
    f[:6, :6] = a
    f[:6, _COS] = params.excitation_amplitude * b[:, 0]
    f[:6, _MEAN] = b[:, 0]
    f[:6, _LOAD] = -b[:, 1]
    return f


def discretize(params: Drivetrain, step: float, frequency: float,
               f: np.ndarray | None = None) -> np.ndarray:
    """Return expm(F·step), the exact one-step map of the augmented state z."""
    f = generator(params) if f is None else f.copy()
    f[_COS, _SIN] = -frequency
    f[_SIN, _COS] = frequency
    return expm(f * step)


def outputs(params: Drivetrain, z: ArrayLike, time: ArrayLike) -> Outputs:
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
    State and stepping of the drivetrain; see the module docstring.

    step: the physics step h, s. load: the torque resisting J2, an object
    with torque(φ2') and depends_on_speed (ConstantTorque by default, zero).
    The mean engine torque Mg is such an object too, of φ1' (set_engine;
    set_mean_torque makes it constant). Both are evaluated at every step.
    """

    def __init__(self, params, step=5e-4, load=None, compiled=None):
        """
        Start at rest with zero twist; see steady_start() for the paper's start.

        compiled: None runs the compiled kernel where kernel.available(),
        False always steps in Python (the reference), True requires the kernel.
        """
        check_positive('step', step)
        if compiled is None:
            compiled = _compiled.available()
        elif compiled and not _compiled.available():
            raise RuntimeError(_compiled.status())
        self._kernel = _compiled.Kernel() if compiled else None
        self.h = float(step)
        self.load = load if load is not None else ConstantTorque(0.0)
        self.engine = ConstantTorque(params.mean_torque)
        self._params = params
        self._cache = {}
        self._generator = None
        self._matrices = None
        self._phase_offset = 0.0
        self._time_origin = 0.0
        self.time = 0.0
        self._steps = 0
        self.z = np.zeros(STATE_SIZE)
        self.z[_COS] = 1.0
        self.z[_MEAN] = self.engine.torque(0.0)
        self.z[_LOAD] = self.load.torque(0.0)

    # -- parameters and inputs -------------------------------------------
    @property
    def params(self) -> Drivetrain:
        """Return the Drivetrain parameters in force."""
        return self._params

    def set_params(self, params: Drivetrain) -> None:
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
        self._matrices = None
        self.set_mean_torque(params.mean_torque)

    def set_mean_torque(self, torque: float) -> None:
        """Set a constant Mg, N·m, from the next step on (no re-discretization)."""
        self.set_engine(ConstantTorque(torque))

    def set_engine(self, engine):
        """Take Mg from engine.torque(φ1') from the next step on (see the class docstring)."""
        self.engine = engine
        self.z[_MEAN] = engine.torque(self.z[1])

    @property
    def mean_torque(self) -> float:
        """Mg in force, N·m."""
        return float(self.z[_MEAN])

    def set_load(self, load):
        """Replace the load model from the next step on."""
        self.load = load
        self.z[_LOAD] = load.torque(self.z[3])

    # -- state -----------------------------------------------------------
    def steady_start(self, speed: float = 0.0) -> None:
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

    def set_state(self, y: ArrayLike, phase: float = 0.0, time: float = 0.0) -> None:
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

    def is_finite(self) -> bool:
        """Tell whether every state is a finite number."""
        return all(map(math.isfinite, self.z.tolist()))

    def outputs(self) -> Outputs:
        """Return the Outputs of the present state (plain floats: one a cycle, kept cheap)."""
        z1, v1, z2, v2, zn, vn, cos, _, mean, load = self.z.tolist()
        p = self._params
        c, d = p.shaft_stiffness, p.shaft_damping
        cn, dn = ((p.absorber_stiffness, p.absorber_damping) if p.absorber_enabled
                  else (0.0, 0.0))
        return Outputs(
            time=self.time, engine_angle=z1, engine_speed=v1, vehicle_angle=z2,
            vehicle_speed=v2, absorber_angle=zn, absorber_speed=vn,
            shaft_torque=c * (z1 - z2) + d * (v1 - v2),
            absorber_torque=cn * (z1 - zn) + dn * (v1 - vn),
            engine_torque=mean + p.excitation_amplitude * cos, load_torque=load)

    # -- stepping --------------------------------------------------------
    def step_matrix(self):
        """Return the exact one-step map of the time-invariant case (fixed ωe)."""
        phi = self._cache.get('step')
        if phi is None:
            if self._generator is None:
                self._generator = generator(self._params)
            phi = discretize(self._params, self.h, self._params.excitation_frequency,
                             self._generator)
            self._cache['step'] = phi
        return phi

    def _power(self, n):
        """Return the map of n steps at a fixed ωe (cached: the node asks for the same n)."""
        key = ('power', n)
        phi_n = self._cache.get(key)
        if phi_n is None:
            phi_n = np.linalg.matrix_power(self.step_matrix(), n)
            self._cache[key] = phi_n
        return phi_n

    def step_matrices(self):
        """Return the collocation.StepMatrices of the state-dependent path (cached)."""
        if self._matrices is None:
            p = self._params
            frequency = 0.0 if p.excitation_order > 0.0 else p.excitation_frequency
            self._matrices = collocation.step_matrices(p, self.h, frequency)
        return self._matrices

    def step(self):
        """Advance one physics step h (the Python reference of every path)."""
        if self._is_time_invariant():
            self.z = self.step_matrix() @ self.z
        else:
            p = self._params
            torques = collocation.Torques(self.engine, self.load, p.excitation_amplitude,
                                          p.excitation_order, self._phase_offset)
            self.z = collocation.step(self.z, self.step_matrices(), torques)
        self._after_steps(1)

    @property
    def compiled(self) -> bool:
        """Tell whether the speed-dependent path steps in the compiled kernel now."""
        return self._kernel is not None and self._kernel.supports(self.engine, self.load)

    def advance(self, n: int) -> Outputs:
        """Advance n steps; return the final state's Outputs."""
        n = int(n)
        if self._is_time_invariant() and n > 0:
            self.z = self._power(n) @ self.z
            self._after_steps(n)
        elif self.compiled:
            self._run_compiled(n)
        else:
            for _ in range(int(n)):
                self.step()
        return self.outputs()

    def drive(self, steps_per_cycle: int | ArrayLike, throttle: ArrayLike, torque: ArrayLike,
              engine_map, every: int = 1) -> tuple[Outputs, int]:
        """
        Advance len(throttle) cycles of held inputs; return (Outputs, cycles done).

        steps_per_cycle: physics steps of each cycle (a number, or one a
        cycle; a cycle may have none). Cycle c holds Mg = throttle[c]·
        T_full(φ1') through engine_map where throttle[c] is a number, else
        the constant torque[c] (NaN throttle): what Runtime.advance does with
        one input a cycle, in one call. The Outputs are those at the end of
        every `every`-th cycle. It stops after the first cycle that ends with
        a non-finite state.
        """
        throttle = np.asarray(throttle, dtype=float)
        torque = np.asarray(torque, dtype=float)
        cycles, every = len(throttle), int(every)
        if np.ndim(steps_per_cycle) == 0:
            steps = None
            ends = int(steps_per_cycle) * np.arange(1, cycles + 1, dtype=np.int64)
            bad = int(steps_per_cycle) < 0
        else:
            steps = np.asarray(steps_per_cycle, dtype=np.int64)
            ends = np.cumsum(steps)
            bad = steps.shape != throttle.shape or bool(np.any(steps < 0))
        if torque.shape != throttle.shape or every < 1 or bad:
            raise ValueError('drive: throttle, torque (and steps) must be equally long, '
                             f'steps >= 0 and every >= 1 (got {every})')
        start_steps = self._steps
        is_throttle = ~np.isnan(throttle)
        zs = np.empty((cycles, STATE_SIZE))      # the rows past a fault are never read
        # A constant-torque cycle of the paper's case (fixed ωe, a load that does not
        # depend on speed) steps exactly, by matrix powers, as advance() does it.
        exact_cycles = (self._params.excitation_order == 0.0 and not self.load.depends_on_speed
                        and not np.all(is_throttle))
        if (self._kernel is not None and not exact_cycles
                and self._kernel.supports_map(engine_map, self.load)):
            self._kernel.set_map(engine_map)
            cycles_done = self._run_compiled(ends, zs, 0, is_throttle.astype(np.int8),
                                             np.where(is_throttle, throttle, torque))
            last = cycles_done - 1
            if last >= 0:
                self.engine = (ThrottleTorque(float(throttle[last]), engine_map)
                               if is_throttle[last] else ConstantTorque(float(torque[last])))
        else:
            cycles_done = 0
            for c in range(cycles):
                if is_throttle[c]:
                    self.set_engine(ThrottleTorque(float(throttle[c]), engine_map))
                else:
                    self.set_mean_torque(float(torque[c]))
                self.advance(int(steps[c]) if steps is not None else int(steps_per_cycle))
                zs[c] = self.z
                cycles_done += 1
                if not self.is_finite():
                    break
        rows = np.arange(every - 1, cycles_done, every)
        times = self._time_origin + self.h * (start_steps + ends[rows])
        return outputs(self._params, zs[rows], times), cycles_done

    def _run_compiled(self, ends, out=None, every=1, modes=None, values=None):
        """
        Run cycles ending at steps `ends` in the kernel; return the cycles done.

        Without modes, one cycle of the engine in force (ends: a step count).
        """
        k = self._kernel
        if modes is None:
            # A one-cycle schedule: the kernel sets Mg at the start as a bulk drive
            # does, so a drive cycle by cycle and one in bulk are the same bits.
            k.set_engine(self.engine)
            k.end[0] = ends
            modes, values, ends = k.mode, k.value, k.end
        k.set_load(self.load)
        if not (self.z.flags.c_contiguous and self.z.flags.writeable):
            self.z = np.array(self.z)
        p = self._params
        done, _ = k.advance(self.z, self.step_matrices(), p.excitation_order,
                            p.excitation_amplitude, self._phase_offset, p.absorber_enabled,
                            self._steps, ends, out, every, modes, values)
        self._steps += int(ends[done - 1]) if done else 0
        self.time = self._time_origin + self._steps * self.h
        return done

    def run(self, n: int, every: int = 1) -> Outputs:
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
        elif self.compiled and count:
            start = self._steps
            self._run_compiled(n, zs, every)
            times[:] = self._time_origin + self.h * (start + every * np.arange(1, count + 1))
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

    def _after_steps(self, n):
        self._steps += n
        # Time from a step count, so an hour-long run accumulates no rounding.
        self.time = self._time_origin + self._steps * self.h
        if not self._params.absorber_enabled:
            self._align_absorber()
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

    def _refresh_load(self):
        """Evaluate Mg and the load at the present speeds (those that depend on them)."""
        if self.engine.depends_on_speed:
            self.z[_MEAN] = self.engine.torque(self.z[1])
        if self.load.depends_on_speed:
            self.z[_LOAD] = self.load.torque(self.z[3])


def _powers(matrix, count):
    """Stack of matrix**1 .. matrix**count, shape (count, n, n)."""
    out = np.empty((count,) + matrix.shape)
    out[0] = matrix
    for k in range(1, count):
        out[k] = matrix @ out[k - 1]
    return out
