"""
The compiled per-step kernel (_kernel.c) and what it needs from the Simulator.

The Simulator's state-dependent path (an engine order, a road load, a
throttle through the engine map) steps in Python one physics step at a
time (collocation.step); the kernel takes many steps in one call, the same
step in the same order (docs/kernel.md), and releases the GIL for the long
calls. It knows the torque models of loads.py (ConstantTorque,
ThrottleTorque of an EngineMap, RoadLoad); any other speed-dependent object
steps in Python.

The extension is built by setup.py (optional: where no compiler is found,
the package installs without it). Where it is missing, or with
DRIVETRAIN_SIM_KERNEL=python in the environment, everything runs the
pure-Python path, which stays the reference (test/core/test_kernel.py holds the
two to 1e-12); `status()` says which runs and why. No ROS imports.
"""

import math
import os

import numpy as np

from .collocation import ITERATIONS, NODES
from .loads import (ConstantTorque, EngineMap, IdleGovernor, RoadLoad, ThrottleTorque,
                    _ROLLING_RAMP)
from .model import STANDARD_GRAVITY

try:
    from . import _kernel
    _MISSING = ''
except ImportError as error:      # not built (no compiler) or not importable here
    _kernel = None
    _MISSING = f'the compiled kernel is not available ({error})'

# Layout of the scalars buffer (the enums in _kernel.c).
(S_ORDER, S_AMPLITUDE, S_PHASE_OFFSET, S_ABSORBER, S_ENGINE_KIND, S_ENGINE_VALUE,
 S_LOAD_KIND, S_LOAD_VALUE, S_ROLLING, S_CLIMBING, S_AERO, S_RATIO, S_RAMP, S_STEPS,
 S_FAULT, S_SIZE) = range(16)
MATRICES = 236
ENGINE_CONSTANT, ENGINE_THROTTLE = 0, 1
_NO_MAP = np.zeros(7)            # two points: speeds, torques, one slope; no governor

if _kernel is not None and (_kernel.SCALARS, _kernel.MATRICES, _kernel.ITERATIONS) != (
        S_SIZE, MATRICES, ITERATIONS):
    _kernel, _MISSING = None, 'the compiled kernel is stale: rebuild the package'


def wanted() -> bool:
    """Tell whether the compiled kernel is asked for (DRIVETRAIN_SIM_KERNEL != 'python')."""
    return os.environ.get('DRIVETRAIN_SIM_KERNEL', 'compiled') != 'python'


def available() -> bool:
    """Tell whether the compiled kernel can run in this process."""
    return _kernel is not None and wanted()


def status() -> str:
    """One line: which stepping runs for the state-dependent path, and why."""
    if _kernel is None:
        return f'{_MISSING}: the state-dependent path steps in Python (slower)'
    if not wanted():
        return ('DRIVETRAIN_SIM_KERNEL=python: the state-dependent path steps in Python '
                '(slower)')
    return 'the state-dependent path steps in the compiled kernel'


def pack(m):
    """Pack the StepMatrices m in the kernel's layout (M_* in _kernel.c), one float64 array."""
    return np.ascontiguousarray(np.concatenate([
        m.expm_h.ravel(), m.weights.ravel(), m.stage_expm.ravel(), m.stage_weights.ravel(),
        m.a.ravel(), m.b.ravel(), np.asarray(m.rotation, float), m.stage_rotation.ravel(),
        [c * m.h for c in NODES]]))


