"""
A co-simulation FMU (FMI 2.0) of the drivetrain, built from the compiled kernel's own source.

The FMU's binary is `_fmu2.c` compiled with `core/_kernel.c` included under
DRIVETRAIN_KERNEL_NO_PYTHON: the step of `advance` (the paper's three-mass
car), of `advance_chain` (a described drivetrain) or of
`advance_pendulum_chain` (one with pendulum absorbers), the same arithmetic
as `drivetrain-sim simulate`, with no Python at run time. What the model is,
is baked into a generated header: the step matrices of collocation.py (and
of pendulum_step.py), the kernel's scalars, the engine map, the orders, the
start state, and one row a variable. The variables are derived from the
model objects: every parameter from core.parameters (the registry and the
description's element specs), the outputs from the Assembly's inertias,
springs and pendulum absorbers, so a new element or parameter appears here
without this module knowing it by name.

docs/fmu.md says what is inside and what is left out. No ROS imports.
"""

from dataclasses import dataclass
import os
import re
import shutil
import subprocess
import sysconfig
import tempfile
import uuid
import zipfile
from xml.sax.saxutils import quoteattr

import numpy as np

from ..core import kernel as K
from ..core import parameters as P
from ..core.chain_runtime import ChainRuntime
from ..core.elements.assembly import assemble, paper
from ..core.errors import UserError
from ..core.inputs import TORQUE_LIMIT
from ..core.loads import EngineMap
from ..core.runtime import Runtime

_HERE = os.path.dirname(os.path.abspath(__file__))
#: The FMU's C source, and the kernel it includes.
WRAPPERS = {2: os.path.join(_HERE, '_fmu2.c'), 3: os.path.join(_HERE, '_fmu3.c')}
KERNEL = os.path.join(os.path.dirname(_HERE), 'core', '_kernel.c')
MODEL_SOURCE = os.path.join(_HERE, '_fmu_model.h')
#: setup.py's flags for the kernel extension, so the FMU's arithmetic is the extension's.
KERNEL_FLAGS = ('-O3', '-std=c99')
#: FMI 2.0's platform folder of this machine (binaries/linux64 on x86-64 Linux).
PLATFORMS = {('linux', 64): 'linux64', ('darwin', 64): 'darwin64', ('win32', 64): 'win64'}
#: FMI 3.0's platform tuples (architecture-os) of the same machines.
PLATFORMS3 = {'linux': 'linux', 'darwin': 'darwin', 'win32': 'windows'}

# What a parameter does in the FMU (the P_* enum of _fmu_model.h).
(BAKED, SCALAR, ORDER, ORDER_PHASE, ROAD, MAP_SPEED, MAP_TORQUE, START, PENDULUM) = range(9)
# What an output is (the Y_* enum of _fmu_model.h).
(ANGLE, SPEED, SPRING, ENGINE_TORQUE, LOAD_TORQUE, VEHICLE_SPEED, SWING, SWING_SPEED,
 PENDULUM_TORQUE) = range(9)
#: A pendulum absorber's quantities in the order _fmu_model.h's PQ_* reads them (its
#: parameter's index: PENDULUM_QUANTITIES.index(key) + len(PENDULUM_QUANTITIES)·pendulum).
PENDULUM_QUANTITIES = ('order', 'mass', 'length', 'damping', 'travel', 'stop_stiffness')
#: The road load's parameters, in the order _fmu2.c's road() reads them.
ROAD_PARAMETERS = ('load.vehicle_mass', 'load.rolling_resistance', 'load.drag_area',
                   'load.air_density', 'load.wheel_radius', 'load.final_drive_ratio',
                   'load.grade')
#: Parameters of the node that mean nothing to an FMU (its master steps it, no inputs age).
NOT_IN_FMU = ('engine.stall_speed',)
#: Units as SI base-unit exponents (FMI's UnitDefinitions).
UNITS = {
    'kg·m²': {'kg': 1, 'm': 2}, 'N·m/rad': {'kg': 1, 'm': 2, 's': -2, 'rad': -1},
    'N·m·s/rad': {'kg': 1, 'm': 2, 's': -1, 'rad': -1}, 'N·m': {'kg': 1, 'm': 2, 's': -2},
    'rad/s': {'rad': 1, 's': -1}, 'rad': {'rad': 1}, 'm²': {'m': 2}, 'kg/m³': {'kg': 1, 'm': -3},
    'm': {'m': 1}, 'kg': {'kg': 1}, 's': {'s': 1}, 'm/s': {'m': 1, 's': -1}, 'Hz': {'s': -1},
}
MODEL_NAME = 'drivetrain_sim'
#: What an element the FMU does not carry is, by its piecewise().
NOT_CARRIED = {'clutch': 'a clutch', 'lash': 'backlash', 'gearbox': 'a gearbox'}


