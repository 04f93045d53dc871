"""The interface every element has: a name, its quantities with units and ranges, its parts."""

from dataclasses import dataclass, fields, replace
import math
from typing import ClassVar

from ..model import ParameterError


@dataclass(frozen=True)
class Quantity:
    """One physical quantity of an element kind: key, unit, range, meaning, default."""

    key: str
    unit: str
    low: float
    high: float
    description: str
    default: float = None

    def check(self, element_name, value):
        """Refuse a value that is not a finite number in [low, high]; return it as a float."""
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or not self.low <= value <= self.high):
            raise ParameterError(
                f'{element_name}.{self.key} = {value!r} is not allowed: it must be a number '
                f'in [{self.low:g}, {self.high:g}] {self.unit}'.rstrip())
        return float(value)


@dataclass(frozen=True)
class Spring:
    """
    A linear spring-damper between two inertias, as the assembly takes it.

    twist = φ_a / ratio − φ_b: the spring sits behind an ideal gear of `ratio`
    at a's side (ratio 1: none), so its stiffness and damping are those of
    the physical shaft on b's side.
    """

    a: str
    b: str
    stiffness: float
    damping: float
    ratio: float = 1.0


@dataclass(frozen=True)
class Element:
    """
    Base of every element kind: name and the quantities of QUANTITIES as fields.

    An element kind lists its quantities in QUANTITIES (their fields have the
    same names) and overrides the parts it has: inertias() (new inertias, by
    name), constraints() (rigid (a, b, ratio): φ_a = ratio·φ_b), springs().
    """

    KIND: ClassVar[str] = ''
    QUANTITIES: ClassVar[tuple] = ()
    #: True where __post_init__ checks of the quantities only each one's range (with_values
    #: then checks only those it changes); False: it rebuilds the element (replace()).
    ONLY_QUANTITY_CHECKS: ClassVar[bool] = False
    name: str

    def __post_init__(self):
        """Check every quantity against its range; the error names element and key."""
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ParameterError(f'element name {self.name!r} is not allowed: it must be a '
                                 'word of letters, digits and _ (it names parameters)')
        for q in self.QUANTITIES:
            object.__setattr__(self, q.key, q.check(self.name, getattr(self, q.key)))

    def values(self):
        """Return the quantities by key."""
        return {q.key: getattr(self, q.key) for q in self.QUANTITIES}

    def with_values(self, **values):
        """Return a checked copy with some quantities changed."""
        known = _field_names(type(self))
        for key in values:
            if key not in known:
                raise ParameterError(f'{self.name}: unknown quantity {key!r}')
        if self.ONLY_QUANTITY_CHECKS and all(q in _quantity_keys(type(self)) for q in values):
            # Each changed quantity checked against its range, as __post_init__ would (it
            # checks nothing else that depends on them), without rebuilding the element.
            new = object.__new__(type(self))
            new.__dict__.update(self.__dict__)
            for q in self.QUANTITIES:
                if q.key in values:
                    object.__setattr__(new, q.key, q.check(self.name, values[q.key]))
            return new
        return replace(self, **values)

    def inertias(self):
        """Return the (name, inertia kg·m²) this element adds."""
        return ()

    def constraints(self):
        """Return the rigid constraints it adds, (a, b, ratio) for φ_a = ratio·φ_b."""
        return ()

    def springs(self):
        """Return the Springs it adds."""
        return ()

    def connects(self):
        """Return the names of the inertias it attaches to (checked by the assembly)."""
        return ()

    def torque(self):
        """
        Return the state-dependent torque this element adds, or None (every linear kind).

        The place of the kinds the matrices cannot hold (a clutch's friction,
        backlash, a pendulum absorber's own states): an object giving the
        torque between its inertias from their angles and speeds (and, with
        states of its own, their derivatives), which the steppers add to u(x)
        as they add the engine's orders. The assembly takes the kinds of
        assembly.STEPPED_TORQUES (the pendulum absorber: pendulum_step.py) and
        refuses the others.
        """
        return None

    def piecewise(self):
        """
        Return what the stepper switches in this element, or None (every smooth kind).

        A clutch (stuck, slipping), backlash (its branches) and a gearbox
        (its gear) are linear in pieces: hybrid.HybridSimulator steps each
        piece exactly as a mode of its own (docs/model.md, "Clutch, backlash,
        gearbox"); their constraints() and springs() are the linearization
        the frequency tools take.
        """
        return None


_FIELDS, _QUANTITY_KEYS = {}, {}


def _field_names(kind):
    """Return the set of a dataclass kind's field names (cached)."""
    names = _FIELDS.get(kind)
    if names is None:
        names = _FIELDS[kind] = frozenset(f.name for f in fields(kind))
    return names


def _quantity_keys(kind):
    """Return the set of an element kind's quantity keys (cached)."""
    keys = _QUANTITY_KEYS.get(kind)
    if keys is None:
        keys = _QUANTITY_KEYS[kind] = frozenset(q.key for q in kind.QUANTITIES)
    return keys
