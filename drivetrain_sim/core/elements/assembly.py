"""
The assembly: a described chain of elements into the matrices of its equations.

A Description names inertias, couplings (spring-dampers, ideal gears),
absorbers, the engine's orders and where the engine torque and the road load
act. assemble() gives, for the coordinates q that remain once every ideal
gear is eliminated (one a rigid group, the angle of its first inertia),

    M q'' + C q' + K q = Tᵀ_e·Te − Tᵀ_l·Tload,   φ = T·q

with T the map from coordinates to every inertia's angle (one factor a row:
the product of the gear ratios from the group's first inertia), M = Tᵀ·J·T
diagonal, and each spring adding k·g·gᵀ to K (d·g·gᵀ to C) with g the
gradient of its twist φ_a/ratio − φ_b. The paper's chain (paper()) comes out
as model.matrices gives it, to the bit.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import unknown_name
from ..model import Drivetrain, ParameterError
from .absorber import SpringAbsorber
from .excitation import Order
from .inertia import Inertia
from .pendulum import PendulumAbsorber
from .spring_damper import SpringDamper

#: The element kinds with a state-dependent torque that the steppers take.
STEPPED_TORQUES = (PendulumAbsorber,)


@dataclass(frozen=True)
class Description:
    """
    A drivetrain as a user describes it (files.description reads it from YAML).

    inertias from the engine to the road; couplings: SpringDamper and
    IdealGear; absorbers: SpringAbsorber and PendulumAbsorber; orders: the engine's Order table;
    engine, load: the inertias the engine torque and the road load act on
    (empty: the first and the last of `inertias`).
    """

    inertias: tuple
    couplings: tuple = ()
    absorbers: tuple = ()
    orders: tuple = ()
    engine: str = ''
    load: str = ''

    @property
    def elements(self):
        """Every element, in the order of the description."""
        return self.inertias + self.couplings + self.absorbers + self.orders

    @property
    def engine_inertia(self):
        """Name of the inertia the engine torque acts on."""
        return self.engine or self.inertias[0].name

    @property
    def load_inertia(self):
        """Name of the inertia the road load acts on."""
        return self.load or self.inertias[-1].name

    def element(self, name):
        """Return the element of this name (ParameterError with did-you-mean if none)."""
        for e in self.elements:
            if e.name == name:
                return e
        raise ParameterError(unknown_name(name, [e.name for e in self.elements], 'element'))

    def with_values(self, changes):
        """Return a copy with {'element.key': value} applied (checked)."""
        by_element = {}
        for full, value in changes.items():
            name, _, key = full.rpartition('.')
            by_element.setdefault(name, {})[key] = value
        groups = []
        for group in (self.inertias, self.couplings, self.absorbers, self.orders):
            # A group with no change stays the same tuple (what is cached by it stays valid).
            if any(e.name in by_element for e in group):
                group = tuple(e.with_values(**by_element.pop(e.name)) if e.name in by_element
                              else e for e in group)
            groups.append(group)
        for name in by_element:
            self.element(name)
        return Description(*groups, engine=self.engine, load=self.load)


@dataclass(frozen=True)
class Assembly:
    """
    The matrices of a Description (see the module docstring).

    names: every inertia (the described ones, then the absorbers' discs);
    coordinates: the first inertia of each rigid group; transform: T (inertias ×
    coordinates); mass, damping, stiffness: M, C, K; spring_names and twists:
    each spring's element name and the row g of its twist (twist = g·q);
    engine, load: the inertias' indices in names.
    """

    description: Description
    names: tuple
    coordinates: tuple
    transform: np.ndarray
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    spring_names: tuple
    twists: np.ndarray
    spring_stiffness: np.ndarray
    spring_damping: np.ndarray
    engine: int
    load: int
    #: The pendulum absorbers: (element, coordinate, factor) of each host, θ = factor·q.
    pendulums: tuple = ()

    @property
    def size(self):
        """Coordinates of the chain (its degrees of freedom)."""
        return len(self.coordinates)

    def coordinate_of(self, index):
        """Return (coordinate, factor) of inertia `index`: φ = factor·q[coordinate]."""
        return _coordinate_of(self.transform, index)

    def load_springs(self):
        """
        Return the weights w (springs) of the torque into the load inertia: Σ w·spring torque.

        The coupling into the vehicle side (the paper's shaft torque M; the
        RWD car's two tyres): +1 for a spring whose b end is the load inertia
        (its torque drives it), −1/ratio for one whose a end is.
        """
        load = self.names[self.load]
        weights = np.zeros(len(self.spring_names))
        for k, name in enumerate(self.spring_names):
            for spring in self.description.element(name).springs():
                if spring.b == load:
                    weights[k] += 1.0
                elif spring.a == load:
                    weights[k] -= 1.0 / spring.ratio
        return weights

    def state_matrix(self):
        """
        First-order form x' = A·x + B·u, x = (q1, q1', q2, q2', …), u = (Te, −Tload).

        The paper's order (φ1, φ1', φ2, φ2', φn, φn'); for its chain the same
        numbers as model.state_matrix.
        """
        n = self.size
        a = np.zeros((2 * n, 2 * n))
        b = np.zeros((2 * n, 2))
        masses = np.diag(self.mass)
        for i in range(n):
            a[2 * i, 2 * i + 1] = 1.0
            row = np.empty(2 * n)
            row[0::2] = -self.stiffness[i]
            row[1::2] = -self.damping[i]
            a[2 * i + 1] = row / masses[i]
            b[2 * i + 1, 0] = self.transform[self.engine, i] / masses[i]
            b[2 * i + 1, 1] = self.transform[self.load, i] / masses[i]
        return a, b


def _groups(names, constraints):
    """Return {inertia: (root, factor)}: φ = factor·φ_root, from the rigid constraints."""
    where = {n: (n, 1.0) for n in names}
    for a, b, ratio in constraints:
        ra, fa = where[a]
        rb, fb = where[b]
        # φ_a = ratio·φ_b: fa·q_ra = ratio·fb·q_rb.
        if ra == rb:
            if abs(fa - ratio * fb) > 1e-12 * abs(fa):
                raise ParameterError(f'gears between {a} and {b}: the ratios around the loop '
                                     'disagree (the chain would lock)')
            continue
        keep, drop = sorted((ra, rb), key=names.index)
        # Express the dropped group's root in the kept root: q_drop = s·q_keep.
        s = fa / (ratio * fb) if keep == ra else ratio * fb / fa
        for n, (r, f) in list(where.items()):
            if r == drop:
                where[n] = (keep, f * s)
    return where


def assemble(d: Description) -> Assembly:
    """Assemble M, C, K and T of a Description (ParameterError naming the element if wrong)."""
    if not d.inertias:
        raise ParameterError('a drivetrain needs at least one inertia')
    parts = [(e.name, j) for e in d.inertias + d.absorbers for (_, j) in e.inertias()]
    names = [n for n, _ in parts]
    seen = set()
    for e in d.elements:
        if e.name in seen:
            raise ParameterError(f'{e.name}: two elements have this name')
        seen.add(e.name)
        for other in e.connects():
            if other not in names or other in {a.name for a in d.absorbers}:
                raise ParameterError(f'{e.name}: ' + unknown_name(
                    other, [i.name for i in d.inertias], 'inertia'))
        if e.torque() is not None and not isinstance(e, STEPPED_TORQUES):
            raise ParameterError(f'{e.name}: a {e.KIND} adds a state-dependent torque, '
                                 'which the steppers do not take yet')
        if isinstance(e, SpringDamper) and len(set(e.between)) != 2:
            raise ParameterError(f'{e.name}.between = {list(e.between)!r} is not allowed: '
                                 'two different inertias')
    for role, name in (('engine', d.engine), ('load', d.load)):
        if name and name not in names:
            raise ParameterError(f'{role}: ' + unknown_name(name, names, 'inertia'))
    where = _groups(names, [c for e in d.couplings for c in e.constraints()])
    coordinates = [n for n in names if where[n][0] == n]
    t = np.zeros((len(names), len(coordinates)))
    for i, n in enumerate(names):
        root, factor = where[n]
        t[i, coordinates.index(root)] = factor
    inertia = np.array([j for _, j in parts])
    mass = np.zeros((len(coordinates),) * 2)
    for i in range(len(names)):
        mass += inertia[i] * np.outer(t[i], t[i])
    springs = [(e.name, s) for e in d.couplings + d.absorbers for s in e.springs()]
    twists = np.array([t[names.index(s.a)] / s.ratio - t[names.index(s.b)]
                       for _, s in springs]).reshape(len(springs), len(coordinates))
    stiffness = np.zeros_like(mass)
    damping = np.zeros_like(mass)
    for (_, s), g in zip(springs, twists):
        stiffness += s.stiffness * np.outer(g, g)
        damping += s.damping * np.outer(g, g)
    _check_connected(d, coordinates, stiffness, names)
    pendulums = tuple((e,) + _coordinate_of(t, names.index(e.on)) for e in d.absorbers
                      if isinstance(e, PendulumAbsorber))
    return Assembly(
        description=d, names=tuple(names), coordinates=tuple(coordinates), transform=t,
        mass=mass, damping=damping, stiffness=stiffness,
        spring_names=tuple(n for n, _ in springs), twists=twists,
        spring_stiffness=np.array([s.stiffness for _, s in springs]),
        spring_damping=np.array([s.damping for _, s in springs]),
        engine=names.index(d.engine_inertia), load=names.index(d.load_inertia),
        pendulums=pendulums)


def _coordinate_of(transform, index):
    """Return (coordinate, factor) of inertia `index`, as Assembly.coordinate_of."""
    row = transform[index]
    c = int(np.flatnonzero(row)[0])
    return c, float(row[c])


def _check_connected(d, coordinates, stiffness, names):
    """Refuse a chain that falls apart: every coordinate reached from the first by springs."""
    reached, todo = {0}, [0]
    while todo:
        i = todo.pop()
        for j in np.flatnonzero(stiffness[i]):
            if j not in reached:
                reached.add(int(j))
                todo.append(int(j))
    if len(reached) != len(coordinates):
        loose = [coordinates[i] for i in range(len(coordinates)) if i not in reached]
        raise ParameterError(f'{loose[0]}: this inertia is connected to nothing '
                             '(add a coupling to it)')


def paper(p: Drivetrain = Drivetrain()) -> Description:
    """
    Describe the paper's three-mass car: engine, shaft, vehicle, absorber on engine.

    Its assembly gives model.matrices(p) and model.state_matrix(p) (when the
    absorber is on); an engine order p.excitation_order > 0 becomes its one Order.
    """
    orders = ((Order('excitation', order=p.excitation_order,
                     amplitude=p.excitation_amplitude),)
              if p.excitation_order > 0.0 else ())
    absorbers = ((SpringAbsorber('absorber', on='engine', stiffness=p.absorber_stiffness,
                                 inertia=p.absorber_inertia, damping=p.absorber_damping),)
                 if p.absorber_enabled else ())
    return Description(
        inertias=(Inertia('engine', p.engine_inertia), Inertia('vehicle', p.vehicle_inertia)),
        couplings=(SpringDamper('shaft', between=('engine', 'vehicle'),
                                stiffness=p.shaft_stiffness, damping=p.shaft_damping),),
        absorbers=absorbers, orders=orders)