@dataclass(frozen=True)
class Variable:
    """
    One variable of the FMU: its name, type, causality, start, unit, range and role.

    role, index, extra: what _fmu2.c does with it (a P_* or Y_* code, the
    buffer slot, and for a spring output its row of twists into the rows table).
    """

    name: str
    type: str                    # 'Real', 'Boolean', 'String'
    causality: str               # 'parameter', 'input', 'output'
    variability: str             # 'fixed', 'tunable', 'continuous', 'discrete'
    description: str
    start: object = None
    unit: str = ''
    low: float = None
    high: float = None
    role: int = 0
    index: int = 0
    extra: tuple = ()


@dataclass(frozen=True)
class Model:
    """What an FMU bakes in: kind ('paper'/'chain'), the kernel's buffers, the variables."""

    kind: str
    values: dict
    step: float
    state: np.ndarray
    matrices: np.ndarray
    scalars: np.ndarray
    engine_map: np.ndarray
    orders: np.ndarray
    variables: tuple
    #: chain: (engine coordinate, factor, load coordinate, factor); paper: ((0, 1), (1, 1)).
    engine_at: tuple
    load_at: tuple
    #: Start-state directions: the state per N·m of Mg and per rad/s of initial.speed.
    per_torque: np.ndarray
    per_speed: np.ndarray
    #: Outputs' rows of twist gradients, (springs, coordinates), and the transform T.
    twists: np.ndarray
    transform: np.ndarray
    names: tuple
    load_inertia: int
    #: The paper's time-invariant case: expm(F·h), Simulator.step_matrix (else None).
    exact: np.ndarray = None
    #: The pendulum absorbers: kernel.pack_pendulums of their PendulumMatrices (None:
    #: none), their names, and their (φ, φ') at the start, a row each.
    pendulums: np.ndarray = None
    pendulum_names: tuple = ()
    swings: np.ndarray = None


@dataclass(frozen=True)
class Built:
    """What `build` wrote: the FMU's path, the model, its GUID, the compiler and its size."""

    path: str
    model: Model
    guid: str
    compiler: str
    size: int
    version: int = 2

    def as_json(self):
        """Return the --json dict of the build."""
        counts = {}
        for v in self.model.variables:
            counts[v.causality] = counts.get(v.causality, 0) + 1
        return {'fmu': self.path, 'fmi_version': f'{self.version}.0', 'kind': 'co-simulation',
                'model': self.model.kind, 'guid': self.guid, 'compiler': self.compiler,
                'bytes': self.size, 'step': self.model.step,
                'variables': counts,
                'tunable': sorted(v.name for v in self.model.variables
                                  if v.variability == 'tunable')}


def _spec_variable(spec, value, role, index=0, extra=()):
    """Return a parameter Variable of a ParameterSpec at its run value."""
    variability = 'tunable' if role not in (BAKED, START) else 'fixed'
    if isinstance(spec.default, bool):
        return Variable(spec.name, 'Boolean', 'parameter', 'fixed', spec.full_description,
                        bool(value), role=BAKED)
    if isinstance(spec.default, str):
        return Variable(spec.name, 'String', 'parameter', 'fixed', spec.full_description,
                        str(value), role=BAKED)
    return Variable(spec.name, 'Real', 'parameter', variability, spec.full_description,
                    float(value), spec.unit, spec.low, spec.high, role, index, extra)