class Kernel:
    """The kernel's buffers for one Simulator: scalars, the engine map, the matrices."""

    def __init__(self):
        """Start with empty buffers; the set_* methods fill them."""
        self.scalars = np.zeros(S_SIZE)
        self.engine_map = _NO_MAP
        #: A one-cycle schedule of the engine set by set_engine (a call a cycle).
        self.mode = np.zeros(1, dtype=np.int8)
        self.value = np.zeros(1)
        self.end = np.zeros(1, dtype=np.int64)
        self._map_of = None
        self._load_of = None
        self._matrices_of = None
        self._packed = None

    @staticmethod
    def supports_map(engine_map, load):
        """Tell whether the kernel knows a throttle through this map, with this load."""
        governed = type(engine_map) is IdleGovernor and type(engine_map.engine_map) is EngineMap
        return ((type(engine_map) is EngineMap or governed)
                and type(load) in (ConstantTorque, RoadLoad))

    @classmethod
    def supports(cls, engine, load):
        """Tell whether the kernel knows these torque models (else: step in Python)."""
        if type(engine) is ThrottleTorque:
            return cls.supports_map(engine.engine_map, load)
        return type(engine) is ConstantTorque and type(load) in (ConstantTorque, RoadLoad)

    def set_engine(self, engine):
        """Put the engine's torque model into the one-cycle schedule."""
        if engine.depends_on_speed:
            self.mode[0], self.value[0] = ENGINE_THROTTLE, engine.throttle
            self.set_map(engine.engine_map)
        else:
            self.mode[0], self.value[0] = ENGINE_CONSTANT, engine.value

    def set_map(self, engine_map):
        """
        Use this engine map's full-load table (speeds rpm, torques N·m, the slopes).

        Then the idle governor's speed and band (loads.IdleGovernor; 0, 0: none):
        two numbers more, so the kernel's (length + 1) // 3 is still the
        table's points.
        """
        if engine_map is not self._map_of:
            governed = type(engine_map) is IdleGovernor
            table = engine_map.engine_map if governed else engine_map
            speeds = np.asarray(table.speeds_rpm, float)
            torques = np.asarray(table.torques, float)
            # The slopes as np.interp computes them: (f[j+1] - f[j]) / (x[j+1] - x[j]).
            slopes = (torques[1:] - torques[:-1]) / (speeds[1:] - speeds[:-1])
            idle = [engine_map.idle_speed, engine_map.band] if governed else [0.0, 0.0]
            self.engine_map = np.ascontiguousarray(np.concatenate([speeds, torques, slopes,
                                                                   idle]))
            self._map_of = engine_map

    def set_load(self, load):
        """Put the load's torque model into the scalars."""
        if load is self._load_of:
            return
        self._load_of = load
        s = self.scalars
        if not load.depends_on_speed:
            s[S_LOAD_KIND], s[S_LOAD_VALUE] = 0, load.value
            return
        weight = load.mass * STANDARD_GRAVITY
        s[S_LOAD_KIND] = 1
        s[S_ROLLING] = weight * load.rolling_resistance * math.cos(load.grade)
        s[S_CLIMBING] = weight * math.sin(load.grade)
        s[S_AERO] = 0.5 * load.air_density * load.drag_area
        s[S_RATIO] = load.wheel_radius / load.final_drive_ratio
        s[S_RAMP] = _ROLLING_RAMP

    def advance(self, z, matrices, order, amplitude, phase_offset, absorber, steps, ends, out,
                every, modes, values):
        """
        Run cycles on z in place; return (cycles done, fault).

        matrices: the collocation.StepMatrices; steps: the Simulator's step
        count so far (for the renormalization); ends: int64 cumulative steps
        at each cycle's end. Cycle c runs the engine modes[c]/values[c] (a
        throttle through the map set_map gave, or a constant torque); a
        non-finite state at a cycle's end stops the call (fault True). out:
        rows of z after every `every`-th step (every 0: at each cycle's end),
        or None.
        """
        if matrices is not self._matrices_of:
            self._packed, self._matrices_of = pack(matrices), matrices
        if (modes is not self.mode and self.engine_map is _NO_MAP
                and np.any(modes == ENGINE_THROTTLE)):
            raise ValueError('a throttle schedule needs an engine map (set_map)')
        s = self.scalars
        s[S_ORDER], s[S_AMPLITUDE], s[S_PHASE_OFFSET] = order, amplitude, phase_offset
        s[S_ABSORBER] = 1.0 if absorber else 0.0
        s[S_STEPS] = steps
        done = _kernel.advance(z, self._packed, s, self.engine_map, modes, values, ends, out,
                               every)
        return done, bool(s[S_FAULT])


