"""
The modes of a chain with clutches, backlash and gearboxes: one linear system each.

The fine coordinates q_f are those of the chain with every ideal gear
eliminated (as elements.assembly does) but every clutch and gearbox left
free. A mode fixes, for each clutch, stuck (0) or slipping forward (+1) or
backward (−1); for each ElastoBacklash, its branch (elasto_backlash: the
gap, the spring and damper, the spring doubled, on either flank); for each
gearbox, its gear. Its stuck clutches and engaged gears are rigid
constraints that merge fine coordinates into the mode's q,

    q_f = P·q + r,

P from the constraints (as assembly._groups does for ideal gears) and r the
offsets the merge leaves (a slipped clutch's two sides stick at whatever
angle they have). In the mode the chain is linear:

    M q'' + C q' + K q = Pᵀ·(e·Te − l·Tload + Σ_slipping c_i·τ_i + F_lash − K_f·r)

M = Pᵀ M_f P, K = Pᵀ K_f P, C = Pᵀ C_f P with K_f, C_f the fine springs of
the mode's branches, τ_i the slipping clutches' friction torques (inputs,
state-dependent like the engine torque) and the last two terms constant in
the mode. No ROS.
"""

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from . import collocation, pendulum_step
from .elements.assembly import _groups, Description
from .elements.clutch import Clutch
from .elements.elasto_backlash import ElastoBacklash
from .elements.gearbox import Gearbox
from .model import ParameterError

#: A clutch's states in a mode key.
STUCK, FORWARD, BACKWARD = 0, 1, -1


@dataclass(frozen=True)
class Fine:
    """
    The fine coordinates of a Description and what every mode is built from.

    names: every inertia; coordinates: the fine roots; transform: φ = T·q_f;
    mass: M_f; springs: (element, Spring) each; twists: g of each spring;
    clutches, lashes, gearboxes: (index in springs for lashes) the switching
    elements; engine, load: (coordinate, factor) where Te and Tload act.
    """

    description: Description
    names: tuple
    coordinates: tuple
    transform: np.ndarray
    mass: np.ndarray
    springs: tuple
    twists: np.ndarray
    clutches: tuple
    lashes: tuple
    gearboxes: tuple
    engine: tuple
    load: tuple

    @property
    def size(self):
        """Return the number of fine coordinates."""
        return len(self.coordinates)

    def at(self, name):
        """Return (coordinate, factor) of the inertia `name`: φ = factor·q_f[coordinate]."""
        row = self.transform[self.names.index(name)]
        c = int(np.flatnonzero(row)[0])
        return c, float(row[c])

    def side_rows(self, element):
        """Return the rows of φa and φb of a two-sided element in q_f."""
        a, b = element.between
        return self.transform[self.names.index(a)], self.transform[self.names.index(b)]


def fine(d: Description) -> Fine:
    """Build the Fine coordinates of a Description (its ideal gears eliminated)."""
    parts = [(e.name, j) for e in d.inertias + d.absorbers for (_, j) in e.inertias()]
    names = [n for n, _ in parts]
    switching = (Clutch, Gearbox)
    rigid = [c for e in d.couplings if not isinstance(e, switching) for c in e.constraints()]
    where = _groups(names, rigid)
    coordinates = [n for n in names if where[n][0] == n]
    t = np.zeros((len(names), len(coordinates)))
    for i, n in enumerate(names):
        root, factor = where[n]
        t[i, coordinates.index(root)] = factor
    mass = sum(j * np.outer(t[i], t[i]) for i, (_, j) in enumerate(parts))
    springs = tuple((e, s) for e in d.couplings + d.absorbers for s in e.springs())
    twists = np.array([t[names.index(s.a)] / s.ratio - t[names.index(s.b)]
                       for _, s in springs]).reshape(len(springs), len(coordinates))

    def at(name):
        row = t[names.index(name)]
        c = int(np.flatnonzero(row)[0])
        return c, float(row[c])

    return Fine(
        description=d, names=tuple(names), coordinates=tuple(coordinates), transform=t,
        mass=np.asarray(mass, float), springs=springs, twists=twists,
        clutches=tuple(e for e in d.couplings if isinstance(e, Clutch)),
        lashes=tuple(i for i, (e, _) in enumerate(springs) if isinstance(e, ElastoBacklash)),
        gearboxes=tuple(e for e in d.couplings if isinstance(e, Gearbox)),
        engine=at(d.engine_inertia), load=at(d.load_inertia))


@dataclass
class Mode:
    """
    One mode's linear system: P, M, the fine spring matrices, A and B, step matrices.

    inputs: the columns of B are (Te, −Tload, τ of each clutch, then one unit
    generalized force per mode coordinate, the constant terms); roots: the
    fine coordinate each mode coordinate is (factor 1).
    """

    key: tuple
    p: np.ndarray
    roots: tuple
    mass: np.ndarray
    mass_inverse: np.ndarray
    fine_stiffness: np.ndarray
    fine_damping: np.ndarray
    lash_force: np.ndarray
    inputs: np.ndarray
    a: np.ndarray
    b: np.ndarray
    matrices: dict

    @property
    def size(self):
        """Return the number of mode coordinates."""
        return self.p.shape[1]

    def step_matrices(self, h):
        """Return the collocation.StepMatrices of this mode at step h (cached)."""
        m = self.matrices.get(h)
        if m is None:
            m = self.matrices[h] = collocation.step_matrices_of(self.a, self.b, h)
        return m

    def constant_force(self, r):
        """Return the constant generalized force of the mode with offsets r (mode coords)."""
        return self.p.T @ (self.lash_force - self.fine_stiffness @ r)

    def project(self, q_f, v_f, fine_mass):
        """Return (q, v, r): the fine motion in this mode, its momentum kept (Pᵀ M_f v_f)."""
        q = q_f[list(self.roots)]
        r = q_f - self.p @ q
        v = self.mass_inverse @ (self.p.T @ (fine_mass @ v_f))
        return q, v, r