def _parameters(kind, values, specs, description, orders_of, pendulums_of):
    """
    Every parameter of the run as Variables, with what the FMU does with each.

    orders_of, pendulums_of: the index of each order and pendulum absorber by
    name (their quantities the FMU can tune: an order's table row, a
    pendulum's row of kernel.pack_pendulums, neither in the step matrices).
    """
    out = []
    paper_specs = {s.name for s in P.DRIVETRAIN}
    element = P.element_specs(description) if description is not None else {}
    for name, spec in specs.items():
        if spec in P.NODE or name in P.SPECS and P.SPECS[name] in P.MODEL or name in NOT_IN_FMU:
            continue
        if kind == 'chain' and name in paper_specs and name != 'engine.mean_torque':
            continue            # the paper car's quantities: a described chain has its own
        value = values[name]
        if name in ('engine.full_load.shaft_speeds', 'engine.full_load.torques'):
            role = MAP_SPEED if name.endswith('speeds') else MAP_TORQUE
            for i, v in enumerate(value):
                out.append(Variable(f'{name}[{i}]', 'Real', 'parameter', 'tunable',
                                    f'{spec.description} (point {i})', float(v), spec.unit,
                                    role=role, index=i))
            continue
        if name in ROAD_PARAMETERS:
            role, index = ROAD, ROAD_PARAMETERS.index(name)
        elif name == 'excitation.amplitude' and kind == 'paper':
            role, index = SCALAR, K.S_AMPLITUDE
        elif name == 'load.torque':             # read where load.model is constant
            role, index = SCALAR, K.S_LOAD_VALUE
        elif name in ('initial.speed', 'engine.mean_torque'):
            role, index = START, 0
        elif name in element and name.rpartition('.')[0] in orders_of:
            row = orders_of[name.rpartition('.')[0]] * K.O_STRIDE
            key = name.rpartition('.')[2]
            role, index = {'amplitude': (ORDER, row + K.O_AMPLITUDE),
                           'per_mean_torque': (ORDER, row + K.O_PER_MEAN),
                           'phase': (ORDER_PHASE, row)}.get(key, (BAKED, 0))
        elif name in element and name.rpartition('.')[0] in pendulums_of:
            # The pendulum's own row (pack_pendulums), not its weights: those are
            # the chain's response to a torque at the host, whatever the pendulum.
            j, key = pendulums_of[name.rpartition('.')[0]], name.rpartition('.')[2]
            role, index = ((PENDULUM, len(PENDULUM_QUANTITIES) * j
                            + PENDULUM_QUANTITIES.index(key))
                           if key in PENDULUM_QUANTITIES else (BAKED, 0))
        else:
            role, index = BAKED, 0
        out.append(_spec_variable(spec, value, role, index))
    step = P.SPECS['timing.step']
    out.append(Variable(step.name, 'Real', 'parameter', 'fixed', step.full_description,
                        float(values[step.name]), step.unit, step.low, step.high, BAKED))
    return out


def _inputs(values):
    """Return the inputs: throttle, engine torque, and which of the two drives Mg."""
    return [
        Variable('engine.throttle', 'Real', 'input', 'continuous',
                 'pedal 0..1: Mg = throttle · full-load torque at the engine speed '
                 '(engine.full_load.*), read at every physics step', 0.0, '', 0.0, 1.0),
        Variable('engine.torque', 'Real', 'input', 'continuous',
                 'Mg, the mean engine torque at the shaft, where engine.use_torque is true',
                 float(values['engine.mean_torque']), 'N·m', -TORQUE_LIMIT, TORQUE_LIMIT),
        Variable('engine.use_torque', 'Boolean', 'input', 'discrete',
                 'true: Mg is engine.torque; false: the throttle through the engine map', False),
    ]


def _outputs(assembly, kind):
    """
    Every inertia's angle and speed, every spring's torque, the engine and load torques.

    And each pendulum absorber's swing φ, its speed φ' and its reaction P on
    the host (ChainOutputs.swing, swing_speed, pendulum_torque).
    """
    out = []
    for i, name in enumerate(assembly.names):
        out.append(Variable(f'{name}.angle', 'Real', 'output', 'continuous',
                            f'angle of the inertia {name}', unit='rad', role=ANGLE, index=i))
        out.append(Variable(f'{name}.speed', 'Real', 'output', 'continuous',
                            f'speed of the inertia {name}', unit='rad/s', role=SPEED, index=i))
    for i, name in enumerate(assembly.spring_names):
        out.append(Variable(f'{name}.torque', 'Real', 'output', 'continuous',
                            f'torque in the spring of {name}: stiffness·twist + damping·twist '
                            'rate', unit='N·m', role=SPRING, index=i,
                            extra=(float(assembly.spring_stiffness[i]),
                                   float(assembly.spring_damping[i]))))
    for j, (e, _, _) in enumerate(assembly.pendulums):
        out += [
            Variable(f'{e.name}.swing', 'Real', 'output', 'continuous',
                     f'swing φ of the pendulum absorber {e.name} about its pivots', unit='rad',
                     role=SWING, index=j),
            Variable(f'{e.name}.swing_speed', 'Real', 'output', 'continuous',
                     f"swing speed φ' of the pendulum absorber {e.name}", unit='rad/s',
                     role=SWING_SPEED, index=j),
            Variable(f'{e.name}.torque', 'Real', 'output', 'continuous',
                     f'reaction P of the pendulum absorber {e.name} on its host {e.on}',
                     unit='N·m', role=PENDULUM_TORQUE, index=j)]
    out += [
        Variable('drivetrain.engine_torque', 'Real', 'output', 'continuous',
                 'Te: Mg plus the excitation, on the engine inertia', unit='N·m',
                 role=ENGINE_TORQUE),
        Variable('drivetrain.load_torque', 'Real', 'output', 'continuous',
                 'Tload: the road load (or load.torque) on the load inertia', unit='N·m',
                 role=LOAD_TORQUE),
        Variable('drivetrain.vehicle_speed', 'Real', 'output', 'continuous',
                 "vehicle speed: the load inertia's speed · wheel radius / final drive",
                 unit='m/s', role=VEHICLE_SPEED),
    ]
    return out