# Layout of a chain's scalars (the paper's, then CS_* in _kernel.c) and of its orders.
(CS_STATES, CS_ENGINE_INDEX, CS_ENGINE_FACTOR, CS_LOAD_INDEX, CS_LOAD_FACTOR, CS_CRANK_OFFSET,
 CS_ORDERS, CS_MAX_MULTIPLE, CS_UNIT, CS_HELD, CS_SIZE) = range(S_SIZE, S_SIZE + 11)
(O_ORDER, O_AMPLITUDE, O_PHASE, O_COS_PHASE, O_SIN_PHASE, O_PER_MEAN, O_MULTIPLE, O_POINTS,
 O_TABLE, O_STRIDE) = range(10)
#: The most states (2 a coordinate) and the highest multiple of 1/2 the kernel takes.
CHAIN_MAX_STATES, CHAIN_MAX_MULTIPLE = 64, 64

# Layout of the pendulums' buffer (PH_*, PD_* in _kernel.c) and the most a chain takes.
PH_COUNT, PH_H, PH_PHASE, PH_MAX_SUBSTEPS, PH_SIZE = range(5)
(PD_COORDINATE, PD_FACTOR, PD_PER_MASS, PD_RATIO, PD_SWING_INERTIA, PD_HOST_INERTIA,
 PD_DAMPING, PD_TRAVEL, PD_STOP_STIFFNESS, PD_STRIDE) = range(10)
MAX_PENDULUMS = 8

if _kernel is not None and (getattr(_kernel, 'CHAIN_SCALARS', None), _kernel.CHAIN_MAX_STATES,
                            _kernel.ORDER_STRIDE) != (CS_SIZE, CHAIN_MAX_STATES, O_STRIDE):
    _kernel, _MISSING = None, 'the compiled kernel is stale: rebuild the package'
if _kernel is not None and getattr(_kernel, 'PENDULUM_STRIDE', None) != PD_STRIDE:
    _kernel, _MISSING = None, 'the compiled kernel is stale: rebuild the package'


def pack_chain(m):
    """Pack a chain's StepMatrices in the layout advance_chain reads, one float64 array."""
    return np.ascontiguousarray(np.concatenate([
        m.expm_h.ravel(), m.weights.ravel(), m.stage_expm.ravel(), m.stage_weights.ravel(),
        m.a.ravel(), m.b.ravel(), [c * m.h for c in NODES], m.expm_h.T.ravel()]))


