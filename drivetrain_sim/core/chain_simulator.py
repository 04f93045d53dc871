"""
Stepping any described chain (elements.assembly), engine orders and loads.

The Simulator of a Description: z = (q1, q1', …, qn, qn', Mg, Tload), one
step by chain_step (exponential collocation: the linear part exact, the
state-dependent torques of the orders, the engine map and the road load at
fourth order), many steps a call in the compiled chain kernel where it is
built (kernel.ChainKernel), the Python step the reference it is held to.
The paper's three-mass car keeps its own Simulator (simulator.py), whose
6×6 kernel is measurably faster for it (docs/kernel.md); paper() describes
the same chain, and test/core/test_chain.py holds the two to 1e-12.
"""

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from . import chain_step, collocation, pendulum_step
from . import kernel as _compiled
from .elements.assembly import assemble, Assembly, Description
from .loads import ConstantTorque, ThrottleTorque
from .model import check_finite, check_positive


@dataclass(frozen=True)
class ChainOutputs:
    """
    Every inertia's angle and speed, every spring's torque, the engine and load torques.

    angles, speeds: (…, inertias) in Assembly.names order, rad and rad/s;
    torques, twists, twist_rates: (…, springs) in Assembly.spring_names
    order, N·m, rad, rad/s (twist = φ_a/ratio − φ_b).
    """

    time: np.ndarray
    names: tuple
    spring_names: tuple
    angles: np.ndarray
    speeds: np.ndarray
    torques: np.ndarray
    engine_torque: np.ndarray
    load_torque: np.ndarray
    twists: np.ndarray
    twist_rates: np.ndarray
    #: The pendulum absorbers' names, and (…, pendulums) of their swing φ (rad),
    #: its speed φ' (rad/s) and their reaction P on the host (N·m).
    pendulum_names: tuple = ()
    swings: np.ndarray = None
    swing_speeds: np.ndarray = None
    pendulum_torques: np.ndarray = None

    def swing(self, name):
        """Return the swing angle φ of the pendulum absorber `name`, rad."""
        return self.swings[..., self.pendulum_names.index(name)]

    def swing_speed(self, name):
        """Return the swing speed φ' of the pendulum absorber `name`, rad/s."""
        return self.swing_speeds[..., self.pendulum_names.index(name)]

    def pendulum_torque(self, name):
        """Return the reaction P of the pendulum absorber `name` on its host, N·m."""
        return self.pendulum_torques[..., self.pendulum_names.index(name)]

    def angle(self, name):
        """Return the angle of the inertia `name`."""
        return self.angles[..., self.names.index(name)]

    def speed(self, name):
        """Return the speed of the inertia `name`."""
        return self.speeds[..., self.names.index(name)]

    def torque(self, name):
        """Return the torque in the spring of element `name`."""
        return self.torques[..., self.spring_names.index(name)]