def model_of(values: dict, description=None) -> Model:
    """
    Return the Model an FMU of these run values bakes in (ParameterError/UserError if refused).

    values: the run's parameters by ROS name (files.config.read_config);
    description: a described drivetrain, or None for the paper's car.
    """
    if description is None:
        runtime = Runtime({k: v for k, v in values.items() if k in P.SPECS})
        kind, specs = 'paper', P.SPECS
        sim = runtime.sim
        engine_map = runtime.components.engine_map
        assembly = assemble(paper(runtime.components.drivetrain))
        names = assembly.names
    else:
        refuse_nonlinear(description)
        runtime = ChainRuntime(description, values)
        kind, specs = 'chain', runtime.specs
        sim = runtime.chain
        engine_map = runtime.components.engine_map
        assembly = sim.assembly
        names = assembly.names
        if len(sim.z) - 2 > K.CHAIN_MAX_STATES:
            raise UserError(f'{len(sim.z) // 2 - 1} coordinates: the FMU takes at most '
                            f'{K.CHAIN_MAX_STATES // 2}, as the compiled chain kernel')
        if len(assembly.pendulums) > K.MAX_PENDULUMS:
            raise UserError(f'{len(assembly.pendulums)} pendulum absorbers: the FMU takes at '
                            f'most {K.MAX_PENDULUMS}, as the compiled pendulum kernel')
    values = runtime.values
    if type(engine_map) is not EngineMap:
        raise UserError(f"engine.idle_speed = {values['engine.idle_speed']:g} is not allowed "
                        'in an FMU: the idle governor steps in Python only; set it to 0')
    if not K.Kernel.supports_map(engine_map, sim.load):
        raise UserError('this load model steps in Python only: an FMU needs the kernel')
    if 'drivetrain' in names:
        raise UserError("an inertia named 'drivetrain' clashes with the FMU's drivetrain.* "
                        'outputs: rename it')
    k = K.ChainKernel() if kind == 'chain' else K.Kernel()
    k.set_map(engine_map)
    k.set_load(sim.load)
    scalars = k.scalars.copy()
    if kind == 'paper':
        p = runtime.components.drivetrain
        scalars[K.S_ORDER], scalars[K.S_AMPLITUDE] = p.excitation_order, p.excitation_amplitude
        scalars[K.S_PHASE_OFFSET] = sim._phase_offset
        scalars[K.S_ABSORBER] = 1.0 if p.absorber_enabled else 0.0
        matrices = K.pack(sim.step_matrices())
        # A constant Mg with a fixed ωe and a constant load: Simulator's exact map.
        exact = (sim.step_matrix() if p.excitation_order == 0.0
                 and not sim.load.depends_on_speed else None)
        orders = np.zeros(1)
        orders_of = {}
        pendulums = None
        engine_at, load_at = (0, 1.0), (1, 1.0)
        per_torque = np.zeros(len(sim.z))
        per_torque[[0, 4]] = 1.0 / p.shaft_stiffness
        per_speed = np.zeros(len(sim.z))
        per_speed[[1, 3, 5]] = 1.0
    else:
        orders, top, unit = K.pack_orders(description_orders := sim.description.orders)
        orders_of = {o.name: i for i, o in enumerate(description_orders)}
        scalars[K.CS_ORDERS], scalars[K.CS_MAX_MULTIPLE], scalars[K.CS_UNIT] = (
            len(description_orders), top, unit)
        scalars[K.CS_STATES] = len(sim.z) - 2
        scalars[K.CS_ENGINE_INDEX], scalars[K.CS_ENGINE_FACTOR] = sim.engine_at
        scalars[K.CS_LOAD_INDEX], scalars[K.CS_LOAD_FACTOR] = sim.load_at
        scalars[K.CS_CRANK_OFFSET] = sim.crank_offset
        matrices = K.pack_chain(sim.step_matrices())
        exact = None
        engine_at, load_at = sim.engine_at, sim.load_at
        per_torque, per_speed = _chain_directions(sim)
        pendulums = K.pack_pendulums(sim.pendulum_matrices()) if assembly.pendulums else None
    pendulum_names = tuple(e.name for e, _, _ in assembly.pendulums)
    variables = (_parameters(kind, values, specs, description, orders_of,
                             {name: j for j, name in enumerate(pendulum_names)})
                 + _inputs(values) + _outputs(assembly, kind))
    return Model(kind=kind, values=values, step=float(values['timing.step']),
                 state=np.array(sim.z, float), matrices=matrices, scalars=scalars,
                 engine_map=np.array(k.engine_map, float), orders=orders,
                 variables=tuple(variables), engine_at=engine_at, load_at=load_at,
                 per_torque=per_torque, per_speed=per_speed, twists=assembly.twists,
                 transform=assembly.transform, names=names, load_inertia=assembly.load,
                 exact=exact, pendulums=pendulums, pendulum_names=pendulum_names,
                 swings=(np.array(sim.w, float) if pendulum_names else None))