def pack_orders(orders):
    """
    Pack elements.excitation.Order rows (O_* in _kernel.c), then their speed tables.

    Return (buffer, highest multiple, unit): an order that is a multiple of
    1/2 is evaluated as a multiple (up to CHAIN_MAX_MULTIPLE) of the orders'
    unit, their largest common divisor among the multiples of 1/2.
    """
    rows = np.zeros((len(orders), O_STRIDE))
    tables = []
    offset = len(orders) * O_STRIDE
    halves = [int(2.0 * o.order) for o in orders if 2.0 * o.order == int(2.0 * o.order)]
    unit_halves = math.gcd(*halves) if halves else 1
    top = 0
    for row, o in zip(rows, orders):
        twice = 2.0 * o.order
        multiple = (int(twice) // unit_halves if twice == int(twice)
                    and int(twice) // unit_halves <= CHAIN_MAX_MULTIPLE else 0)
        top = max(top, multiple)
        row[:O_POINTS] = (o.order, o.amplitude, o.phase, math.cos(o.phase), math.sin(o.phase),
                          o.per_mean_torque, multiple)
        if o.speeds:
            speeds, scale = np.asarray(o.speeds), np.asarray(o.scale)
            slopes = (scale[1:] - scale[:-1]) / (speeds[1:] - speeds[:-1])
            row[O_POINTS], row[O_TABLE] = len(speeds), offset
            tables.append(np.concatenate([speeds, scale, slopes]))
            offset += len(tables[-1])
    buffer = np.ascontiguousarray(np.concatenate([rows.ravel()] + tables + [[0.0]]))
    return buffer, top, 0.5 * unit_halves


def pack_pendulums(pm):
    """Pack pendulum_step.PendulumMatrices in the layout advance_pendulum_chain reads."""
    from .pendulum_step import INTERVALS, MAX_SUBSTEPS, SUBSTEP_PHASE
    rows = np.zeros((len(pm.elements), PD_STRIDE))
    for row, e, c, f, per_mass in zip(rows, pm.elements, pm.coordinate, pm.factor,
                                      pm.per_mass):
        row[:] = (c, f, per_mass, e.ratio, e.swing_inertia, e.mass * e.pivot_radius ** 2,
                  e.damping, e.travel, e.stop_stiffness)
    return np.ascontiguousarray(np.concatenate([
        [len(pm.elements), pm.h, SUBSTEP_PHASE, MAX_SUBSTEPS], rows.ravel(),
        pm.weights.ravel(), pm.stage_weights.ravel(), pm.poly.ravel(), INTERVALS]))


class ChainKernel(Kernel):
    """The kernel's buffers for one ChainSimulator (the paper's, plus the chain's)."""

    def __init__(self):
        """Start with empty buffers, the chain's scalars included."""
        super().__init__()
        self.scalars = np.zeros(CS_SIZE)
        self._orders_of = None
        self._orders = None

    def advance_chain(self, z, matrices, orders, crank_offset, engine_at, load_at, ends, out,
                      every, modes, values, held=None):
        """
        Run cycles of a chain on z in place; return (cycles done, fault); see advance().

        held: the index in z of a state set at each cycle's start to its
        second value, values[cycles + c] (None: none; values one a cycle).
        """
        self._chain_scalars(matrices, orders, crank_offset, engine_at, load_at, z, modes, held)
        s = self.scalars
        done = _kernel.advance_chain(z, self._packed, s, self.engine_map, self._orders, modes,
                                     values, ends, out, every)
        return done, bool(s[S_FAULT])

    def advance_pendulum_chain(self, z, w, matrices, pendulums, orders, crank_offset,
                               engine_at, load_at, ends, out, wout, every, modes, values,
                               held=None):
        """
        Run cycles of a chain with pendulum absorbers on z and w in place; see advance_chain.

        pendulums: its pendulum_step.PendulumMatrices; w: their (count, 2)
        states; wout: (rows, count, 2) beside out.
        """
        if pendulums is not getattr(self, '_pendulums_of', None):
            self._pendulums, self._pendulums_of = pack_pendulums(pendulums), pendulums
        self._chain_scalars(matrices, orders, crank_offset, engine_at, load_at, z, modes, held)
        done = _kernel.advance_pendulum_chain(
            z, self._packed, self.scalars, self.engine_map, self._orders, modes, values, ends,
            out, every, w, self._pendulums, wout)
        return done, bool(self.scalars[S_FAULT])

    def _chain_scalars(self, matrices, orders, crank_offset, engine_at, load_at, z, modes,
                       held=None):
        """Pack what a chain's call reads as advance_chain does."""
        if matrices is not self._matrices_of:
            self._packed, self._matrices_of = pack_chain(matrices), matrices
        if orders is not self._orders_of:
            self._orders, top, unit = pack_orders(orders)
            self._orders_of = orders
            s = self.scalars
            s[CS_ORDERS], s[CS_MAX_MULTIPLE], s[CS_UNIT] = len(orders), top, unit
        if (modes is not self.mode and self.engine_map is _NO_MAP
                and np.any(modes == ENGINE_THROTTLE)):
            raise ValueError('a throttle schedule needs an engine map (set_map)')
        s = self.scalars
        s[CS_STATES] = len(z) - 2
        s[CS_ENGINE_INDEX], s[CS_ENGINE_FACTOR] = engine_at
        s[CS_LOAD_INDEX], s[CS_LOAD_FACTOR] = load_at
        s[CS_CRANK_OFFSET] = crank_offset
        if held is not None and not 0 <= held < len(z) - 2:
            raise ValueError(f'held = {held}: the held state must be one of the chain\'s '
                             f'states, 0..{len(z) - 3}')
        s[CS_HELD] = 0 if held is None else held + 1
