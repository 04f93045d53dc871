"""
Stepping a chain with clutches, backlash and gearboxes at a fixed step, mode by mode.

Each mode (hybrid_modes) is linear, so a step inside one is the chain's
exponential collocation (chain_step: the linear part exact, the engine,
the load and the slipping clutches' friction torques by two Gauss points
at fourth order), with the mode's constant forces as constant inputs. At
the step's end every switching element is checked against its mode:

- a backlash's branch is a function of its twist and twist rate
  (elasto_backlash.ElastoBacklash.branch);
- a slipping clutch whose slip speed changed sign sticks if the torque that
  keeps it stuck is within its static limit, else slips the other way;
- a stuck clutch whose holding torque passes the static limit breaks away
  (its sign the direction of slip).

If nothing changed the step stands. Else it is done again as SUBSTEPS equal
substeps (their step matrices cached per mode, like the step's): after the
substep where the mode changes, the crossing is located by the line
through its guard function at the substep's two ends, the state taken back
along the old mode's motion to the crossing (to first order), mapped into
the new mode (hybrid_modes.Mode.project: the momentum Pᵀ·M_f·q_f' is kept,
so a sticking clutch or a synchronizing gear conserves it, and the angles
are kept through the offsets r) and taken forward along the new mode's
motion for the rest of the substep. The work per step is bounded (at most
1 + SUBSTEPS collocation steps, no event search); the error of a switch is
second order in the substep (docs/model.md, "Clutch, backlash, gearbox").

Pendulum absorbers (elements.pendulum) are stepped with the mode as on a
chain (pendulum_step.advance: their reactions at the Gauss points on the
mode coordinate of their host, their swings by RK4 sub-steps); their swing
states are their own, kept through a switch (docs/model.md, "With a
pendulum absorber").

A mode whose clutches are stuck, open or of a flat friction table steps in
the compiled chain kernel, many steps a call (_compiled_block), across a
drive's cycles with the first clutch's engagement of each (its torque a
held state of the kernel), a switching step's substeps likewise
(_substep_block); a node's cycle of a few steps (run(2, every=2)) in a short
block whose guards are read off the kernel's rows by cached linear maps
(benchmarks/README.md, case H); compiled=False keeps every step in Python,
the reference it is held to (test/core/test_hybrid_kernel.py,
test_hybrid_schedule.py).
No ROS.
"""

from dataclasses import dataclass, fields, replace

import numpy as np

from . import pendulum_step
from . import kernel as _compiled
from .chain_simulator import ChainOutputs, ChainSimulator, linear_outputs
from .hybrid_compiled import CompiledModes
from .collocation import ITERATIONS, NODES
from .elements.assembly import Description
from .elements.gearbox import Gearbox
from . import hybrid_modes as H
from .elements.pendulum import PendulumAbsorber
from .loads import ConstantTorque, ThrottleTorque

#: Substeps a step with a switch is done again in.
SUBSTEPS = 8
STUCK, FORWARD, BACKWARD = H.STUCK, H.FORWARD, H.BACKWARD
#: Modes (their matrices) by (chain signature, mode key), shared by the simulators of
#: equal chains (a sweep's runs, a re-run): a mode's exponentials are built once.
_SHARED_MODES = {}
_SHARED_LIMIT = 4096


def has_switching(d: Description) -> bool:
    """Tell whether a Description holds a clutch, backlash or a gearbox (HybridSimulator)."""
    return any(e.piecewise() for e in d.elements)


def simulator_for(description, step=5e-4, load=None, compiled=None):
    """Return a Description's simulator: HybridSimulator if it switches, else ChainSimulator."""
    cls = HybridSimulator if has_switching(description) else ChainSimulator
    return cls(description, step=step, load=load, compiled=compiled)


@dataclass(frozen=True)
class HybridOutputs(ChainOutputs):
    """
    ChainOutputs plus each clutch's state, slip speed, torque and slip energy.

    clutch_names: the clutches; clutch_state: (…, clutches) 0 stuck, ±1
    slipping forward/backward; slip_speed: φa' − φb', rad/s; clutch_torque:
    from a to b, N·m; slip_energy: dissipated since the start, J.
    """

    clutch_names: tuple = ()
    clutch_state: np.ndarray = None
    slip_speed: np.ndarray = None
    clutch_torque: np.ndarray = None
    slip_energy: np.ndarray = None