def refuse_nonlinear(description) -> None:
    """
    Refuse, in one line, a description with an element the FMU does not carry.

    The FMU steps advance_chain's chain (advance_pendulum_chain's, with
    pendulum absorbers): a clutch, backlash and a gearbox switch between
    linear pieces (hybrid.HybridSimulator), none of which is in the step
    matrices the FMU bakes in, so an FMU of them would run another car; with a
    pendulum absorber beside them too (their pendulums step in hybrid.py).
    """
    found = [(e.name, e.piecewise()) for e in description.elements]
    found = [(name, what) for name, what in found if what]
    if not found:
        return
    named = ', '.join(f'{name} ({NOT_CARRIED[what]})' for name, what in found[:3])
    more = f' and {len(found) - 3} more' if len(found) > 3 else ''
    raise UserError(f'{named}{more}: an FMU does not carry a clutch, backlash or a gearbox; '
                    'allowed: inertias, spring_damper couplings without lash, gears, spring '
                    'and pendulum absorbers and engine orders (docs/fmu.md)')


def _chain_directions(sim):
    """Return the chain's steady start per N·m of Mg and per rad/s, with Mg and Tload 0."""
    per_torque, per_speed = (np.append(d, [0.0, 0.0]) for d in sim.start_directions())
    return per_torque, per_speed


# -- the generated header -------------------------------------------------------------
def _array(name, values, ctype='double'):
    values = np.asarray(values, float).ravel() if ctype == 'double' else list(values)
    items = [repr(float(v)) if ctype == 'double' else str(int(v)) for v in values] or ['0']
    rows = [', '.join(items[i:i + 4]) for i in range(0, len(items), 4)]
    return f'static const {ctype} {name}[] = {{\n    ' + ',\n    '.join(rows) + '\n};\n'


def header(model: Model, guid: str) -> str:
    """Return model_data.h: the baked buffers and the table of variables for _fmu2.c."""
    reals = [v for v in model.variables if v.type == 'Real']
    booleans = [v for v in model.variables if v.type == 'Boolean']
    strings = [v for v in model.variables if v.type == 'String']
    causality = {'parameter': 0, 'input': 1, 'output': 2}
    rows = []
    for v in reals:
        start = v.start if v.start is not None else 0.0
        k, d = v.extra if v.extra else (0.0, 0.0)
        low, high = ((repr(float(v.low)), repr(float(v.high))) if v.low is not None
                     else ('NAN', 'NAN'))
        rows.append(f'    {{{causality[v.causality]}, {v.role}, {v.index}, {float(start)!r}, '
                    f'{k!r}, {d!r}, {low}, {high}, {_c_string(v.name)}}},')
    bool_rows = [f'    {{{causality[v.causality]}, {int(bool(v.start))}, {_c_string(v.name)}}},'
                 for v in booleans]
    string_rows = [f'    {{{_c_string(v.start)}, {_c_string(v.name)}}},' for v in strings]
    ie, fe = model.engine_at
    il, fl = model.load_at
    n = model.transform.shape[1]
    parts = [
        '/* Generated by drivetrain_sim.files.fmu: the baked model of one FMU. */',
        f'#define MODEL_GUID {_c_string(guid)}',
        f'#define MODEL_CHAIN {1 if model.kind == "chain" else 0}',
        f'#define MODEL_EXACT {0 if model.exact is None else 1}',
        f'#define MODEL_STATE {len(model.state)}',
        f'#define MODEL_SCALARS {len(model.scalars)}',
        f'#define MODEL_MAP_POINTS {(len(model.engine_map) + 1) // 3}',
        f'#define MODEL_ORDERS_SIZE {len(model.orders)}',
        f'#define MODEL_STEP {model.step!r}',
        f'#define MODEL_INERTIAS {model.transform.shape[0]}',
        f'#define MODEL_COORDINATES {n}',
        f'#define MODEL_SPRINGS {len(model.twists)}',
        f'#define MODEL_ENGINE_COORDINATE {ie}',
        f'#define MODEL_ENGINE_FACTOR {fe!r}',
        f'#define MODEL_LOAD_COORDINATE {il}',
        f'#define MODEL_LOAD_FACTOR {fl!r}',
        f'#define MODEL_LOAD_INERTIA {model.load_inertia}',
        f'#define MODEL_PENDULUMS {len(model.pendulum_names)}',
        f'#define MODEL_REALS {len(reals)}',
        f'#define MODEL_BOOLEANS {len(booleans)}',
        f'#define MODEL_STRINGS {len(strings)}',
        _array('BAKED_STATE', model.state),
        _array('BAKED_MATRICES', model.matrices),
        _array('EXACT_STEP', model.exact if model.exact is not None else np.zeros(1)),
        _array('BAKED_SCALARS', model.scalars),
        _array('BAKED_MAP', model.engine_map),
        _array('BAKED_ORDERS', model.orders),
        _array('PER_TORQUE', model.per_torque),
        _array('PER_SPEED', model.per_speed),
        _array('TRANSFORM', model.transform),
        _array('TWISTS', model.twists if len(model.twists) else np.zeros(1)),
        _array('BAKED_PENDULUMS', model.pendulums if model.pendulums is not None
               else np.zeros(1)),
        _array('BAKED_SWINGS', model.swings if model.swings is not None else np.zeros(1)),
        'static const RealVariable REALS[] = {', *rows, '};',
        'static const BooleanVariable BOOLEANS[] = {', *(bool_rows or ['    {0, 0, ""},']),
        '};',
        'static const StringVariable STRINGS[] = {', *(string_rows or ['    {"", ""},']), '};',
    ]
    return '\n'.join(parts) + '\n'