def constraint_matrix(f: Fine, clutches, gears):
    """Return (P, roots) of the stuck clutches (state 0) and the gears (0: neutral)."""
    pairs = []
    for c, state in zip(f.clutches, clutches):
        if state == 0:
            pairs.append((c.between, 1.0))
    for g, gear in zip(f.gearboxes, gears):
        if gear:
            pairs.append((g.between, g.ratios[gear - 1]))
    coords = list(f.coordinates)
    constraints = []
    for (a, b), ratio in pairs:
        (ca, fa), (cb, fb) = f.at(a), f.at(b)
        # fa·q[ca] = ratio·fb·q[cb]: q[ca] = (ratio·fb/fa)·q[cb].
        constraints.append((coords[ca], coords[cb], ratio * fb / fa))
    try:
        where = _groups(coords, constraints)
    except ParameterError:
        raise ParameterError('the stuck clutches and engaged gears lock the chain '
                             '(their ratios around a loop disagree)') from None
    roots = [c for c in coords if where[c][0] == c]
    p = np.zeros((len(coords), len(roots)))
    for i, c in enumerate(coords):
        root, factor = where[c]
        p[i, roots.index(root)] = factor
    return p, tuple(coords.index(r) for r in roots)


def clutch_rows(f: Fine):
    """Return, for each clutch, c_i (its torque's generalized force) and w_i (its slip row)."""
    rows = []
    for c in f.clutches:
        ra, rb = f.side_rows(c)
        rows.append((rb - ra, ra - rb))
    return rows


def build(f: Fine, key) -> Mode:
    """Build the Mode of key = (clutch states, lash branches, gears)."""
    clutches, branches, gears = key
    p, roots = constraint_matrix(f, clutches, gears)
    n = f.size
    ks, cs = np.zeros((n, n)), np.zeros((n, n))
    lash_force = np.zeros(n)
    branch_of = dict(zip(f.lashes, branches))
    for i, ((e, s), g) in enumerate(zip(f.springs, f.twists)):
        if i in branch_of:
            k, d, offset = e.branch_terms(branch_of[i]) if e.lash else (
                s.stiffness, s.damping, 0.0)
        else:
            k, d, offset = s.stiffness, s.damping, 0.0
        ks += k * np.outer(g, g)
        cs += d * np.outer(g, g)
        # τ = k·(g·q − offset) + d·g·q': the offset's part is the constant force k·offset·g.
        lash_force += k * offset * g
    mass = p.T @ f.mass @ p
    inverse = np.linalg.inv(mass)
    (ce, fe), (cl, fl) = f.engine, f.load
    e_col, l_col = np.zeros(n), np.zeros(n)
    e_col[ce], l_col[cl] = fe, fl
    generalized = np.column_stack([e_col, l_col] + [c for c, _ in clutch_rows(f)])
    inputs = p.T @ generalized
    m = p.shape[1]
    kk, cc = inverse @ (p.T @ ks @ p), inverse @ (p.T @ cs @ p)
    a = np.zeros((2 * m, 2 * m))
    a[0::2, 1::2] = np.eye(m)
    a[1::2, 0::2] = -kk
    a[1::2, 1::2] = -cc
    b = np.zeros((2 * m, inputs.shape[1] + m))
    b[1::2, :inputs.shape[1]] = inverse @ inputs
    b[1::2, inputs.shape[1]:] = inverse
    return Mode(key=key, p=p, roots=roots, mass=mass, mass_inverse=inverse,
                fine_stiffness=ks, fine_damping=cs, lash_force=lash_force, inputs=inputs,
                a=a, b=b, matrices={})


def pendulum_hosts(m: Mode, hosts):
    """
    Return each pendulum's (element, mode coordinate, factor): θ = factor·q[coordinate].

    hosts: (element, fine coordinate, factor) each; a mode's P has one entry
    a row, so a host is one mode coordinate (with what is stuck to it).
    """
    out = m.matrices.get('hosts')
    if out is None:
        out = []
        for e, c, f in hosts:
            j = int(np.flatnonzero(m.p[c])[0])
            out.append((e, j, f * float(m.p[c, j])))
        out = m.matrices['hosts'] = tuple(out)
    return out


def pendulum_matrices(m: Mode, hosts, a, h):
    """
    Return the pendulum_step.PendulumMatrices of mode m's state matrix a at step h (cached).

    a: the mode's own A, or its augmented one (hybrid_compiled: one more
    coordinate held at 1); the mode's mass matrix is diagonal (the fine
    masses are, and P merges coordinates), which pendulum_step reads.
    """
    cache = ('pendulums', h, a.shape[0])
    pm = m.matrices.get(cache)
    if pm is None:
        masses = np.ones(a.shape[0] // 2)
        masses[:m.size] = np.diag(m.mass)
        shim = SimpleNamespace(pendulums=pendulum_hosts(m, hosts), mass=np.diag(masses))
        pm = m.matrices[cache] = pendulum_step.pendulum_matrices(shim, a, h)
    return pm
