"""
The compiled path of hybrid.HybridSimulator: a mode's steps in the chain kernel.

A mode whose clutches are stuck, open or of a flat friction table has only
the engine and the load as state-dependent torques; with its constant
forces as the motion of one more coordinate held at 1 (x_aug = (q, q', 1,
0), their weights folded into that coordinate's column of e^{Ah} and of the
stage matrices) it is a chain kernel.advance_chain steps, many steps a call.
The guards of every step are checked after the call, vectorized (a few
steps', a node's cycle, row by row in plain floats: _holding_few); the steps
before the first that switches stand, that one is done again in Python.
A mixin of HybridSimulator (its state, modes and guards); no ROS.
"""

import math

import numpy as np

from . import collocation, pendulum_step
from . import hybrid_modes as H
from . import kernel as _kernel
from .chain_step import cached_by_identity
from .collocation import NODES
from .hybrid_modes import BACKWARD, FORWARD, STUCK
from .loads import ConstantTorque

#: Steps of a block's first kernel call; each next call of the block doubles it.
CHUNK = 64
#: Rows up to which a block's guards are checked in plain floats, row by row.
_FEW = 4


class CompiledModes:
    """HybridSimulator's steps in the compiled chain kernel (see the module docstring)."""

    def _constant_inputs(self, key):
        """Return the clutch torques of mode key if each is constant there (else None)."""
        torques = []
        for c, state in zip(self.fine.clutches, key[0]):
            if state == STUCK or c.engagement * c.capacity == 0.0:
                torques.append(0.0)
            elif not c.slip_speeds or all(mu == 1.0 for mu in c.friction):
                torques.append(state * c.engagement * c.capacity)
            else:
                return None
        return torques

    @property
    def _held_pair(self):
        """Return the augmented states after (1, 0): 2 (the first clutch's (τ, 0)) or 0."""
        return 2 if self.fine.clutches else 0

    def _augmented_state(self, m, q, v, torques, tail):
        """Return z_aug = (q, q', 1, 0[, τ of the first clutch, 0], Mg, Tload) of mode m."""
        n2 = 2 * m.size
        z = np.zeros(n2 + 4 + self._held_pair)
        z[0:n2:2], z[1:n2:2] = q, v
        z[n2] = 1.0
        if self._held_pair:
            z[n2 + 2] = torques[0]
        z[-2:] = tail
        return z

    def _compiled_step(self):
        """
        Take the step in the compiled chain kernel if the mode allows; tell whether it did.

        A mode whose clutches are stuck, open or of a flat friction table has
        only the engine and the load as state-dependent torques: with its
        constant forces as the motion of one more coordinate held at 1
        (x_aug = (q, q', 1, 0), their weights folded into its column of
        e^{Ah}), it is a chain kernel.advance_chain steps. The guards are
        checked after it as after a Python step; a step that switches is
        done again in Python (its substeps).
        """
        k = self._hybrid_kernel
        if k is None or not k.supports(self.engine, self.load):
            return False
        if self.hosts:
            # With pendulums: a block of one step (its swings and their reactions kept).
            k.set_engine(self.engine)
            return self._compiled_block(1, (np.array([1], np.int64), k.mode, k.value, None)) > 0
        segment = self._segment_of(self._key, self._force, self.h)
        if segment is None:
            return False
        (matrices, engine_at, load_at, offset), torques = segment
        m = self.mode(self._key)
        n2 = 2 * m.size
        z = self._augmented_state(m, self._q, self._v, torques, self.z[-2:])
        k.set_engine(self.engine)
        k.set_load(self.load)
        done, _ = k.advance_chain(z, matrices, self.description.orders,
                                  self.crank_offset + offset, engine_at, load_at,
                                  np.array([1], np.int64), None, 1, k.mode, k.value)
        q, v = z[0:n2:2], z[1:n2:2]
        if not done or self._switches(self._key, q, v) is not None:
            return False
        w0 = np.array([w @ (m.p @ self._v) for _, w in self._clutch_rows])
        w1 = np.array([w @ (m.p @ v) for _, w in self._clutch_rows])
        self.slip_energy = self.slip_energy + np.asarray(torques) * 0.5 * self.h * (w0 + w1)
        self._q, self._v = q.copy(), v.copy()
        self.compiled_steps += 1
        return True

    def _advance(self, n):
        """Advance n steps: in blocks in the kernel where the modes allow, else step()."""
        while n > 0:
            done = self._compiled_block(n)
            n -= done
            if n > 0:
                self.step(python=done > 0)
                n -= 1

    def _compiled_block(self, n, schedule=None):
        """
        Step up to n steps in one kernel call, as long as the mode holds; return how many.

        The kernel gives every step's state; the guards are checked on all of
        them at once (as _switches does, vectorized) and the steps up to the
        first that switches stand; that one is done again in Python (its
        substeps) by the caller. schedule: (ends, modes, values, engine map)
        of the cycles (kernel.advance_chain's), else the engine in force.
        With a schedule, self.block_rows holds the fine states (q_f, q_f',
        Mg, Tload) and the slip energies after each step that stands (None
        without: run() records its end anew).
        """
        k = self._hybrid_kernel
        self.block_rows = None
        #: Whether the block stopped at a cycle's end where the next cycle's engagement
        #: breaks the first clutch away (its next step is that cycle's, not a switch).
        self.block_boundary = False
        if ((n < 2 and schedule is None) or k is None
                or not k.supports(self.engine, self.load)):
            return 0
        self.torques_now = self.torques()
        if self._key is None:
            self._classify_start()
        segment = self._segment_of(self._key, self._force, self.h)
        check = STUCK in self._key[0] and not self._checked_here()
        if check and schedule is None and n + 1 <= _FEW and segment is not None:
            pass            # checked with the block's rows (_short_block)
        elif check:
            check = False
            if segment is None:
                self._check_stuck()
            elif self._breaks_away(segment[1]):
                segment = self._segment_of(self._key, self._force, self.h)
        if segment is None:
            return 0
        (matrices, engine_at, load_at, offset), torques = segment
        m = self.mode(self._key)
        n2 = 2 * m.size
        size = n2 + 2 + self._held_pair
        if size > _kernel.CHAIN_MAX_STATES or (self.hosts and len(self.hosts)
                                               > _kernel.MAX_PENDULUMS):
            return 0
        z = self._augmented_state(m, self._q, self._v, torques, self.z[-2:])
        if schedule is None and n <= CHUNK:
            return self._short_block(n, m, z, segment, check)
        if schedule is None:
            k.set_engine(self.engine)
            ends, modes, values = np.array([n], np.int64), k.mode, k.value
            engagements = None
        else:
            ends, modes, values, engine_map = schedule[:4]
            engagements = schedule[4] if len(schedule) > 4 else None
            if engine_map is not None:
                k.set_map(engine_map)
        k.set_load(self.load)
        held, limits, cut = None, None, False
        if engagements is not None and self._held_pair:
            # The first clutch's torque (slipping, flat table) and its static limit
            # cycle by cycle: its engagement's; the held state carries the torque.
            c, state = self.fine.clutches[0], self._key[0][0]
            engagements = np.asarray(engagements, float)
            if state != STUCK and c.slip_speeds and any(mu != 1.0 for mu in c.friction):
                # Open (torque 0) with a friction table: up to the next engagement only.
                other = np.flatnonzero(engagements != engagements[0])
                if other.size:
                    j = int(other[0])
                    ends, modes, values = ends[:j], modes[:j], values[:j]
                    engagements, n, cut = engagements[:j], int(ends[j - 1]), True
            held = n2 + 2
            taus = (state * engagements * c.capacity if state != STUCK
                    else np.zeros(len(engagements)))
            limits = c.peak * engagements * c.capacity
        rows = np.empty((n, size + 2))

        pm = (H.pendulum_matrices(m, self.hosts, matrices.a, self.h) if self.hosts
              else None)
        w = self.w.copy()
        wrows = np.empty((n,) + w.shape)
        # In chunks, each checked before the next: the steps after a switch are
        # wasted work, at most one chunk's (a chunk ends where a state left the mode).
        good, first, chunk = 0, 0, CHUNK
        while first < n:
            last = min(n, first + chunk)
            # The cycles the chunk touches, the last cut at its end.
            start = int(np.searchsorted(ends, first, side='right'))
            stop = int(np.searchsorted(ends, last, side='left')) + 1
            part = np.minimum(ends[start:stop], last) - first
            cmodes, cvalues = ((modes, values) if schedule is None
                               else (modes[start:stop], values[start:stop]))
            if held is not None:
                cvalues = np.concatenate([cvalues, taus[start:stop]])
            if self.hosts:
                # The pendulums on the augmented chain: their weights of its own e^{Ah}.
                k.advance_pendulum_chain(z, w, matrices, pm, self.description.orders,
                                         self.crank_offset + offset, engine_at, load_at, part,
                                         rows[first:last], wrows[first:last], 1, cmodes,
                                         cvalues, held)
            else:
                k.advance_chain(z, matrices, self.description.orders,
                                self.crank_offset + offset, engine_at, load_at, part,
                                rows[first:last], 1, cmodes, cvalues, held)
            if limits is None:
                stays = self._holding_rows(m, rows[first:last], n2, torques, wrows[first:last])
            else:
                # Each row's static limit its cycle's; a cycle's last row also holds
                # within the next cycle's (as _check_stuck at that cycle's start).
                cycle = np.searchsorted(ends, np.arange(first + 1, last + 1), side='left')
                following = np.minimum(cycle + 1, len(ends) - 1)
                boundary = np.arange(first + 1, last + 1) == ends[cycle]
                stays = self._holding_rows(m, rows[first:last], n2, torques, wrows[first:last],
                                           limits[cycle], np.where(boundary, limits[following],
                                                                   np.inf))
            self.block_boundary = self._next_bad < stays
            stays = min(stays, self._next_bad + 1)
            good = first + stays
            if stays < last - first or self.block_boundary:
                break
            first, chunk = last, 2 * chunk
        # A block cut at an engagement ended its cycle: the next cycle is a block's too.
        self.block_boundary = self.block_boundary or (cut and good == n)
        if good == 0:
            return 0
        q, v = rows[:good, 0:n2:2], rows[:good, 1:n2:2]
        speeds = np.vstack([self._v, v]) @ m.p.T @ self._slip_rows.T
        torques = np.tile(np.asarray(torques, float), (good, 1))
        if self._held_pair:
            torques[:, 0] = rows[:good, n2 + 2]
        energies = self.slip_energy + np.cumsum(
            torques * 0.5 * self.h * (speeds[1:] + speeds[:-1]), axis=0)
        self.slip_energy = energies[-1].copy()
        if schedule is not None:
            # A drive's block: its rows are recorded (a run() records its end anew).
            fine = np.empty((good, 2 * self.fine.size + 2))
            fine[:, 0:-2:2], fine[:, 1:-2:2] = q @ m.p.T + self._r, v @ m.p.T
            fine[:, -2:] = rows[:good, -2:]
            reactions = self._reactions_many(m, matrices, rows[:good], wrows[:good], pm) if (
                self.hosts) else np.zeros((good, 0))
            self.block_rows = (fine, energies, torques, wrows[:good], reactions)
            if self.hosts:
                self.reaction = reactions[-1].copy()
        return self._end_block(good, q, v, wrows, schedule is None and good == n)

    def _end_block(self, good, q, v, wrows, held):
        """
        Take a block's good rows: its last is the state, its steps are counted.

        held: the last row passed the guards with the engagements, engine
        and load in force; its stamp spares the next block the stuck
        clutches' start check (_checked_here).
        """
        if self.hosts:
            self.w = wrows[good - 1].copy()
        self._q, self._v = q[-1].copy(), v[-1].copy()
        if held:
            self._checked = self._check_stamp()
        self._store()
        self._steps += good
        self.compiled_steps += good
        self.time = self._time_origin + self._steps * self.h
        self._refresh()
        return good

    def _short_block(self, n, m, z, segment, check=False):
        """
        _compiled_block's kernel call, guards and state of n <= CHUNK steps without schedule.

        A node's cycle (a few steps): one kernel call, its rows' guards (in
        plain floats for few rows), the state and slip energy after the
        steps that stand by the arithmetic of a long block's. check: the
        stuck clutches' start check (_check_stuck) is the guards' on the
        start as a row before the block's; where it fails, _breaks_away
        decides, and a clutch that breaks away starts the block anew.
        """
        k = self._hybrid_kernel
        (matrices, engine_at, load_at, offset), torques = segment
        n2 = 2 * m.size
        k.set_engine(self.engine)
        k.set_load(self.load)
        rows = np.empty((n, len(z)))
        ends = np.array([n], np.int64)
        crank = self.crank_offset + offset
        start = z.copy() if check else None
        if self.hosts:
            pm = H.pendulum_matrices(m, self.hosts, matrices.a, self.h)
            w = self.w.copy()
            wrows = np.empty((n,) + w.shape)
            k.advance_pendulum_chain(z, w, matrices, pm, self.description.orders, crank,
                                     engine_at, load_at, ends, rows, wrows, 1, k.mode, k.value)
        else:
            wrows = None
            k.advance_chain(z, matrices, self.description.orders, crank, engine_at, load_at,
                            ends, rows, 1, k.mode, k.value)
        if check:
            good = self._holding_rows(m, np.vstack([start[None], rows]), n2, torques, None if (
                wrows is None) else np.concatenate([self.w[None], wrows])) - 1
            if good < 0:
                if self._breaks_away(torques):
                    return self._compiled_block(n)
                good = self._holding_rows(m, rows, n2, torques, wrows)
        else:
            good = self._holding_rows(m, rows, n2, torques, wrows)
        if good == 0:
            return 0
        q, v = rows[:good, 0:n2:2], rows[:good, 1:n2:2]
        # Every clutch stuck or open passes no torque: the slip energy gains 0·w, which
        # leaves it as it is (it starts at +0 and sums to −0 never); a node's idle and
        # stuck cycles spare its products.
        if self.fine.clutches and (any(torques) or (
                self._held_pair and rows[:good, n2 + 2].any())):
            speeds = np.vstack([self._v, v]) @ m.p.T @ self._slip_rows.T
            spent = np.empty((good, len(torques)))
            spent[:] = torques
            if self._held_pair:
                spent[:, 0] = rows[:good, n2 + 2]
            self.slip_energy = (self.slip_energy + np.cumsum(
                spent * 0.5 * self.h * (speeds[1:] + speeds[:-1]), axis=0))[-1]
        return self._end_block(good, q, v, wrows, good == n)

    def _reactions_many(self, m, matrices, rows, wrows, pm):
        """Return the pendulums' reactions P at augmented rows of mode m (θ'' exact)."""
        u = np.column_stack([rows[:, -2], -rows[:, -1]])
        ce, fe = self.engine_at
        n2 = 2 * m.size
        q_f = rows[:, 0:n2:2] @ m.p.T + self._r
        v_f = rows[:, 1:n2:2] @ m.p.T
        u[:, 0] += self.torques_now.excitation_many(fe * q_f[:, ce], fe * v_f[:, ce], rows[:, -2])
        rest = (rows[:, :-2] @ matrices.a.T + u @ matrices.b.T)[:, 1::2]
        speeds = np.column_stack([f * rows[:, 2 * c + 1] for c, f in zip(pm.coordinate,
                                                                         pm.factor)])
        return pendulum_step.reactions_of(pm, rest, speeds, wrows)

    def _holding_rows(self, m, rows, n2, torques, wrows=None, limits=None, next_limits=None):
        """
        Return how many leading rows (states of mode m) stay in it: _switches, vectorized.

        limits, next_limits: the first clutch's static limit at each row and
        the one it must also hold within (a cycle's last row: the next
        cycle's; None: its static limit in force); its torque the rows' held
        state. The guards are read off the kernel's rows by the linear maps
        of _guard_maps (their values, not recorded, to rounding those of
        _switches); few rows' lash branches and excitation in plain floats.
        """
        key, f = self._key, self.fine
        self._next_bad = len(rows)
        if limits is None and len(rows) <= _FEW:
            return self._holding_few(m, rows, n2, torques, wrows)
        maps = self._guard_maps(m)
        q, v = rows[:, 0:n2:2], rows[:, 1:n2:2]
        nl = len(f.lashes)
        ok = np.all(np.isfinite(rows), axis=1)
        at_q = q @ maps['q'] + maps['q0'](self._r)
        at_v = v @ maps['v']
        few = len(rows) <= _FEW
        if nl:
            twists, rates = at_q[:, :nl], at_v[:, :nl]
            lashes = [f.springs[i][0] for i in f.lashes]
            if few:
                want = key[1]
                for r, (t, w) in enumerate(zip(twists.tolist(), rates.tolist())):
                    if any(e.branch(a, b) != k for e, a, b, k in zip(lashes, t, w, want)):
                        ok[r] = False
            else:
                for j, (e, want) in enumerate(zip(lashes, key[1])):
                    ok &= _branches(e, twists[:, j], rates[:, j]) == want
        slips = at_v[:, nl:nl + len(f.clutches)]
        stuck = [i for i, s in enumerate(key[0]) if s == STUCK]
        for i, s in enumerate(key[0]):
            if s != STUCK:
                ok &= s * slips[:, i] > 0.0
        if stuck:
            holdings = self._guard_holding(m, key, stuck, rows, n2, torques, at_q, at_v, wrows,
                                           few)
            for i, holding in zip(stuck, holdings):
                holding = np.abs(holding)
                if i == 0 and limits is not None:
                    ok &= holding <= limits
                    late = np.flatnonzero(holding > next_limits)
                    self._next_bad = int(late[0]) if late.size else len(rows)
                else:
                    ok &= holding <= f.clutches[i].static
        bad = np.flatnonzero(~ok)
        return int(bad[0]) if bad.size else len(rows)

    def _check_stamp(self):
        """Return what a stuck clutch's holding at the present state depends on."""
        return (self._q, self._key, self.engine, self.load,
                tuple(c.engagement for c in self.fine.clutches))

    def _checked_here(self):
        """
        Tell whether the present state's stuck clutches were checked with what is in force.

        The last row of a block without schedule passed the guards; the
        state is still that row (the same _q, which every change of state
        replaces), the engine (or a constant one of the same torque), the
        load and the engagements the same: its start check would repeat it.
        An engagement that rose is the same here if its clutch is stuck: a
        stuck clutch's holding torque does not depend on its own engagement
        (its input is the unknown), its static limit only grows with it (a
        node's cycles while the pedal comes up with the clutch stuck).
        """
        stamp = getattr(self, '_checked', None)
        if stamp is None:
            return False
        now = self._check_stamp()
        if now[0] is not stamp[0] or now[1] != stamp[1] or now[3] is not stamp[3] or any(
                e != before and not (state == STUCK and e > before)
                for e, before, state in zip(now[4], stamp[4], now[1][0])):
            return False
        a, b = now[2], stamp[2]
        return a is b or (type(a) is type(b) is ConstantTorque and a.value == b.value)

    def _holding_few(self, m, rows, n2, torques, wrows):
        """Return _holding_rows() of a few rows (no schedule's limits), row by row in floats."""
        key, f = self._key, self.fine
        nl, nc = len(f.lashes), len(f.clutches)
        stuck = [i for i, s in enumerate(key[0]) if s == STUCK]
        big, at, weights = self._few_map(m, key, stuck, n2, torques)
        finite = np.isfinite(rows).all(axis=1).tolist()
        values = (rows @ big).tolist()
        lashes = [f.springs[i][0] for i in f.lashes]
        slipping = [(at + nl + i, s) for i, s in enumerate(key[0]) if s != STUCK]
        fe = f.engine[1]
        if stuck:
            amplitude, per_mean, order, phase, tables = _order_lists(self.description.orders)
            offset = self.crank_offset
            free_hosts = [H.pendulum_hosts(self.mode(_free(key, i)), self.hosts)
                          if self.hosts else () for i in stuck]
        for r, row in enumerate(values):
            if not finite[r] or any(e.branch(a, b) != want for e, a, b, want in zip(
                    lashes, row, row[at:], key[1])) or any(
                    s * row[j] <= 0.0 for j, s in slipping):
                return r
            if not stuck:
                continue
            # The orders' torque at the row (ChainTorques.excitation's sum).
            speed, mean = fe * row[at + nl + nc], float(rows[r, -2])
            crank = fe * row[nl] + offset
            excitation = 0.0
            for k, (a0, per, k_order, k_phase) in enumerate(zip(amplitude, per_mean, order,
                                                                phase)):
                a = a0 + per * mean
                if k in tables:
                    a = a * float(np.interp(speed, *tables[k]))
                excitation += a * math.cos(k_order * crank + k_phase)
            for i, (column, on_excitation, base, hosts), mode_hosts in zip(
                    stuck, weights, free_hosts):
                numerator = row[column] + excitation * on_excitation[0]
                if hosts:
                    extra_g, extra_m = {}, {}
                    for k, ((e, c, fc), (_, j, factor)) in enumerate(zip(self.hosts,
                                                                         mode_hosts)):
                        swing, swing_speed = float(wrows[r, k, 0]), float(wrows[r, k, 1])
                        extra_g[j] = extra_g.get(j, 0.0) + factor * e.free_torque(
                            swing, swing_speed, fc * row[at + nl + nc + 1 + k])
                        extra_m[j] = extra_m.get(j, 0.0) + factor * factor * e.host_inertia(
                            swing)
                    for h, (j, wp_j, mass_j, pc_j) in enumerate(hosts):
                        mass = mass_j + extra_m[j]
                        numerator += wp_j * (row[column + 1 + h] + excitation
                                             * on_excitation[1 + h] + extra_g[j]) / mass
                        base += wp_j * pc_j / mass
                if abs(numerator / base) > f.clutches[i].static:
                    return r
        return len(rows)

    def _few_map(self, m, key, stuck, n2, torques):
        """
        Return (map, v at, weights) of _holding_few: every guard's linear part of a row at once.

        The map takes an augmented row of mode m to _guard_maps' 'q' values
        (its offsets by the row's constant 1), then its 'v' values (from
        column `v at` on), then each stuck clutch's _guard_weights columns;
        weights: (first column, on excitation, base, hosts) of each.
        """
        cache = m.matrices.setdefault('few guards', {})
        fresh = (self._r, tuple(torques))
        entry = cache.get(key)
        if entry is not None and entry[0][0] is fresh[0] and entry[0][1] == fresh[1]:
            return entry[1]
        maps = self._guard_maps(m)
        width = n2 + 4 + self._held_pair
        on_q = np.zeros((width, maps['q'].shape[1]))
        on_q[0:n2:2], on_q[n2] = maps['q'], maps['q0'](self._r)
        on_v = np.zeros((width, maps['v'].shape[1]))
        on_v[1:n2:2] = maps['v']
        blocks, weights = [on_q, on_v], []
        column = on_q.shape[1] + on_v.shape[1]
        for i in stuck:
            columns, on_excitation, base, hosts = self._guard_weights(m, key, i, n2, torques)
            blocks.append(columns)
            weights.append((column, on_excitation.tolist(), base, hosts))
            column += columns.shape[1]
        got = (np.hstack(blocks), on_q.shape[1], tuple(weights))
        if len(cache) > 64:
            cache.clear()
        cache[key] = (fresh, got)
        return got

    def _breaks_away(self, torques):
        """
        Break away a stuck clutch whose holding torque passes its limit now; tell if one did.

        _check_stuck's test at the present state by _guard_holding (the
        mode's clutch torques `torques` constant, as its segment's).
        """
        key, f = self._key, self.fine
        m = self.mode(key)
        n2 = 2 * m.size
        (ce, fe), (cl, fl) = self.engine_at, self.load_at
        tail = (self.engine.torque(fe * self.z[2 * ce + 1]),
                self.load.torque(fl * self.z[2 * cl + 1]))
        z = self._augmented_state(m, self._q, self._v, torques, tail)[None]
        maps = self._guard_maps(m)
        at_q = z[:, 0:n2:2] @ maps['q'] + maps['q0'](self._r)
        at_v = z[:, 1:n2:2] @ maps['v']
        stuck = [i for i, s in enumerate(key[0]) if s == STUCK]
        states = list(key[0])
        for i, holding in zip(stuck, self._guard_holding(
                m, key, stuck, z, n2, torques, at_q, at_v, self.w[None], True)):
            tau = float(holding[0])
            if abs(tau) > f.clutches[i].static:
                states[i] = FORWARD if tau > 0 else BACKWARD
        if tuple(states) == key[0]:
            return False
        self._enter((tuple(states), key[1], key[2]), 0.0)
        return True

    def _guard_maps(self, m):
        """
        Return mode m's maps of its (q, q') rows to what the guards read (cached with m).

        'q' (size × lashes + 1): the lashes' twists and the engine's fine angle
        (plus 'q0'(r), from the offsets); 'v': the lashes' twist rates, the
        clutches' slip speeds, the engine's and each pendulum host's fine speed.
        """
        maps = m.matrices.get('guard maps')
        if maps is None:
            f = self.fine
            ce = f.engine[0]
            lash = self._lash_rows
            slip = np.array([w for _, w in self._clutch_rows]).reshape(-1, f.size)
            hosts = np.array([np.eye(f.size)[c] for _, c, _ in self.hosts]).reshape(-1, f.size)
            on_q = np.vstack([lash, np.eye(f.size)[ce][None]])
            on_v = np.vstack([lash, slip, np.eye(f.size)[ce][None], hosts])
            maps = m.matrices['guard maps'] = {
                'q': (on_q @ m.p).T, 'v': (on_v @ m.p).T, 'q0': lambda r: on_q @ r}
        return maps

    def _guard_holding(self, m, key, stuck, rows, n2, torques, at_q, at_v, wrows, few):
        """
        Return the holding torque (_holding) of each stuck clutch at the rows of mode m.

        Each is linear in the row but for the pendulums' parts: its
        numerator's and the hosts' generalized forces are one product of the
        rows with _guard_weights' columns; the engine's orders and the
        pendulums' terms are added (in plain floats for few rows).
        """
        f = self.fine
        nl, nc = len(f.lashes), len(f.clutches)
        fe = f.engine[1]
        angle, speed = fe * at_q[:, nl], fe * at_v[:, nl + nc]
        mean = rows[:, -2]
        t = self.torques_now
        if few:
            excitation = np.array([t.excitation(a, w, g) for a, w, g in zip(
                angle.tolist(), speed.tolist(), mean.tolist())])
        else:
            excitation = t.excitation_many(angle, speed, mean)
        out = []
        for i in stuck:
            columns, on_excitation, base, hosts = self._guard_weights(m, key, i, n2, torques)
            parts = rows @ columns + excitation[:, None] * on_excitation
            if not hosts:
                out.append(-parts[:, 0] / base)
                continue
            numerator, denominator = parts[:, 0], np.full(len(rows), base)
            speeds = at_v[:, nl + nc + 1:]
            extra_g, extra_m = {}, {}
            for k, ((e, c, fc), (_, j, factor)) in enumerate(zip(
                    self.hosts, H.pendulum_hosts(self.mode(_free(key, i)), self.hosts))):
                free, host = e.reaction_parts(wrows[:, k, 0], wrows[:, k, 1], fc * speeds[:, k])
                extra_g[j] = extra_g.get(j, 0.0) + factor * free
                extra_m[j] = extra_m.get(j, 0.0) + factor * factor * host
            for n, (j, wp_j, mass_j, pc_j) in enumerate(hosts):
                mass = mass_j + extra_m[j]
                numerator = numerator + wp_j * (parts[:, 1 + n] + extra_g[j]) / mass
                denominator = denominator + wp_j * pc_j / mass
            out.append(-numerator / denominator)
        return out

    def _guard_weights(self, m, key, i, n2, torques):
        """
        Return (columns, on excitation, base, hosts) of clutch i's holding at mode m's rows.

        _holding's Pᵀ·force of the free mode (clutch i slipping) as a linear
        map of the augmented row (q, q', 1, 0[, τ, 0], Mg, Tload) of mode m
        (q_f = P·q + r): column 0 its numerator's weights (Σ wp·g/M over the
        coordinates no pendulum hosts), then each host coordinate's g;
        base: Σ wp·Pᵀc/M over those coordinates (all, without pendulums);
        hosts: (coordinate, wp, M, Pᵀc) of each host coordinate.
        """
        cache = m.matrices.setdefault('guard weights', {})
        entry = cache.get((key, i))
        fresh = (self._r, tuple(torques))
        if entry is not None and entry[0][0] is fresh[0] and entry[0][1] == fresh[1]:
            return entry[1]
        free = self.mode(_free(key, i))
        f = self.fine
        weights = self._generalized.copy()
        weights[:, 2 + i] = 0.0
        c_row, w_row = self._clutch_rows[i]
        pt = free.p.T
        lq, lv, lu = -pt @ free.fine_stiffness, -pt @ free.fine_damping, pt @ weights
        wp, pc = w_row @ free.p, pt @ c_row
        size = n2 + 4 + self._held_pair
        g = np.zeros((free.size, size))
        g[:, 0:n2:2], g[:, 1:n2:2] = lq @ m.p, lv @ m.p
        u = np.zeros(lu.shape[1])
        u[2:2 + len(torques)] = torques
        if self._held_pair:
            u[2] = 0.0
            g[:, n2 + 2] = lu[:, 2]
        g[:, n2] = pt @ free.lash_force + lq @ self._r + lu @ u
        g[:, -2], g[:, -1] = lu[:, 0], -lu[:, 1]
        if self.hosts:
            mass = np.diag(free.mass)
            js = sorted({j for _, j, _ in H.pendulum_hosts(free, self.hosts)})
            other = np.array([k not in js for k in range(free.size)])
            row = np.where(other, wp / mass, 0.0)
            base = float(np.sum(np.where(other, wp * pc / mass, 0.0)))
            hosts = tuple((j, float(wp[j]), float(mass[j]), float(pc[j])) for j in js)
            columns = np.vstack([row @ g] + [g[j] for j in js]).T
            on_excitation = np.array([row @ lu[:, 0]] + [lu[j, 0] for j in js])
        else:
            row = wp @ free.mass_inverse
            base, hosts = float(row @ pc), ()
            columns, on_excitation = (row @ g)[:, None], np.array([row @ lu[:, 0]])
        del f
        got = (columns, on_excitation, base, hosts)
        if len(cache) > 64:
            cache.clear()
        cache[(key, i)] = (fresh, got)
        return got

    def _holding_many(self, key, i, q_f, v_f, u, wrows=None):
        """
        Return _holding at many fine states (rows; swings wrows) at once.

        Row by row (products summed along each row, no matrix product): a
        row's value is the same however many rows come with it, so a drive
        in bulk records the torques a drive cycle by cycle does, bit for bit.
        """
        states = list(key[0])
        states[i] = FORWARD
        free = (tuple(states), key[1], key[2])
        m = self.mode(free)
        # Pᵀ·force = Pᵀ·F_lash + [−PᵀK_f, −PᵀC_f, PᵀG]·(q_f, v_f, u), clutch i's input
        # column zeroed: one map of the rows, cached with the free mode.
        cached = m.matrices.get(('holding', i))
        if cached is None:
            weights = self._generalized.copy()
            weights[:, 2 + i] = 0.0
            c_row, w_row = self._clutch_rows[i]
            cached = m.matrices[('holding', i)] = (
                m.p.T @ m.lash_force,
                np.hstack([-m.p.T @ m.fine_stiffness, -m.p.T @ m.fine_damping,
                           m.p.T @ weights]),
                w_row @ m.p, m.p.T @ c_row)
        g0, linear, wp, pc = cached
        x = np.concatenate([q_f, v_f, u], axis=1)
        if not self.hosts:
            # −wp·M⁻¹·(g0 + L·x) / (wp·M⁻¹·Pᵀc), folded into one weight a row's entry.
            folded = m.matrices.get(('holding folded', i))
            if folded is None:
                row = wp @ m.mass_inverse
                folded = m.matrices[('holding folded', i)] = (row @ g0, row @ linear, row @ pc)
            c0, weights, den = folded
            return -(c0 + np.sum(x * weights, axis=-1)) / den
        g = g0 + _rows_times(x, linear)
        masses = np.empty_like(g)       # the mode's masses a row (np.tile's copies, cheaper)
        masses[:] = np.diag(m.mass)
        for k, ((e, c, f), (_, j, factor)) in enumerate(zip(
                self.hosts, H.pendulum_hosts(m, self.hosts))):
            free, host = e.reaction_parts(wrows[:, k, 0], wrows[:, k, 1], f * v_f[:, c])
            g[:, j] += factor * free
            masses[:, j] += factor * factor * host
        return -np.sum(g / masses * wp, axis=-1) / np.sum(pc / masses * wp, axis=-1)

    def _segment_of(self, key, force, h):
        """
        Return (_augmented(), torques) of mode key with its constant force at step h, or None.

        None where a clutch's torque is not constant in the mode. Cached per
        (mode, step), anew only where the force, the offsets r or the torques
        of the clutches but the first (its torque is a held state) changed.
        """
        torques = self._constant_inputs(key)
        if torques is None:
            return None
        cache = self.__dict__.setdefault('_segments', {})
        entry = cache.get((key, h))
        if (entry is None or entry[0] is not force or entry[1] is not self._r
                or entry[2] != torques[self._held_pair // 2:]):
            if len(cache) > 64:
                cache.clear()
            entry = cache[(key, h)] = (force, self._r, torques[self._held_pair // 2:],
                                       self._augmented(torques, key, force, h))
        return entry[3], torques

    def _augmented(self, torques, key=None, force=None, h=None):
        """
        Return (StepMatrices, engine_at, load_at, crank offset) of the mode, augmented.

        key, force, h: the mode, its constant force and the step (None: those in force).
        The matrices but the augmented coordinate's column are the mode's
        (_augmented_parts, cached): a new force or clutch torque costs that
        column, O(n) (times the inputs), not the n² of the rest.
        """
        key = self._key if key is None else key
        force = self._force if force is None else force
        h = self.h if h is None else h
        m = self.mode(key)
        parts = m.matrices.get(('augmented', h, self._held_pair))
        if parts is None:
            parts = m.matrices[('augmented', h, self._held_pair)] = _augmented_parts(
                m, h, self._held_pair)
        base, columns = parts
        n2, nv = 2 * m.size, m.inputs.shape[1]
        u = np.zeros(columns[0].shape[1])
        u[2:nv] = torques
        u[nv:] = force
        if self._held_pair:
            u[2] = 0.0          # the first clutch's torque: the held state's column
        expm_h, stage_expm, a = base.expm_h.copy(), base.stage_expm.copy(), base.a.copy()
        expm_h[:n2, n2] = columns[0] @ u
        for i in range(len(NODES)):
            stage_expm[i, :n2, n2] = columns[1][i] @ u
        a[:n2, n2] = columns[2] @ u
        matrices = collocation.StepMatrices(
            h=h, a=a, b=base.b, expm_h=expm_h, weights=base.weights,
            stage_expm=stage_expm, stage_weights=base.stage_weights,
            rotation=(1.0, 0.0), stage_rotation=base.stage_rotation)
        (ce, fe), (cl, fl) = self.fine.engine, self.fine.load
        je, jl = int(np.flatnonzero(m.p[ce])[0]), int(np.flatnonzero(m.p[cl])[0])
        return (matrices, (je, fe * m.p[ce, je]), (jl, fl * m.p[cl, jl]),
                fe * self._r[ce])

    def _substep_block(self, count, h):
        """
        Step up to `count` substeps h of the present mode in one kernel call; return how many.

        As _collocate_compiled's steps, one after the other, with the guards
        checked on all of them at once (_holding_rows); the state, swings
        and slip energy after those that stand are taken, the one that
        switches is left to the caller (_substeps). 0 where the kernel
        cannot take the mode.
        """
        k = self._hybrid_kernel
        key = self._key
        if k is None or not k.supports(self.engine, self.load):
            return 0
        segment = self._segment_of(key, self._force, h)
        if segment is None:
            return 0
        (matrices, engine_at, load_at, offset), torques = segment
        m = self.mode(key)
        n2 = 2 * m.size
        size = n2 + 2 + self._held_pair
        if size > _kernel.CHAIN_MAX_STATES or (self.hosts and len(self.hosts)
                                               > _kernel.MAX_PENDULUMS):
            return 0
        (ce, fe), (cl, fl) = self.engine_at, self.load_at
        v_f = m.p @ self._v
        z = self._augmented_state(m, self._q, self._v, torques, (
            self.engine.torque(fe * v_f[ce]), self.load.torque(fl * v_f[cl])))
        k.set_engine(self.engine)
        k.set_load(self.load)
        ends = np.array([count], np.int64)
        rows = np.empty((count, size + 2))
        w = np.array(self.w, float)
        wrows = np.empty((count,) + w.shape)
        if self.hosts:
            pm = H.pendulum_matrices(m, self.hosts, matrices.a, h)
            k.advance_pendulum_chain(z, w, matrices, pm, self.description.orders,
                                     self.crank_offset + offset, engine_at, load_at, ends,
                                     rows, wrows, 1, k.mode, k.value)
        else:
            k.advance_chain(z, matrices, self.description.orders, self.crank_offset + offset,
                            engine_at, load_at, ends, rows, 1, k.mode, k.value)
        good = self._holding_rows(m, rows, n2, torques, wrows)
        if good == 0:
            return 0
        clutch = np.array([row for _, row in self._clutch_rows]).reshape(-1, self.fine.size)
        speeds = np.vstack([self._v, rows[:good, 1:n2:2]]) @ m.p.T @ clutch.T
        if len(torques):
            self.slip_energy = self.slip_energy + np.sum(
                np.asarray(torques, float) * 0.5 * h * (speeds[1:] + speeds[:-1]), axis=0)
        self._q, self._v = rows[good - 1, 0:n2:2].copy(), rows[good - 1, 1:n2:2].copy()
        self.w = wrows[good - 1].copy() if self.hosts else self.w
        return good

    def _collocate_compiled(self, key, q, v, force, h, w):
        """
        Return _collocate()'s (q, v, slip energy, w) by the kernel, or None if it can't.

        For the substeps of a step with a switch (h = step/SUBSTEPS) and its
        first try: one step of the augmented mode at h, its pendulums with it;
        the slip energy by the trapezoidal rule on τ·w (the torques are
        constant), as _compiled_step's.
        """
        k = self._hybrid_kernel
        if k is None or not k.supports(self.engine, self.load):
            return None
        segment = self._segment_of(key, force, h)
        if segment is None:
            return None
        (matrices, engine_at, load_at, offset), torques = segment
        m = self.mode(key)
        n2 = 2 * m.size
        if n2 + 2 + self._held_pair > _kernel.CHAIN_MAX_STATES or (
                self.hosts and len(self.hosts) > _kernel.MAX_PENDULUMS):
            return None
        (ce, fe), (cl, fl) = self.engine_at, self.load_at
        v_f = m.p @ v
        z = self._augmented_state(m, q, v, torques, (self.engine.torque(fe * v_f[ce]),
                                                     self.load.torque(fl * v_f[cl])))
        k.set_engine(self.engine)
        k.set_load(self.load)
        ends = np.array([1], np.int64)
        if self.hosts:
            w = np.array(w, float)
            pm = H.pendulum_matrices(m, self.hosts, matrices.a, h)
            done, _ = k.advance_pendulum_chain(
                z, w, matrices, pm, self.description.orders, self.crank_offset + offset,
                engine_at, load_at, ends, None, None, 1, k.mode, k.value)
        else:
            done, _ = k.advance_chain(z, matrices, self.description.orders,
                                      self.crank_offset + offset, engine_at, load_at, ends,
                                      None, 1, k.mode, k.value)
        if not done:
            return None
        q1, v1 = z[0:n2:2].copy(), z[1:n2:2].copy()
        w0 = np.array([row @ v_f for _, row in self._clutch_rows])
        w1 = np.array([row @ (m.p @ v1) for _, row in self._clutch_rows])
        spent = np.asarray(torques, float) * 0.5 * h * (w0 + w1) if len(w0) else np.zeros(0)
        return q1, v1, spent, w


_ORDER_LISTS = {}


def _order_lists(orders):
    """Return the orders' (amplitudes, per mean torque, orders, phases) lists, their tables."""
    return cached_by_identity(_ORDER_LISTS, orders, lambda orders: (
        [o.amplitude for o in orders], [o.per_mean_torque for o in orders],
        [o.order for o in orders], [o.phase for o in orders],
        {k: (o.speeds, o.scale) for k, o in enumerate(orders) if o.speeds}))


def _free(key, i):
    """Return mode key with clutch i slipping forward (the mode its holding torque is of)."""
    states = list(key[0])
    states[i] = FORWARD
    return (tuple(states), key[1], key[2])


def _rows_times(x, matrix):
    """Return x @ matrix.T row by row (each row's sums its own: independent of the rows)."""
    return np.sum(x[:, None, :] * matrix[None, :, :], axis=-1)


def _augmented_parts(m, h, extra=0):
    """
    Return mode m's augmented StepMatrices at h with a zero column, and that column's weights.

    x_aug = (q, q', 1, 0): the constant inputs u (the clutch torques and the
    force) enter as the column (W0 + W1)·u of e^{Ah} (each stage's likewise,
    B·u of A); the weights are returned as (W0 + W1, stage W0 + W1 each, B).
    extra = 2: one more pair (τ, 0) after it, the first clutch's torque held
    over a cycle (kernel.advance_chain's held state), its column the unit
    torque's, filled here.
    """
    sm = m.step_matrices(h)
    n2 = 2 * m.size
    size = n2 + 2 + extra

    def grow(e, pair, unit=None):
        out = np.zeros((size, size))
        out[:n2, :n2] = e
        out[n2:n2 + 2, n2:n2 + 2] = pair
        if extra:
            out[n2 + 2:, n2 + 2:] = pair
            out[:n2, n2 + 2] = unit
        return out

    def inputs(w):
        out = np.zeros(w.shape[:-2] + (size, 2))
        out[..., :n2, :] = w[..., :2]
        return out

    column = sm.weights[0] + sm.weights[1]
    stage = np.array([sm.stage_weights[i, 0] + sm.stage_weights[i, 1]
                      for i in range(len(NODES))])
    expm_h = grow(sm.expm_h, [[1.0, h], [0.0, 1.0]], column[:, 2])
    stage_expm = np.array([grow(sm.stage_expm[i], [[1.0, c * h], [0.0, 1.0]], stage[i][:, 2])
                           for i, c in enumerate(NODES)])
    a = grow(sm.a, [[0.0, 1.0], [0.0, 0.0]], sm.b[:, 2])
    base = collocation.StepMatrices(
        h=h, a=a, b=inputs(sm.b), expm_h=expm_h, weights=inputs(sm.weights),
        stage_expm=stage_expm, stage_weights=inputs(sm.stage_weights),
        rotation=(1.0, 0.0), stage_rotation=sm.stage_rotation)
    return base, (column, stage, sm.b)


def _branches(e, twist, rate):
    """Return ElastoBacklash.branch of arrays of twists and rates."""
    from .elements.elasto_backlash import DOUBLED, LINEAR
    if e.lash == 0.0:
        return np.full(np.shape(twist), LINEAR)
    half = 0.5 * e.lash
    side = np.where(twist > half, 1, np.where(twist < -half, -1, 0))
    tc = e.stiffness * (twist - side * half)
    td = e.damping * rate
    gap = (side == 0) | (side * (tc + td) <= 0.0)
    doubled = side * td > side * tc
    return np.where(gap, 0, side * np.where(doubled, DOUBLED, LINEAR))