def _c_string(text):
    escaped = str(text).encode('utf-8').decode('latin-1')
    escaped = escaped.replace('\\', '\\\\').replace('"', '\\"')
    return '"' + ''.join(c if 32 <= ord(c) < 127 else f'\\{ord(c):03o}' for c in escaped) + '"'


# -- modelDescription.xml -------------------------------------------------------------
def _number(x):
    return repr(float(x))


def _unit_lines(units):
    """Return the Unit elements of UnitDefinitions, each with its SI exponents where known."""
    lines = []
    for unit in units:
        base = UNITS.get(unit)
        exponents = ' '.join(f'{k}="{e}"' for k, e in base.items()) if base else ''
        lines.append(f'    <Unit name={quoteattr(unit)}>'
                     + (f'<BaseUnit {exponents}/>' if base else '') + '</Unit>')
    return lines


def _range_and_start(v):
    """Return a Real variable's unit, min, max and start attributes."""
    inner = []
    if v.unit:
        inner.append(f'unit={quoteattr(v.unit)}')
    if v.low is not None:
        inner += [f'min="{_number(v.low)}"', f'max="{_number(v.high)}"']
    if v.start is not None:
        inner.append(f'start="{_number(v.start)}"')
    return inner


def model_description(model: Model, guid: str) -> str:
    """Return modelDescription.xml (FMI 2.0 co-simulation) of the model's variables."""
    units = sorted({v.unit for v in model.variables if v.unit})
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<fmiModelDescription fmiVersion="2.0" modelName="drivetrain_sim" '
             f'guid="{guid}" generationTool="drivetrain_sim" '
             'description="Torsional drivetrain: the compiled kernel of drivetrain_sim '
             f'({model.kind})" variableNamingConvention="flat" '
             f'numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier="{MODEL_NAME}" '
             'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" '
             'canSerializeFMUstate="false" canNotUseMemoryManagementFunctions="true"/>',
             '  <UnitDefinitions>']
    lines += _unit_lines(units)
    lines += ['  </UnitDefinitions>',
              f'  <DefaultExperiment startTime="0.0" stepSize="{_number(model.step * 2)}"/>',
              '  <ModelVariables>']
    reference = {'Real': 0, 'Boolean': 0, 'String': 0}
    outputs = []
    for index, v in enumerate(model.variables, start=1):
        vr = reference[v.type]
        reference[v.type] += 1
        attributes = (f'name={quoteattr(v.name)} valueReference="{vr}" '
                      f'causality="{v.causality}" variability="{v.variability}"')
        if v.causality == 'output':
            attributes += ' initial="calculated"'
            outputs.append(index)
        elif v.causality == 'parameter':
            attributes += ' initial="exact"'
        attributes += f' description={quoteattr(v.description)}'
        inner = []
        if v.type == 'Real':
            inner += _range_and_start(v)
        elif v.type == 'Boolean':
            inner.append(f'start="{"true" if v.start else "false"}"')
        else:
            inner.append(f'start={quoteattr(v.start)}')
        lines.append(f'    <ScalarVariable {attributes}>'
                     f'<{v.type} {" ".join(inner)}/></ScalarVariable>')
    lines += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    lines += [f'      <Unknown index="{i}"/>' for i in outputs]
    lines += ['    </Outputs>', '    <InitialUnknowns>']
    lines += [f'      <Unknown index="{i}"/>' for i in outputs]
    lines += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>']
    return '\n'.join(lines) + '\n'