class ChainSimulator:
    """
    State and stepping of a described chain.

    step: the physics step h, s. load: what resists the load inertia
    (torque(speed) of its own speed; ConstantTorque by default, zero); the
    engine: torque(speed) of the engine inertia's speed (set_engine).
    compiled: None uses the compiled kernel where available, False steps in
    Python (the reference), True requires the kernel.
    """

    def __init__(self, description: Description | Assembly, step=5e-4, load=None,
                 compiled=None):
        """Start at rest, crank angle 0; see steady_start()."""
        check_positive('step', step)
        if compiled is None:
            compiled = _compiled.available()
        elif compiled and not _compiled.available():
            raise RuntimeError(_compiled.status())
        self._kernel = _compiled.ChainKernel() if compiled else None
        self.h = float(step)
        self.load = load if load is not None else ConstantTorque(0.0)
        self.engine = ConstantTorque(0.0)
        self._set_assembly(description)
        self.crank_offset = 0.0
        self._time_origin = 0.0
        self._steps = 0
        self.time = 0.0
        self.z = np.zeros(2 * self.assembly.size + 2)
        #: The pendulum absorbers' states, (φ, φ') a row (Assembly.pendulums order).
        self.w = np.zeros((len(self.assembly.pendulums), 2))
        self._refresh()

    def _set_assembly(self, description):
        a = description if isinstance(description, Assembly) else assemble(description)
        self.assembly = a
        self._a, self._b = a.state_matrix()
        self._matrices = None
        self._pendulum_matrices = None
        self.engine_at = a.coordinate_of(a.engine)
        self.load_at = a.coordinate_of(a.load)

    @property
    def description(self) -> Description:
        """Return the Description in force."""
        return self.assembly.description

    def set_description(self, description: Description) -> None:
        """Change quantities from the next step on (the same elements; angles stay)."""
        old = self.assembly
        self._set_assembly(description)
        if (self.assembly.names != old.names or self.assembly.coordinates != old.coordinates
                or len(self.assembly.pendulums) != len(old.pendulums)):
            self._set_assembly(old)
            raise ValueError('set_description: the elements must stay the same '
                             '(only their quantities can change while running)')
        self._refresh()

    def set_engine(self, engine):
        """Take Mg from engine.torque(ω) from the next step on."""
        self.engine = engine
        self._refresh()

    def set_mean_torque(self, torque):
        """Set a constant Mg, N·m."""
        self.set_engine(ConstantTorque(torque))

    def set_load(self, load):
        """Replace the load model from the next step on."""
        self.load = load
        self._refresh()

    # -- state -----------------------------------------------------------
    def steady_start(self, speed: float = 0.0, mean_torque: float | None = None) -> None:
        """
        Put the chain in rigid rotation at engine speed `speed`, twisted by Mg, t = 0.

        The springs carry the mean torque (Mg at the engine, the torque that
        balances it at the load, the load inertia's angle 0), as the paper's
        start does for its chain; the crank angle is 0. The state is
        Mg·(per N·m) + speed·(per rad/s) of start_directions(), the sum an
        FMU of the chain computes in C: the two starts are the same floats.
        """
        check_finite('speed', speed)
        mg = self.engine.torque(speed) if mean_torque is None else mean_torque
        per_torque, per_speed = self.start_directions()
        x = mg * per_torque + speed * per_speed
        self.z[:-2] = x
        ce, fe = self.engine_at
        self.crank_offset = -fe * x[2 * ce]
        self.w[:] = 0.0
        self._set_time(0.0)
        self._refresh()

    def start_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the steady start's state x (2n,) per N·m of Mg and per rad/s (linear in both).

        Per N·m: the twists of K·q = Mg at the engine and the balancing
        torque at the load (least squares: K is singular by the rigid
        mode), the load inertia's angle 0, at rest. Per rad/s: the rigid
        mode, untwisted, scaled to 1 rad/s at the engine.
        """
        a = self.assembly
        cached = getattr(self, '_start_directions', None)
        if cached is not None and cached[0] is a:
            return cached[1]
        rigid = _rigid_mode(a)
        n = a.size
        (ce, fe), (cl, fl) = self.engine_at, self.load_at
        te, tl = np.zeros(n), np.zeros(n)
        te[ce], tl[cl] = fe, fl
        force = te - tl * ((rigid @ te) / (rigid @ tl))
        q = np.linalg.lstsq(a.stiffness, force, rcond=None)[0]
        q = q - rigid * (q[cl] / rigid[cl])
        per_torque, per_speed = np.zeros(2 * n), np.zeros(2 * n)
        per_torque[0::2] = q
        per_speed[1::2] = rigid * (1.0 / (fe * rigid[ce]))
        self._start_directions = (a, (per_torque, per_speed))
        return per_torque, per_speed

    def set_state(self, x: ArrayLike, crank_angle: float = 0.0, time: float = 0.0,
                  pendulums: ArrayLike | None = None) -> None:
        """Set x = (q1, q1', …), the crank angle and the pendulums' (φ, φ') (None: kept)."""
        x = np.asarray(x, float)
        if x.shape != (2 * self.assembly.size,) or not np.all(np.isfinite(x)):
            raise ValueError(f'state must be {2 * self.assembly.size} finite numbers')
        if pendulums is not None:
            w = np.asarray(pendulums, float)
            if w.shape != self.w.shape or not np.all(np.isfinite(w)):
                raise ValueError(f'pendulums must be {self.w.shape} finite numbers')
            self.w[:] = w
        self.z[:-2] = x
        ce, fe = self.engine_at
        self.crank_offset = crank_angle - fe * x[2 * ce]
        self._set_time(time)
        self._refresh()

    def is_finite(self) -> bool:
        """Tell whether every state is a finite number."""
        # The arrays' own all(): np.all's dispatch costs more than a node cycle's check.
        return bool(np.isfinite(self.z).all() and np.isfinite(self.w).all())

    def _set_time(self, time):
        self._time_origin = float(time)
        self._steps = 0
        self.time = self._time_origin

    def _refresh(self):
        n2 = len(self.z) - 2
        ce, fe = self.engine_at
        cl, fl = self.load_at
        self.z[n2] = self.engine.torque(fe * self.z[2 * ce + 1])
        self.z[n2 + 1] = self.load.torque(fl * self.z[2 * cl + 1])

    # -- stepping --------------------------------------------------------
    def step_matrices(self):
        """Return the collocation.StepMatrices of the chain at h (cached)."""
        if self._matrices is None:
            self._matrices = collocation.step_matrices_of(self._a, self._b, self.h)
        return self._matrices

    def pendulum_matrices(self):
        """Return the pendulum_step.PendulumMatrices of the chain at h (cached)."""
        if self._pendulum_matrices is None:
            self._pendulum_matrices = pendulum_step.pendulum_matrices(
                self.assembly, self._a, self.h)
        return self._pendulum_matrices

    def torques(self):
        """Return the ChainTorques in force."""
        return chain_step.ChainTorques(self.engine, self.load, self.description.orders,
                                       self.crank_offset, self.engine_at, self.load_at)

    @property
    def compiled(self) -> bool:
        """Tell whether the chain steps in the compiled kernel now."""
        return self._fits and self._kernel.supports(self.engine, self.load)

    @property
    def _fits(self):
        """Tell whether the kernel is there and takes a chain this long (else: Python)."""
        return (self._kernel is not None
                and len(self.z) - 2 <= _compiled.CHAIN_MAX_STATES
                and len(self.assembly.pendulums) <= _compiled.MAX_PENDULUMS)

    def step(self):
        """Advance one physics step h in Python (the reference)."""
        if self.assembly.pendulums:
            self.z, self.w = pendulum_step.step(self.z, self.w, self.step_matrices(),
                                                self.pendulum_matrices(), self.torques())
        else:
            self.z = chain_step.step(self.z, self.step_matrices(), self.torques())
        self._steps += 1
        self.time = self._time_origin + self._steps * self.h

    def advance(self, n: int) -> ChainOutputs:
        """Advance n steps; return the final state's outputs."""
        n = int(n)
        if self.compiled:
            self._run_compiled(np.array([n], np.int64), None, 1)
        else:
            for _ in range(n):
                self.step()
        return self.outputs()

    def run(self, n: int, every: int = 1) -> ChainOutputs:
        """Advance n steps; return the outputs at every `every`-th step (not the start)."""
        n, every = int(n), int(every)
        if n % every:
            raise ValueError(f'n = {n} must be a multiple of every = {every}')
        count = n // every
        zs = np.empty((count, len(self.z)))
        ws = np.empty((count,) + self.w.shape)
        start = self._steps
        if self.compiled and count:
            self._run_compiled(np.array([n], np.int64), zs, every, wout=ws)
        else:
            for k in range(count):
                for _ in range(every):
                    self.step()
                zs[k] = self.z
                ws[k] = self.w
        times = self._time_origin + self.h * (start + every * np.arange(1, count + 1))
        return self.outputs_of(zs, times, ws)

    def drive(self, steps_per_cycle, throttle, torque, engine_map, every=1):
        """
        Advance len(throttle) cycles of held inputs; return (outputs, cycles done).

        As Simulator.drive: cycle c holds Mg = throttle[c]·T_full(ω) where
        throttle[c] is a number, else the constant torque[c]; the outputs at
        the end of every `every`-th cycle; it stops after a non-finite cycle.
        """
        throttle = np.asarray(throttle, float)
        torque = np.asarray(torque, float)
        cycles, every = len(throttle), int(every)
        steps = (np.full(cycles, int(steps_per_cycle), np.int64)
                 if np.ndim(steps_per_cycle) == 0 else np.asarray(steps_per_cycle, np.int64))
        if (steps.shape != throttle.shape or torque.shape != throttle.shape or every < 1
                or np.any(steps < 0)):
            raise ValueError('drive: throttle, torque (and steps) must be equally long, '
                             f'steps >= 0 and every >= 1 (got {every})')
        ends = np.cumsum(steps)
        start = self._steps
        is_throttle = ~np.isnan(throttle)
        zs = np.empty((cycles, len(self.z)))
        ws = np.empty((cycles,) + self.w.shape)
        if self._fits and _compiled.Kernel.supports_map(engine_map, self.load):
            self._kernel.set_map(engine_map)
            done = self._run_compiled(ends, zs, 0, is_throttle.astype(np.int8),
                                      np.where(is_throttle, throttle, torque), wout=ws)
            if done:
                last = done - 1
                self.engine = (ThrottleTorque(float(throttle[last]), engine_map)
                               if is_throttle[last] else ConstantTorque(float(torque[last])))
        else:
            done = 0
            for c in range(cycles):
                self.set_engine(ThrottleTorque(float(throttle[c]), engine_map)
                                if is_throttle[c] else ConstantTorque(float(torque[c])))
                for _ in range(int(steps[c])):
                    self.step()
                zs[c] = self.z
                ws[c] = self.w
                done += 1
                if not self.is_finite():
                    break
        rows = np.arange(every - 1, done, every)
        times = self._time_origin + self.h * (start + ends[rows])
        return self.outputs_of(zs[rows], times, ws[rows]), done

    def _run_compiled(self, ends, out, every, modes=None, values=None, wout=None):
        k = self._kernel
        if modes is None:
            k.set_engine(self.engine)
            modes, values = k.mode, k.value
        k.set_load(self.load)
        if self.assembly.pendulums:
            done, _ = k.advance_pendulum_chain(
                self.z, self.w, self.step_matrices(), self.pendulum_matrices(),
                self.description.orders, self.crank_offset, self.engine_at, self.load_at,
                ends, out, wout, every, modes, values)
        else:
            done, _ = k.advance_chain(self.z, self.step_matrices(), self.description.orders,
                                      self.crank_offset, self.engine_at, self.load_at, ends,
                                      out, every, modes, values)
        self._steps += int(ends[done - 1]) if done else 0
        self.time = self._time_origin + self._steps * self.h
        return done

    # -- outputs ---------------------------------------------------------
    def outputs(self) -> ChainOutputs:
        """Return the outputs of the present state."""
        return self.outputs_of(self.z, self.time, self.w)

    def outputs_of(self, z, time, w=None) -> ChainOutputs:
        """
        Return the outputs of a state (2n+2,) or a sequence of them (m, 2n+2).

        w: the pendulums' states with them, (…, pendulums, 2) (None: at rest).
        """
        a = self.assembly
        z = np.asarray(z)
        angles, speeds, twists, rates, torques, engine_torque = linear_outputs(
            a, self.torques(), z)
        pendulums = self._pendulum_outputs(z, w, engine_torque)
        return ChainOutputs(time=np.asarray(time, float), names=a.names,
                            spring_names=a.spring_names, angles=angles, speeds=speeds,
                            torques=torques, engine_torque=engine_torque,
                            load_torque=z[..., -1], twists=twists, twist_rates=rates,
                            **pendulums)

    def _pendulum_outputs(self, z, w, engine_torque):
        """Return the pendulums' swings, their speeds and reactions P (the hosts' θ'' exact)."""
        a = self.assembly
        shape = z.shape[:-1] + (len(a.pendulums),)
        w = np.zeros(shape + (2,)) if w is None else np.asarray(w, float).reshape(shape + (2,))
        if not a.pendulums:
            return dict(pendulum_names=(), swings=w[..., 0], swing_speeds=w[..., 1],
                        pendulum_torques=np.zeros(shape))
        pm = self.pendulum_matrices()
        x = z[..., :-2].reshape(-1, z.shape[-1] - 2)
        u = np.stack([np.ravel(engine_torque), -np.ravel(z[..., -1])], axis=-1)
        rest = (x @ self._a.T + u @ self._b.T)[:, 1::2]
        flat = w.reshape(-1, len(a.pendulums), 2)
        speeds = np.column_stack([f * x[:, 2 * c + 1] for _, c, f in a.pendulums])
        reactions = pendulum_step.reactions_of(pm, rest, speeds, flat)
        return dict(pendulum_names=tuple(e.name for e in pm.elements), swings=w[..., 0],
                    swing_speeds=w[..., 1], pendulum_torques=reactions.reshape(shape))


def linear_outputs(a: Assembly, torques, z):
    """
    Return the outputs of states z (…, 2n+2) that the linear chain fixes.

    (angles, speeds, twists, twist rates, spring torques, engine torque):
    the inertias' motion from the coordinates, every spring's torque as
    stiffness·twist + damping·twist rate (a lash's is the caller's), and Te
    as Mg plus the orders' excitation (torques: the chain's ChainTorques).
    """
    q, v = z[..., 0:-2:2], z[..., 1:-2:2]
    angles, speeds = q @ a.transform.T, v @ a.transform.T
    twists, rates = q @ a.twists.T, v @ a.twists.T
    springs = twists * a.spring_stiffness + rates * a.spring_damping
    mean = z[..., -2]
    engine_torque = mean + torques.excitation_many(angles[..., a.engine], speeds[..., a.engine],
                                                   mean)
    return angles, speeds, twists, rates, springs, engine_torque


def _rigid_mode(a: Assembly) -> np.ndarray:
    """Return the rigid-body motion of the coordinates (every twist zero), largest entry 1."""
    _, s, vt = np.linalg.svd(a.twists) if len(a.twists) else (None, None, np.eye(1))
    mode = vt[-1]
    return mode / mode[np.argmax(np.abs(mode))] if math.isfinite(mode.sum()) else mode