class HybridSimulator(CompiledModes, ChainSimulator):
    """
    A ChainSimulator of a chain with switching elements (Python; the fine state in z).

    z = (q_f, q_f', Mg, Tload) in the fine coordinates (hybrid_modes.Fine):
    every clutch's and gearbox's two sides their own coordinates.
    """

    def __init__(self, description, step=5e-4, load=None, compiled=None):
        """
        Start at rest; see ChainSimulator.

        compiled: None steps the modes the kernel takes in it where it is
        built (_compiled_step), False in Python only (the reference), True
        requires the kernel.
        """
        self.slip_energy = None
        super().__init__(description, step=step, load=load, compiled=False)
        #: The pendulum absorbers' states, (φ, φ') a row (self.hosts order), and their
        #: reactions P on the hosts now (N·m).
        self.w = np.zeros((len(self.hosts), 2))
        self.reaction = np.zeros(len(self.hosts))
        if compiled is None:
            compiled = _compiled.available()
        elif compiled and not _compiled.available():
            raise RuntimeError(_compiled.status())
        self._hybrid_kernel = _compiled.ChainKernel() if compiled else None
        self._segment = None
        self.compiled_steps = 0
        #: A switching step's try and substeps in the kernel where the mode allows (a
        #: Python collocation step costs 0.3 ms, 0.8 ms with pendulums; a kernel call 20 us).
        self._compiled_substeps = bool(compiled)

    # -- the chain -------------------------------------------------------
    def _set_assembly(self, description):
        old = getattr(self, 'fine', None)
        if old is not None and _matrix_signature(description) == self._signature:
            # A pedal or a gear: the same fine chain with its clutches and gearboxes anew.
            f = replace(old, description=description, clutches=tuple(
                description.element(c.name) for c in old.clutches), gearboxes=tuple(
                description.element(g.name) for g in old.gearboxes))
        else:
            f = H.fine(description)
        self.fine = f
        self.assembly = _FineAssembly(f)
        self.engine_at, self.load_at = f.engine, f.load
        #: The pendulum absorbers: (element, fine coordinate, factor) of each host.
        self.hosts = self.assembly.pendulums
        # The modes' matrices hold no clutch torque, engagement or gear choice: a
        # pedal or a gear change keeps them.
        signature = _matrix_signature(description)
        if signature != getattr(self, '_signature', None):
            self._modes = {}
        self._signature = signature
        self._generalized_cache = None
        self._clutch_rows = H.clutch_rows(f)
        #: The clutches' slip speed rows w (clutches × fine coordinates), w·q_f'.
        self._slip_rows = np.array([w for _, w in self._clutch_rows]).reshape(-1, f.size)
        self._lash_rows = f.twists[list(f.lashes)] if f.lashes else np.zeros((0, f.size))
        if self.slip_energy is None or len(self.slip_energy) != len(f.clutches):
            self.slip_energy = np.zeros(len(f.clutches))
        # Each clutch's and gearbox's driver field and place among the couplings (where
        # hybrid_modes finds them): set_driver's and _set_driver's elements without a
        # search by name.
        driver = {c.name: 'engagement' for c in f.clutches}
        driver.update({g.name: 'gear' for g in f.gearboxes})
        self._driver_at = {e.name: (driver[e.name], i) for i, e in enumerate(description.couplings)
                           if e.name in driver}
        self._key = None

    def set_description(self, description):
        """Change quantities, engagement or gears from the next step on (a gear: synchronized)."""
        if self._driver_only(description):
            # As drive() puts a cycle's engagement or gear in force, so that a node's
            # cycle-by-cycle run and its bulk re-run step the same arithmetic.
            self._set_driver(description)
            return
        old = self.fine
        f = H.fine(description) if _matrix_signature(description) != self._signature else old
        if f.names != old.names or f.coordinates != old.coordinates or len(
                f.clutches) != len(old.clutches):
            raise ValueError('set_description: the elements must stay the same '
                             '(only their quantities can change while running)')
        key = self._key
        self._set_assembly(description)
        if key is not None:
            gears = tuple(g.gear for g in self.fine.gearboxes)
            self._enter((key[0], key[1], gears), 0.0)
        self._refresh()

    def set_driver(self, changes):
        """
        Put {'clutch.engagement': e, 'gearbox.gear': g} in force from the next step on.

        As set_description(description.with_values(changes)), which a node's
        cycle does with the driver's inputs, without its element-by-element
        comparison (only driver fields change), and nothing at all where
        each value is in force already: a node's pedal held still (idling
        released, or stuck at 1) costs no new Description a cycle, and the
        steps are the same either way (_set_driver keeps the mode and the
        state as they were).
        """
        d = self.description
        couplings = list(d.couplings)
        changed = False
        for full, value in changes.items():
            name, _, key = full.rpartition('.')
            at = self._driver_at.get(name)
            if at is None or at[0] != key:
                raise ValueError(f'set_driver: {full} is not a clutch engagement or a gear '
                                 '(set_description changes the other quantities)')
            if getattr(couplings[at[1]], key) != value:
                # As Description.with_values: the element's own check of the quantity.
                couplings[at[1]] = couplings[at[1]].with_values(**{key: value})
                changed = True
        if changed:
            self._set_driver(replace(d, couplings=tuple(couplings)))

    def set_engagement(self, clutch, engagement):
        """Set a clutch's engagement 0..1 (the pedal) from the next step on."""
        self._set_driver(self.description.with_values({f'{clutch}.engagement': engagement}))

    def set_gear(self, gearbox, gear):
        """Select a gear (0: neutral) from the next step on; the motion is synchronized."""
        self._set_driver(self.description.with_values({f'{gearbox}.gear': gear}))

    def _driver_only(self, description):
        """Tell whether description differs from ours in engagements and gears alone."""
        f = self.fine
        if not (f.clutches or f.gearboxes):
            return False
        old = self.description
        if not isinstance(description, Description) or (
                description.engine, description.load) != (old.engine, old.load):
            return False
        driver = {c.name: 'engagement' for c in f.clutches}
        driver.update({g.name: 'gear' for g in f.gearboxes})
        # Element by element (as with_values of the engagements and gears, then ==,
        # without building it): a clutch or gearbox may differ in its driver field alone.
        for mine, theirs in ((old.inertias, description.inertias),
                             (old.couplings, description.couplings),
                             (old.absorbers, description.absorbers),
                             (old.orders, description.orders)):
            if len(mine) != len(theirs):
                return False
            for a, b in zip(mine, theirs):
                if a is b:
                    continue
                key = driver.get(a.name)
                if key is None or type(a) is not type(b):
                    if a != b:
                        return False
                elif any(getattr(a, n) != getattr(b, n) for n in _field_names(type(a))
                         if n != key):
                    return False
        return True

    def _set_driver(self, description):
        """
        set_description() for new engagements or gears only: no matrix changes.

        The modes' matrices hold neither (_matrix_signature), so the fine
        chain, its rows and the modes stay; the mode is entered anew only if
        the gears changed it (an engagement changes the clutch torques, which
        the compiled segments take as their constant column).
        """
        old = self.fine
        # A copy with its three fields anew (replace() would check and rebuild it whole).
        fine = _shallow_copy(old)
        object.__setattr__(fine, 'description', description)
        object.__setattr__(fine, 'clutches', tuple(self._driver_element(description, c.name)
                                                   for c in old.clutches))
        object.__setattr__(fine, 'gearboxes', tuple(self._driver_element(description, g.name)
                                                    for g in old.gearboxes))
        self.fine = fine
        assembly = _shallow_copy(self.assembly)
        assembly.description = description
        self.assembly = assembly
        key = self._key
        if key is not None:
            gears = tuple(g.gear for g in self.fine.gearboxes)
            if gears == key[2]:
                return      # the state is as it was: its Mg and Tload stand
            self._enter((key[0], key[1], gears), 0.0)
        self._refresh()

    def _driver_element(self, description, name):
        """Return the clutch or gearbox `name` of description (one of ours but for its driver)."""
        place = self._driver_at[name][1]
        if place < len(description.couplings):
            e = description.couplings[place]
            if e.name == name:
                return e
        return description.element(name)

    @property
    def compiled(self):
        """Tell whether it steps compiled: never (the Python reference)."""
        return False

    @property
    def _fits(self):
        return False

    def mode(self, key):
        """Return the hybrid_modes.Mode of a key (cached, and shared by equal chains)."""
        m = self._modes.get(key)
        if m is None:
            shared = (self._signature, key)
            m = _SHARED_MODES.get(shared)
            if m is None:
                m = H.build(self.fine, key)
                if len(_SHARED_MODES) >= _SHARED_LIMIT:
                    _SHARED_MODES.pop(next(iter(_SHARED_MODES)))
                _SHARED_MODES[shared] = m
            self._modes[key] = m
        return m

    # -- state -----------------------------------------------------------
    def steady_start(self, speed=0.0, mean_torque=None):
        """
        Put the chain in rigid rotation at engine speed `speed`, twisted by Mg, t = 0.

        As ChainSimulator.steady_start on the linearization (clutches stuck,
        backlash in contact, the gears selected; neutral gears and the gap
        are then entered from that state). With a clutch released
        (engagement 0) it is a launch's start instead (launch_start).
        """
        d = self.description
        if any(c.engagement == 0.0 for c in self.fine.clutches):
            self.launch_start(speed)
            return
        lin = Description(d.inertias, tuple(_linear(c) for c in d.couplings), d.absorbers,
                          d.orders, d.engine, d.load)
        rigid = ChainSimulator(lin, step=self.h, load=self.load, compiled=False)
        rigid.set_engine(self.engine)
        rigid.steady_start(speed, mean_torque)
        a = rigid.assembly
        x = rigid.z[:-2]
        phi, omega = a.transform @ x[0::2], a.transform @ x[1::2]
        self._set_fine(phi, omega, time=0.0)
        self.crank_offset = rigid.crank_offset
        self._refresh()

    def launch_start(self, speed):
        """
        Put the engine's side of the released clutches at `speed`, the rest at rest, t = 0.

        Every inertia the engine reaches without crossing a released clutch
        (engagement 0) turns rigidly at the engine's speed (scaled by its
        gears), untwisted; every other stands still: a car waiting at idle.
        """
        f = self.fine
        d = self.description
        reach = {d.engine_inertia: 1.0}
        links = []
        for e in d.couplings + d.absorbers:
            if getattr(e, 'engagement', 1.0) == 0.0:
                continue
            ends = tuple(e.between) if hasattr(e, 'between') else (e.on, e.name)
            if isinstance(e, Gearbox):
                if e.gear:
                    links.append((ends, e.ratios[e.gear - 1]))
            else:
                # φb = φa/ratio untwisted (a spring behind its gear, an ideal gear).
                links.append((ends, getattr(e, 'ratio', 1.0)))
        grown = True
        while grown:
            grown = False
            for (a, b), ratio in links:
                if a in reach and b not in reach:
                    reach[b], grown = reach[a] / ratio, True
                elif b in reach and a not in reach:
                    reach[a], grown = reach[b] * ratio, True
        omega = np.array([speed * reach.get(n, 0.0) for n in f.names])
        self._set_fine(np.zeros(len(f.names)), omega, time=0.0)
        self.crank_offset = 0.0
        self._refresh()

    def set_state(self, x, crank_angle=0.0, time=0.0, pendulums=None):
        """Set the fine state x = (q_f1, q_f1', …), the crank angle, the swings; the mode."""
        super().set_state(x, crank_angle, time, pendulums)
        self._key = None
        self._classify_start()

    def _set_fine(self, phi, omega, time):
        f = self.fine
        self.w[:] = 0.0
        self.reaction[:] = 0.0
        rows = [f.names.index(c) for c in f.coordinates]
        factors = np.array([f.transform[r, i] for i, r in enumerate(rows)])
        self.z[:-2:2] = phi[rows] / factors
        self.z[1:-2:2] = omega[rows] / factors
        self._set_time(time)
        self._key = None
        self._classify_start()

    def _classify_start(self):
        """Find the mode of the present fine state (a clutch at w = 0 sticks if it holds)."""
        f = self.fine
        self.torques_now = self.torques()
        q, v = self.z[:-2:2], self.z[1:-2:2]
        states = []
        for i, c in enumerate(f.clutches):
            w = self._clutch_rows[i][1] @ v
            states.append(FORWARD if w > 0 else BACKWARD if w < 0 else STUCK)
        gears = tuple(g.gear for g in f.gearboxes)
        key = (tuple(states), self._branches(q, v), gears)
        # A clutch at w = 0: stuck unless its holding torque passes the static limit.
        for i, s in enumerate(states):
            if s == STUCK:
                tau = self._holding(key, i, q, v, self._inputs(q, v, key))
                c = f.clutches[i]
                if abs(tau) > c.static:
                    states[i] = FORWARD if tau > 0 else BACKWARD
        key = (tuple(states), key[1], gears)
        self._enter(key, 0.0)

    def _enter(self, key, _):
        """Make `key` the mode of the present fine state (projected: momentum kept)."""
        m = self.mode(key)
        f = self.fine
        q_f, v_f = self.z[:-2:2].copy(), self.z[1:-2:2].copy()
        q, v, r = m.project(q_f, v_f, f.mass)
        self._key, self._q, self._v, self._r = key, q, v, r
        self._force = m.constant_force(r)
        self._store()

    def _store(self):
        m = self.mode(self._key)
        self.z[:-2:2] = m.p @ self._q + self._r
        self.z[1:-2:2] = m.p @ self._v

    # -- torques ---------------------------------------------------------
    def _branches(self, q_f, v_f):
        f = self.fine
        return tuple(f.springs[i][0].branch(g @ q_f, g @ v_f)
                     for i, g in zip(f.lashes, self._lash_rows))

    def _inputs(self, q_f, v_f, key):
        """Return u = (Te, −Tload, τ of each clutch) at a fine state in mode `key`."""
        (ce, fe), (cl, fl) = self.engine_at, self.load_at
        mean = self.engine.torque(fe * v_f[ce])
        te = mean + self.torques_now.excitation(fe * q_f[ce], fe * v_f[ce], mean)
        return np.array([te, -self.load.torque(fl * v_f[cl])] + self._clutch_torques(v_f, key))

    def _clutch_torques(self, v_f, key):
        """Return each clutch's torque from a to b in mode key at fine speeds v_f (stuck: 0)."""
        u = []
        for c, state, (_, w_row) in zip(self.fine.clutches, key[0], self._clutch_rows):
            u.append(0.0 if state == STUCK else
                     state * abs(c.kinetic(w_row @ v_f)))
        return u

    def _fine_force(self, key, q_f, v_f, u):
        """Return the generalized force on q_f of mode key's springs and the inputs u."""
        m = self.mode(key)
        return (m.lash_force - m.fine_stiffness @ q_f - m.fine_damping @ v_f
                + self._generalized @ u)

    @property
    def _generalized(self):
        if self._generalized_cache is not None:
            return self._generalized_cache
        f = self.fine
        (ce, fe), (cl, fl) = f.engine, f.load
        e_col, l_col = np.zeros(f.size), np.zeros(f.size)
        e_col[ce], l_col[cl] = fe, fl
        self._generalized_cache = np.column_stack([e_col, l_col]
                                                  + [c for c, _ in self._clutch_rows])
        return self._generalized_cache

    def _holding(self, key, i, q_f, v_f, u, w=None):
        """
        Return the torque clutch i must pass to stay stuck in mode key (a to b, N·m).

        w: the pendulums' (φ, φ') at the state (None: self.w); each adds its
        reaction P = τ − m R² sin²φ·θ'' at its host (elements.pendulum), τ
        as a force, m R² sin²φ to the host's (diagonal) mass.
        """
        states = list(key[0])
        states[i] = FORWARD
        free = (tuple(states), key[1], key[2])
        m = self.mode(free)
        u = u.copy()
        u[2 + i] = 0.0
        force = self._fine_force(free, q_f, v_f, u)
        c_row, w_row = self._clutch_rows[i]
        wp = w_row @ m.p
        if not self.hosts:
            alpha = wp @ (m.mass_inverse @ (m.p.T @ force))
            beta = wp @ (m.mass_inverse @ (m.p.T @ c_row))
            return -alpha / beta
        w = self.w if w is None else w
        g, masses = m.p.T @ force, np.diag(m.mass).copy()
        mode_hosts = H.pendulum_hosts(m, self.hosts)
        for k, ((e, c, f), (_, j, factor)) in enumerate(zip(self.hosts, mode_hosts)):
            g[j] += factor * e.free_torque(w[k][0], w[k][1], f * v_f[c])
            masses[j] += factor * factor * e.host_inertia(w[k][0])
        return -(wp @ (g / masses)) / (wp @ ((m.p.T @ c_row) / masses))

    # -- stepping --------------------------------------------------------
    def step(self, python=False):
        """Advance one physics step h (see the module docstring); python: not compiled."""
        self.torques_now = self.torques()
        if self._key is None:
            self._classify_start()
        self._check_stuck()
        if not python and self._compiled_step():
            if self.hosts:
                return      # the block stored the state, its steps and time
            self._store()
            self._steps += 1
            self.time = self._time_origin + self._steps * self.h
            self._refresh()
            return
        saved = (self._key, self._q.copy(), self._v.copy(), self._r.copy(), self._force)
        energy = self.slip_energy.copy()
        q, v, spent, w = self._collocate(self._key, self._q, self._v, self._force, self.h,
                                         self.w)
        if self._switches(self._key, q, v, w) is None:
            self._q, self._v, self.w = q, v, w
            self.slip_energy = energy + spent
        else:
            self._key, self._q, self._v, self._r, self._force = saved
            self.slip_energy = energy
            self._substeps()
        self._store()
        self._steps += 1
        self.time = self._time_origin + self._steps * self.h
        self._refresh()

    def _check_stuck(self):
        """Break away a stuck clutch whose holding torque passes its limit now (engagement)."""
        key = self._key
        if STUCK not in key[0]:
            return
        q_f, v_f = self.z[:-2:2], self.z[1:-2:2]
        u = self._inputs(q_f, v_f, key)
        states = list(key[0])
        for i, s in enumerate(states):
            if s == STUCK:
                tau = self._holding(key, i, q_f, v_f, u)
                if abs(tau) > self.fine.clutches[i].static:
                    states[i] = FORWARD if tau > 0 else BACKWARD
        if tuple(states) != key[0]:
            self._enter((tuple(states), key[1], key[2]), 0.0)

    def _collocate(self, key, q, v, force, h, w):
        """
        One collocation step of h in mode key: (q, v, slip energy per clutch, w).

        w: the pendulums' (φ, φ') at the start; with pendulums the step is
        pendulum_step.advance's (their reactions at the Gauss points, their
        swings by RK4 sub-steps against the host's motion), as a chain's.
        """
        if self._compiled_substeps:
            got = self._collocate_compiled(key, q, v, force, h, w)
            if got is not None:
                return got
        m = self.mode(key)
        sm = m.step_matrices(h)
        x = np.empty(2 * m.size)
        x[0::2], x[1::2] = q, v
        p, r = m.p, self._r
        nv = m.inputs.shape[1]

        def inputs(s):
            return self._inputs(p @ s[0::2] + r, p @ s[1::2], key)

        def full(u):
            return np.concatenate([u, force])

        if self.hosts:
            pm = H.pendulum_matrices(m, self.hosts, m.a, h)

            def predict(acc):
                return np.array([full(inputs(_taylor(x, acc, c * h))) for c in NODES])

            out, w, stages, us = pendulum_step.advance(
                x, w, sm, pm, full(inputs(x)), lambda s: full(inputs(s)), predict)
            return out[0::2], out[1::2], self._spent(stages, us, p, nv, h), w
        u0 = inputs(x)
        acc = sm.a @ x + sm.b @ full(u0)
        us = []
        for c in NODES:
            tau = c * h
            s = x + x * 0.0
            s[0::2] = x[0::2] + x[1::2] * tau + 0.5 * acc[1::2] * tau * tau
            s[1::2] = x[1::2] + acc[1::2] * tau
            us.append(inputs(s))
        stages = None
        for _ in range(ITERATIONS):
            stages = [sm.stage_expm[i] @ x + sm.stage_weights[i, 0] @ full(us[0])
                      + sm.stage_weights[i, 1] @ full(us[1]) for i in range(2)]
            us = [inputs(s) for s in stages]
        out = sm.expm_h @ x + sm.weights[0] @ full(us[0]) + sm.weights[1] @ full(us[1])
        return out[0::2], out[1::2], self._spent(stages, us, p, nv, h), w

    def _spent(self, stages, us, p, nv, h):
        """Return the slip energy per clutch of a step: Gauss's rule on τ·w at its stages."""
        spent = np.zeros(len(self.fine.clutches))
        for s, u in zip(stages, us):
            w = np.array([w_row @ (p @ s[1::2]) for _, w_row in self._clutch_rows])
            spent += 0.5 * h * u[2:nv] * w if len(w) else 0.0
        return spent

    def _reaction_now(self):
        """Return the pendulums' reactions P at the present state (its mode's θ'' exact)."""
        m = self.mode(self._key)
        x = np.empty(2 * m.size)
        x[0::2], x[1::2] = self._q, self._v
        q_f, v_f = m.p @ self._q + self._r, m.p @ self._v
        acc = m.a @ x + m.b @ np.concatenate([self._inputs(q_f, v_f, self._key), self._force])
        pm = H.pendulum_matrices(m, self.hosts, m.a, self.h)
        speeds = [f * x[2 * c + 1] for c, f in zip(pm.coordinate, pm.factor)]
        return np.array(pendulum_step.host_accelerations(pm, self.w, speeds, acc[1::2])[1])

    def _switches(self, key, q, v, w=None):
        """Return the mode key the state (q, v; swings w) of mode key belongs in, or None."""
        m = self.mode(key)
        q_f, v_f = m.p @ q + self._r, m.p @ v
        branches = self._branches(q_f, v_f)
        states = list(key[0])
        u = None
        for i, (c, s) in enumerate(zip(self.fine.clutches, key[0])):
            slip = self._clutch_rows[i][1] @ v_f
            if s != STUCK and s * slip <= 0.0:
                # It stops slipping: it sticks if it can hold, else it slips back.
                u = self._inputs(q_f, v_f, key) if u is None else u
                tau = self._holding(key, i, q_f, v_f, u, w)
                states[i] = (STUCK if abs(tau) <= c.static
                             else FORWARD if tau > 0 else BACKWARD)
            elif s == STUCK:
                u = self._inputs(q_f, v_f, key) if u is None else u
                tau = self._holding(key, i, q_f, v_f, u, w)
                if abs(tau) > c.static:
                    states[i] = FORWARD if tau > 0 else BACKWARD
        new = (tuple(states), branches, key[2])
        return None if new == key else new

    def _guards(self, key, q, v, w=None):
        """Return every guard's value at (q, v; swings w) of mode key (signs flip at switches)."""
        m = self.mode(key)
        q_f, v_f = m.p @ q + self._r, m.p @ v
        values = []
        for i, g in zip(self.fine.lashes, self._lash_rows):
            e = self.fine.springs[i][0]
            t, rate = g @ q_f, g @ v_f
            half = 0.5 * e.lash
            td = e.damping * rate
            for side in (1, -1):
                tc = e.stiffness * (t - side * half)
                values += [side * t - half, side * (tc + td), side * (td - tc)]
        u = None
        for i, (c, s) in enumerate(zip(self.fine.clutches, key[0])):
            if s == STUCK:
                u = self._inputs(q_f, v_f, key) if u is None else u
                values.append(abs(self._holding(key, i, q_f, v_f, u, w)) - c.static)
            else:
                values.append(self._clutch_rows[i][1] @ v_f)
        return np.array(values)

    def _substeps(self):
        """Do the step again as SUBSTEPS substeps, switching where a guard crosses."""
        h = self.h / SUBSTEPS
        left = SUBSTEPS
        while left > 0:
            if self._compiled_substeps:
                # The substeps up to the one that switches in one kernel call.
                left -= self._substep_block(left, h)
                if left == 0:
                    break
            left -= 1
            key = self._key
            q0, v0, w0 = self._q, self._v, self.w
            q, v, spent, w = self._collocate(key, q0, v0, self._force, h, w0)
            self.slip_energy = self.slip_energy + spent
            new = self._switches(key, q, v, w)
            self._q, self._v, self.w = q, v, w
            if new is None:
                continue
            # The swings go on through the switch as stepped (their host's motion is
            # continuous there; only its acceleration jumps).
            g0, g1 = self._guards(key, q0, v0, w0), self._guards(key, q, v, w)
            crossing = (g0 * g1 < 0.0) & (g0 != g1)
            theta = np.min(g0[crossing] / (g0[crossing] - g1[crossing]), initial=1.0)
            self._switch(key, new, (1.0 - theta) * h)

    def _switch(self, key, new, late):
        """Enter mode new from mode key's state, `late` s after the crossing (first order)."""
        m = self.mode(key)
        x = np.empty(2 * m.size)
        x[0::2], x[1::2] = self._q, self._v
        q_f, v_f = m.p @ self._q + self._r, m.p @ self._v
        u = self._inputs(q_f, v_f, key)
        dx = m.a @ x + m.b @ np.concatenate([u, self._force])
        back_q, back_v = x[0::2] - late * dx[0::2], x[1::2] - late * dx[1::2]
        self._store_state(m, back_q, back_v)
        self._enter(new, 0.0)
        n = self.mode(new)
        y = np.empty(2 * n.size)
        y[0::2], y[1::2] = self._q, self._v
        q_f, v_f = n.p @ self._q + self._r, n.p @ self._v
        dy = n.a @ y + n.b @ np.concatenate([self._inputs(q_f, v_f, new), self._force])
        self._q, self._v = self._q + late * dy[0::2], self._v + late * dy[1::2]

    def _store_state(self, m, q, v):
        self.z[:-2:2] = m.p @ q + self._r
        self.z[1:-2:2] = m.p @ v

    # -- bulk ------------------------------------------------------------
    def run(self, n, every=1):
        """Advance n steps; return the outputs at every `every`-th step (HybridOutputs)."""
        n, every = int(n), int(every)
        if n % every:
            raise ValueError(f'n = {n} must be a multiple of every = {every}')
        if n == every:
            # One row (a node's cycle): the general path's arrays, built directly.
            self._advance(every)
            z = self.z.copy()[None]
            record = self._clutch_record()[None]
            w, reaction = self._pendulum_record()
            return self.outputs_of(z, np.array([self.time]), record, (w[None], reaction[None]))
        rows, times, extra, swings = [], [], [], []
        for _ in range(n // every):
            self._advance(every)
            rows.append(self.z.copy())
            times.append(self.time)
            extra.append(self._clutch_record())
            swings.append(self._pendulum_record())
        return self.outputs_of(np.array(rows).reshape(-1, len(self.z)), np.array(times),
                               np.array(extra).reshape(-1, 3, len(self.slip_energy)),
                               self._pendulum_rows(swings))

    def drive(self, steps_per_cycle, throttle, torque, engine_map, every=1, clutch=None,
              gear=None):
        """
        As ChainSimulator.drive, in Python (HybridOutputs, cycles done).

        clutch, gear: the first clutch's engagement and the first gearbox's
        gear of each cycle (None: as they are).
        """
        throttle, torque = np.asarray(throttle, float), np.asarray(torque, float)
        steps = (np.full(len(throttle), int(steps_per_cycle), np.int64)
                 if np.ndim(steps_per_cycle) == 0 else np.asarray(steps_per_cycle, np.int64))
        self._rows, self._times, self._extra, self._swings = [], [], [], []
        f = self.fine
        c, cycles = 0, len(throttle)
        clutch = None if clutch is None or not f.clutches else np.asarray(clutch, float)
        while c < cycles:
            if gear is not None and f.gearboxes:
                changes = {f'{f.gearboxes[0].name}.gear': int(gear[c])}
                if any(self._quantity(k) != v for k, v in changes.items()):
                    self._set_driver(self.description.with_values(changes))
            # The cycles up to the next change of the gear: one run (the engagement
            # changes inside it, cycle by cycle).
            end = c + 1
            while end < cycles and (gear is None or gear[end] == gear[c]):
                end += 1
            c = self._drive_run(c, end, steps, throttle, torque, engine_map, every, clutch)
            if c < end or not self.is_finite():
                break
        done = c
        rows, times, extra = self._rows, self._times, self._extra
        return self.outputs_of(np.array(rows).reshape(-1, len(self.z)), np.array(times),
                               np.array(extra).reshape(-1, 3, len(self.slip_energy)),
                               self._pendulum_rows(self._swings)), done

    def _drive_run(self, first, end, steps, throttle, torque, engine_map, every, clutch=None):
        """
        Drive cycles first…end−1 (no gear change); return the cycle reached.

        clutch: the first clutch's engagement of each cycle (None: as it is),
        set at each cycle's start; the compiled blocks take it cycle by cycle
        (_compiled_block's schedule) across the cycles of one mode.
        """
        ends = np.cumsum(steps[first:end])
        total = int(ends[-1]) if len(ends) else 0
        is_throttle = ~np.isnan(throttle[first:end])
        modes = is_throttle.astype(np.int8)
        values = np.where(is_throttle, throttle[first:end], torque[first:end])

        def engine(c):
            return (ThrottleTorque(float(throttle[c]), engine_map) if is_throttle[c - first]
                    else ConstantTorque(float(torque[c])))

        name = self.fine.clutches[0].name if clutch is not None else None

        def enter(c):
            """Put cycle c's engine and engagement in force."""
            self.set_engine(engine(c))
            if clutch is not None and self.fine.clutches[0].engagement != clutch[c]:
                self._set_driver(self.description.with_values({
                    f'{name}.engagement': float(clutch[c])}))

        def record(c):
            if (c + 1) % every == 0:
                self._rows.append(self.z.copy())
                self._times.append(self.time)
                self._extra.append(self._clutch_record())
                self._swings.append(self._pendulum_record())

        pos = 0
        for c in range(first, end):
            if ends[c - first] == 0:
                enter(c)
                record(c)
        while pos < total:
            cc = first + int(np.searchsorted(ends, pos, side='right'))
            enter(cc)
            start = self._steps
            rest = slice(cc - first, end - first)
            schedule = (ends[rest] - pos, modes[rest], values[rest], engine_map,
                        None if clutch is None else clutch[first:end][rest])
            good = self._compiled_block(total - pos, schedule)
            if good:
                fine, energies, torques, swings, reactions = self.block_rows
                kept = [int(ends[j]) - pos - 1 for j in range(cc - first, end - first)
                        if int(ends[j]) - pos - 1 < good and (first + j + 1) % every == 0]
                if kept:
                    records = self._records_of(fine[kept], energies[kept], torques[kept],
                                               swings[kept])
                    for row, kept_record in zip(kept, records):
                        self._rows.append(fine[row].copy())
                        self._times.append(self._time_origin + self.h * (start + row + 1))
                        self._extra.append(kept_record)
                        self._swings.append((swings[row], reactions[row]))
                pos += good
                # The engine and engagement of the block's last step's cycle in force (the
                # block ran its cycles' own from the schedule).
                enter(first + int(np.searchsorted(ends, pos, side='left')))
                if not self.is_finite():
                    return first + int(np.searchsorted(ends, pos, side='left'))
                if pos >= total:
                    break
                if self.block_boundary:
                    continue        # the next cycle's engagement: its own block
                cc = first + int(np.searchsorted(ends, pos, side='right'))
                enter(cc)
            self.step(python=good > 0)
            pos += 1
            if pos == ends[cc - first]:
                record(cc)
            if not self.is_finite():
                return cc + 1
        return end

    def _records_of(self, fine, energies, torques, swings):
        """
        Return _clutch_record() of a block's fine rows (swings) at once, (rows, 3, clutches).

        A stuck clutch's torque is its holding torque at the row (_holding_many,
        the engine's torque with its orders, the load the row's Tload); a
        slipping one's the block's row's.
        """
        key = self._key
        out = np.empty((len(fine), 3, len(self.fine.clutches)))
        out[:, 0], out[:, 1], out[:, 2] = energies, np.array(key[0], float), torques
        stuck = [i for i, s in enumerate(key[0]) if s == STUCK]
        if stuck:
            self.torques_now = self.torques()
            q_f, v_f = fine[:, :-2:2], fine[:, 1:-2:2]
            ce, fe = self.engine_at
            mean = fine[:, -2]
            te = mean + self.torques_now.excitation_many(fe * q_f[:, ce], fe * v_f[:, ce], mean)
            # (Te, −Tload, τ of each clutch) a row; np.column_stack's, filled in place.
            u = np.empty((len(fine), 2 + torques.shape[1]))
            u[:, 0], u[:, 1], u[:, 2:] = te, -fine[:, -1], torques
            for i in stuck:
                out[:, 2, i] = self._holding_many(key, i, q_f, v_f, u, swings)
        return out

    def _record_of(self, z, energy, torques, w=None):
        """Return _clutch_record() of a fine state z (swings w) of the present mode."""
        key = self._key
        q_f, v_f = z[:-2:2], z[1:-2:2]
        u = None
        torque = []
        for i, s in enumerate(key[0]):
            if s == STUCK:
                if u is None:
                    self.torques_now = self.torques()
                    u = self._inputs(q_f, v_f, key)
                    # The slipping clutches' torques of the block's row (an engagement
                    # of its cycle, not the one in force now).
                    u[2:] = np.where(np.array(key[0]) == STUCK, u[2:], torques)
                    u[0] = z[-2] + self.torques_now.excitation(
                        self.engine_at[1] * q_f[self.engine_at[0]],
                        self.engine_at[1] * v_f[self.engine_at[0]], z[-2])
                torque.append(self._holding(key, i, q_f, v_f, u, w))
            else:
                torque.append(torques[i])
        return np.array([energy, np.array(key[0], float),
                         np.array(torque)]).reshape(3, len(self.fine.clutches))

    def _quantity(self, full):
        """Return the value of 'element.key' in the description in force."""
        name, _, key = full.rpartition('.')
        return getattr(self.description.element(name), key)

    # -- outputs ---------------------------------------------------------
    def _clutch_record(self):
        """Return (slip energy, state, torque from a to b) of each clutch now, (3, clutches)."""
        f = self.fine
        if self._key is None:
            self._classify_start()
        # The clutches' torques as _inputs gives them (its engine and load are not read).
        torques = np.array([self._clutch_torques(self.z[1:-2:2], self._key)])
        # A stuck clutch's torque by the arithmetic a drive's blocks record it with
        # (_records_of), so a node's cycles and the bulk re-run of them agree bit for bit.
        return self._records_of(self.z[None], self.slip_energy[None], torques,
                                self.w[None])[0].reshape(3, len(f.clutches))

    def _pendulum_record(self):
        """Return the pendulums' (φ, φ') and reactions P now."""
        if self._key is None:
            self._classify_start()
        if self.hosts:
            self.torques_now = self.torques()
            self.reaction = self._reaction_now()
        return self.w.copy(), self.reaction.copy()

    def _pendulum_rows(self, records):
        """Return the (swings (m, P, 2), reactions (m, P)) of _pendulum_record()s."""
        count = len(self.hosts)
        return (np.array([w for w, _ in records]).reshape(len(records), count, 2),
                np.array([p for _, p in records]).reshape(len(records), count))

    def outputs(self):
        """Return the outputs of the present state."""
        return self.outputs_of(self.z, self.time, self._clutch_record(),
                               self._pendulum_record())

    def _pendulum_outputs(self, z, w, engine_torque):
        """Return no pendulum outputs: outputs_of() puts in those recorded with the rows."""
        return {}

    def outputs_of(self, z, time, record=None, pendulums=None):
        """
        Return the HybridOutputs of fine states (2n+2,) or (m, 2n+2).

        record: _clutch_record() of each state (…, 3, clutches); None: the
        clutch state from the sign of the slip, its torque the kinetic one.
        pendulums: (swings (…, P, 2), reactions (…, P)) with them; None: at
        rest (φ = φ' = 0, where P = 0).
        """
        a, f = self.assembly, self.fine
        z = np.asarray(z)
        v = z[..., 1:-2:2]
        angles, speeds, twists, rates, torques, engine_torque = linear_outputs(
            a, self.torques(), z)
        if f.lashes and z.size <= 4 * z.shape[-1]:
            # A few rows (a node's cycle): spring by spring, the same floats.
            flat = torques.reshape(-1, torques.shape[-1])
            for r, (t, rate) in enumerate(zip(twists.reshape(flat.shape).tolist(),
                                              rates.reshape(flat.shape).tolist())):
                for i in f.lashes:
                    flat[r, i] = f.springs[i][0].torque_at(t[i], rate[i])
        elif f.lashes:
            lashes = list(f.lashes)
            elements = [f.springs[i][0] for i in lashes]
            t, rate = twists[..., lashes], rates[..., lashes]
            torques[..., lashes] = np.reshape(
                [e.torque_at(x, y) for tr, rr in zip(t.reshape(-1, len(lashes)).tolist(),
                                                     rate.reshape(-1, len(lashes)).tolist())
                 for e, x, y in zip(elements, tr, rr)], t.shape)
        slip = (v @ self._slip_rows.T if f.clutches
                else np.zeros(v.shape[:-1] + (0,)))
        if record is None:
            state = np.sign(slip)
            clutch = np.array([[c.kinetic(w) for c, w in zip(f.clutches, row)]
                               for row in np.atleast_2d(slip)]).reshape(slip.shape)
            energy = np.zeros(slip.shape)
        else:
            record = np.asarray(record, float)
            energy, state, clutch = record[..., 0, :], record[..., 1, :], record[..., 2, :]
        shape = z.shape[:-1] + (len(self.hosts),)
        if pendulums is None:
            swings, reactions = np.zeros(shape + (2,)), np.zeros(shape)
        else:
            swings = np.asarray(pendulums[0], float).reshape(shape + (2,))
            reactions = np.asarray(pendulums[1], float).reshape(shape)
        return HybridOutputs(
            time=np.asarray(time, float), names=a.names, spring_names=a.spring_names,
            angles=angles, speeds=speeds, torques=torques, engine_torque=engine_torque,
            load_torque=z[..., -1], twists=twists, twist_rates=rates,
            pendulum_names=tuple(e.name for e, _, _ in self.hosts), swings=swings[..., 0],
            swing_speeds=swings[..., 1], pendulum_torques=reactions,
            clutch_names=tuple(c.name for c in f.clutches), clutch_state=state,
            slip_speed=slip, clutch_torque=clutch, slip_energy=energy)


def _shallow_copy(thing):
    """Return copy.copy(thing) of a plain (dict-held) instance, without copy's protocol."""
    new = object.__new__(type(thing))
    new.__dict__.update(thing.__dict__)
    return new


_FIELD_NAMES = {}


def _field_names(kind):
    """Return the field names of a dataclass kind (cached)."""
    names = _FIELD_NAMES.get(kind)
    if names is None:
        names = _FIELD_NAMES[kind] = tuple(f.name for f in fields(kind))
    return names


def _taylor(x, acc, tau):
    """Return the state τ on from x at acceleration acc (the predictor of the Gauss points)."""
    s = x.copy()
    s[0::2] = x[0::2] + x[1::2] * tau + 0.5 * acc[1::2] * tau * tau
    s[1::2] = x[1::2] + acc[1::2] * tau
    return s


def _matrix_signature(d):
    """Return what the modes' matrices depend on: every element but the clutches' torques."""
    from .elements.clutch import Clutch
    parts = []
    for e in d.elements:
        if isinstance(e, Clutch):
            parts.append((e.name, tuple(e.between)))
        elif isinstance(e, Gearbox):
            parts.append((e.name, tuple(e.between), e.ratios))
        elif e.KIND != 'order':
            parts.append((e.name, tuple(sorted(e.values().items())),
                          tuple(getattr(e, 'between', ())), getattr(e, 'on', '')))
    return tuple(parts)


def _linear(coupling):
    """Return a coupling's linearization as a plain element (clutch stuck, gear in)."""
    from .elements.clutch import Clutch
    from .elements.gear import IdealGear
    from .elements.gearbox import Gearbox
    if isinstance(coupling, Clutch):
        return IdealGear(coupling.name, between=coupling.between, ratio=1.0)
    if isinstance(coupling, Gearbox):
        ratio = coupling.ratios[max(coupling.gear, 1) - 1]
        return IdealGear(coupling.name, between=coupling.between, ratio=ratio)
    return coupling


class _FineAssembly:
    """The Assembly interface ChainSimulator.outputs_of reads, of the fine coordinates."""

    def __init__(self, f):
        self.description = f.description
        self.names = f.names
        self.coordinates = f.coordinates
        self.transform = f.transform
        self.spring_names = tuple(e.name for e, _ in f.springs)
        self.twists = f.twists
        self.spring_stiffness = np.array([s.stiffness for _, s in f.springs])
        self.spring_damping = np.array([s.damping for _, s in f.springs])
        self.engine = f.names.index(f.description.engine_inertia)
        self.load = f.names.index(f.description.load_inertia)
        #: The pendulum absorbers' (element, fine coordinate, factor), as Assembly's.
        self.pendulums = tuple((e,) + f.at(e.on) for e in f.description.absorbers
                               if isinstance(e, PendulumAbsorber))
        self._springs = f.springs

    def load_springs(self):
        """Return the weights of the torque into the load inertia (Assembly.load_springs)."""
        load = self.names[self.load]
        return np.array([1.0 if s.b == load else -1.0 / s.ratio if s.a == load else 0.0
                         for _, s in self._springs])

    @property
    def size(self):
        return len(self.coordinates)

    def coordinate_of(self, index):
        row = self.transform[index]
        c = int(np.flatnonzero(row)[0])
        return c, float(row[c])