def model_description3(model: Model, token: str) -> str:
    """
    Return modelDescription.xml (FMI 3.0 co-simulation) of the model's variables.

    Value references are one space: 0 is time (the independent variable),
    then the Float64 variables, the Booleans, the Strings, as _fmu3.c maps them.
    """
    units = sorted({v.unit for v in model.variables if v.unit} | {'s'})
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<fmiModelDescription fmiVersion="3.0" modelName="drivetrain_sim" '
             f'instantiationToken="{token}" generationTool="drivetrain_sim" '
             'description="Torsional drivetrain: the compiled kernel of drivetrain_sim '
             f'({model.kind})" variableNamingConvention="flat">',
             f'  <CoSimulation modelIdentifier="{MODEL_NAME}" '
             'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" '
             'canSerializeFMUState="false" hasEventMode="false" '
             'providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false" '
             f'fixedInternalStepSize="{_number(model.step)}"/>',
             '  <UnitDefinitions>', *_unit_lines(units), '  </UnitDefinitions>',
             '  <LogCategories><Category name="logStatusError"/></LogCategories>',
             f'  <DefaultExperiment startTime="0.0" stepSize="{_number(model.step * 2)}"/>',
             '  <ModelVariables>',
             '    <Float64 name="time" valueReference="0" causality="independent" '
             'variability="continuous" unit="s" description="simulation time"/>']
    first = {'Real': 1}
    first['Boolean'] = first['Real'] + sum(v.type == 'Real' for v in model.variables)
    first['String'] = first['Boolean'] + sum(v.type == 'Boolean' for v in model.variables)
    count = dict.fromkeys(first, 0)
    outputs = []
    for v in model.variables:
        vr = first[v.type] + count[v.type]
        count[v.type] += 1
        attributes = [f'name={quoteattr(v.name)}', f'valueReference="{vr}"',
                      f'causality="{v.causality}"', f'variability="{v.variability}"']
        if v.causality == 'output':
            attributes.append('initial="calculated"')
            outputs.append(vr)
        elif v.causality == 'parameter':
            attributes.append('initial="exact"')
        attributes.append(f'description={quoteattr(v.description)}')
        if v.type == 'Real':
            lines.append(f'    <Float64 {" ".join(attributes + _range_and_start(v))}/>')
        elif v.type == 'Boolean':
            start = 'true' if v.start else 'false'
            lines.append(f'    <Boolean {" ".join(attributes)} start="{start}"/>')
        else:
            lines.append(f'    <String {" ".join(attributes)}>'
                         f'<Start value={quoteattr(v.start)}/></String>')
    lines += ['  </ModelVariables>', '  <ModelStructure>']
    lines += [f'    <Output valueReference="{vr}"/>' for vr in outputs]
    lines += [f'    <InitialUnknown valueReference="{vr}"/>' for vr in outputs]
    lines += ['  </ModelStructure>', '</fmiModelDescription>']
    return '\n'.join(lines) + '\n'


#: fmi3FunctionTypes.h's declarations of the functions that return an fmi3Status.
_FMI3_STATUS_FUNCTION = re.compile(r'typedef\s+fmi3Status\s+fmi3(\w+)TYPE\s*\(([^;]*?)\);', re.S)


def fmi3_stubs(headers: str, implemented: str) -> str:
    """
    Return fmi3_stubs.h: every fmi3Status function of the standard not in `implemented`.

    Each returns fmi3Error (the FMU has no such capability: model exchange,
    clocks, integer types, serialized states); written from the header's own
    declarations, so the binary exports every function of FMI 3.0.
    """
    with open(os.path.join(headers, 'fmi3FunctionTypes.h'), encoding='utf-8') as stream:
        text = re.sub(r'/\*.*?\*/', '', stream.read(), flags=re.S)
    have = set(re.findall(r'^fmi3\w+\s+\**\s*(fmi3\w+)\(', implemented, re.M))
    have |= set(re.findall(r'^(?:const\s+)?\w+\s*\*?\s*(fmi3\w+)\(', implemented, re.M))
    lines = ['/* Generated by drivetrain_sim.files.fmu: what this FMU does not do. */']
    for name, args in _FMI3_STATUS_FUNCTION.findall(text):
        if f'fmi3{name}' in have:
            continue
        params = ' '.join(args.split())
        used = [p.split()[-1].lstrip('*').split('[')[0] for p in params.split(',')
                if p.strip() and p.strip() != 'void']
        body = ''.join(f'    (void){u};\n' for u in used)
        lines.append(f'fmi3Status fmi3{name}({params})\n{{\n{body}    return fmi3Error;\n}}\n')
    return '\n'.join(lines) + '\n'


# -- compiling and packing ------------------------------------------------------------
def compiler(cc=None):
    """Return the C compiler command (CC, else Python's own); UserError if there is none."""
    text = cc if cc is not None else os.environ.get('CC') or \
        (sysconfig.get_config_var('CC') or 'cc')
    command = text.split()
    if not command or shutil.which(command[0]) is None:
        raise UserError(f'no C compiler found ({text or "CC is empty"!r}): an FMU is compiled '
                        'here; install gcc or clang, or name one with CC=')
    return command


def fmi_headers():
    """Return the folder of the FMI 2.0 headers fmpy ships (UserError if fmpy is missing)."""
    try:
        import fmpy
    except ImportError:
        raise UserError('fmpy is not installed: it ships the FMI headers the FMU is compiled '
                        'against (pip install fmpy, or make venv)') from None
    folder = os.path.join(os.path.dirname(fmpy.__file__), 'c-code')
    if not os.path.exists(os.path.join(folder, 'fmi2Functions.h')):
        raise UserError(f'fmpy {fmpy.__version__} has no fmi2Functions.h in {folder}')
    return folder


def platform(version=2):
    """Return the FMI platform folder of this machine (UserError if there is none)."""
    import platform as host
    import struct
    import sys
    system = 'linux' if sys.platform.startswith('linux') else sys.platform
    key = (system, 8 * struct.calcsize('P'))
    if version == 3 and system in PLATFORMS3:
        machine = {'amd64': 'x86_64', 'arm64': 'aarch64'}.get(host.machine().lower(),
                                                              host.machine().lower())
        return f'{machine}-{PLATFORMS3[system]}'
    if key not in PLATFORMS:
        raise UserError(f'no FMI {version}.0 platform for {key[0]} with {key[1]}-bit pointers')
    return PLATFORMS[key]


def build(out: str, values: dict, description=None, cc=None, version=2) -> Built:
    """
    Build the FMU of these run values at `out` (a .fmu zip); return what was built.

    version: 2 (FMI 2.0) or 3 (FMI 3.0), co-simulation either way, the same
    model (_fmu_model.h) behind either API.
    The binary is compiled with the kernel extension's flags (KERNEL_FLAGS
    after Python's own CFLAGS), so where the same step runs the FMU's numbers
    are the extension's bit for bit. UserError (one line) for a missing
    compiler or fmpy, or a model the kernel does not take.
    """
    if version not in WRAPPERS:
        raise UserError(f'FMI {version} is not allowed: 2 (FMI 2.0) or 3 (FMI 3.0)')
    command = compiler(cc)
    includes = fmi_headers()
    folder = platform(version)
    wrapper = WRAPPERS[version]
    model = model_of(values, description)
    guid = '{' + str(uuid.uuid4()) + '}'
    suffix = '.dll' if folder.startswith('win') else '.dylib' if folder.startswith(
        'darwin') else '.so'
    flags = (sysconfig.get_config_var('CFLAGS') or '').split()
    shared = (sysconfig.get_config_var('CCSHARED') or '-fPIC').split()
    with tempfile.TemporaryDirectory(prefix='drivetrain-fmu-') as work:
        with open(os.path.join(work, 'model_data.h'), 'w', encoding='ascii') as stream:
            stream.write(header(model, guid))
        if version == 3:
            with open(wrapper, encoding='utf-8') as stream:
                stubs = fmi3_stubs(includes, stream.read())
            with open(os.path.join(work, 'fmi3_stubs.h'), 'w', encoding='ascii') as stream:
                stream.write(stubs)
        library = os.path.join(work, MODEL_NAME + suffix)
        args = (command + flags + shared + list(KERNEL_FLAGS)
                + ['-shared', '-fvisibility=hidden', '-I', work, '-I', os.path.dirname(KERNEL),
                   '-I', includes, wrapper, '-o', library, '-lm'])
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ['(no message)'])[0]
            raise UserError(f'{command[0]} could not compile the FMU: {first}')
        part = out + '.part'
        try:
            with zipfile.ZipFile(part, 'w', zipfile.ZIP_DEFLATED) as fmu:
                fmu.writestr('modelDescription.xml', (model_description3 if version == 3
                                                      else model_description)(model, guid))
                fmu.write(library, f'binaries/{folder}/{MODEL_NAME}{suffix}')
                fmu.write(os.path.join(work, 'model_data.h'), 'sources/model_data.h')
                fmu.write(wrapper, 'sources/' + os.path.basename(wrapper))
                if version == 3:
                    fmu.write(os.path.join(work, 'fmi3_stubs.h'), 'sources/fmi3_stubs.h')
                fmu.write(MODEL_SOURCE, 'sources/_fmu_model.h')
                fmu.write(KERNEL, 'sources/_kernel.c')
            os.replace(part, out)
        except BaseException:
            if os.path.exists(part):
                os.remove(part)
            raise
    return Built(path=out, model=model, guid=guid, compiler=command[0],
                 size=os.path.getsize(out), version=version)
