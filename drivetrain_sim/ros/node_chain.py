"""
The node's side of a described drivetrain (model.file): its description and its outputs.

A node started with model.file or model.description runs a
core.chain_runtime.ChainRuntime. Its outputs, one message each a cycle,
as CDR bytes (files/cdr_encode), stamped as the paper car's (docs/interface.md):

- drivetrain/joint_states: every inertia by name (the described ones, then
  the absorbers' discs), angle rad, speed rad/s; effort N·m: the external
  torque on it (the engine torque with its orders on the engine's inertia,
  minus the road load on the load's, 0 elsewhere);
- drivetrain/spring_torques: every spring by its element's name, twist rad
  (φ_a/ratio − φ_b), twist rate rad/s, torque N·m;
- drivetrain/shaft_torque: the coupling into the vehicle side, the sum of
  the spring torques acting on the load inertia (the paper's shaft);
- drivetrain/absorber_torque, drivetrain/absorber_state: the absorber named
  ``absorber`` (else the first absorber), when the description has one:
  torque N·m; state: disc minus host angle and speed, as the paper's;
- drivetrain/vehicle_speed: the load inertia's speed through the road
  load's wheel radius and final drive, m/s;
- drivetrain/state: DrivetrainState, every inertia and every spring by
  name (twist φ_a/ratio − φ_b, its rate, its torque), engine and load
  torque, vehicle speed, the inputs in effect;
- /clock in fast mode.

With rerun.mode other than off the cycles also stream to rerun, every
inertia and spring by name (viewer(), show(): viz/chain_live.py).
"""

import numpy as np

from ..core.errors import UserError
from ..core.model import ParameterError
from ..files import cdr_encode
from ..files import description as D
from ..files.output_encoding import StateEncoder

_NS = 1_000_000_000


def start_description(overrides):
    """
    Return (Description, text) the start parameters name, or (None, '') for the paper's car.

    overrides: name -> value of model.file and model.description given at
    start. A file that cannot be read or a bad description raises
    ParameterError, one line naming the element and the key.
    """
    values = {k: overrides.get(k) or '' for k in ('model.file', 'model.description')}
    if not values['model.file'] and not values['model.description']:
        return None, ''
    try:
        description = D.from_values(values)
        text = D.with_text(values)['model.description']
    except UserError as error:
        raise ParameterError(str(error)) from None
    except OSError as error:
        raise ParameterError(f"model.file: {values['model.file']}: {error.strerror}") from None
    return description, text


def viewer(chain, mode, url=None, path=None):
    """
    Return the node's rerun logger: a chain's by name (viz.chain_live), else the paper car's.

    chain: the node's ChainOutputs, or None. Imported here: rerun costs
    ~150 MiB and 1.4 s, which a node without it need not pay.
    """
    if chain is None:
        from ..viz.live import LiveLogger
        return LiveLogger(mode, url=url, path=path)
    from ..viz.chain_live import ChainLiveLogger
    return ChainLiveLogger(chain.assembly, mode, url=url, path=path)


def _absorber(assembly):
    """Return the name of the spring absorber the three-mass topics report, or None."""
    absorbers = [a.name for a in assembly.description.absorbers
                 if a.KIND == 'spring_absorber']
    if not absorbers:
        return None
    return 'absorber' if 'absorber' in absorbers else absorbers[0]


class ChainOutputs:
    """The messages of a chain's cycles, encoded a batch at a time."""

    def __init__(self, assembly):
        """Lay out the messages of this chain (its names fix the JointState sizes)."""
        a = self.assembly = assembly
        self.joints = cdr_encode.joint_state_layout(a.names)
        self.springs = cdr_encode.joint_state_layout(a.spring_names)
        self.float64 = cdr_encode.float64_layout()
        self.clock = cdr_encode.clock_layout()
        self.state = StateEncoder(a.names, a.spring_names)
        self.absorber = _absorber(a)
        self.absorber_state = cdr_encode.joint_state_layout(('absorber_twist',))
        # The springs acting on the load inertia (drivetrain/shaft_torque).
        self.load_springs = a.load_springs()
        # drivetrain/clutch: each clutch's slip angle, slip speed and torque, as simulate writes.
        self.clutches = tuple(e for e in a.description.elements if e.piecewise() == 'clutch')
        self.clutch = (cdr_encode.joint_state_layout(tuple(c.name for c in self.clutches))
                       if self.clutches else None)

    def show(self, viewer, out, vehicle_speed, runtime):
        """Queue a batch of cycles to the node's ChainLiveLogger, with the inputs they ran on."""
        throttle = runtime.inputs.throttle
        viewer.add_rows(out.time, out, vehicle_speed, 0.0 if throttle is None else throttle,
                        runtime.sim.mean_torque)

    def encode(self, out, stamps, vehicle_speed, with_clock, inputs):
        """
        Return {role: (n, size) uint8} for n cycles' outputs; roles as in the docstring.

        inputs: the output_encoding.InputsInEffect drivetrain/state carries.
        """
        a = self.assembly
        n = len(stamps)
        sec, nanosec = np.divmod(np.asarray(stamps, np.int64), _NS)
        effort = np.zeros((n, len(a.names)))
        effort[:, a.engine] += out.engine_torque
        effort[:, a.load] -= out.load_torque
        datas = {'joints': self.joints.encode_many(
                     n, sec=sec, nanosec=nanosec, position=out.angles, velocity=out.speeds,
                     effort=effort),
                 'springs': self.springs.encode_many(
                     n, sec=sec, nanosec=nanosec, position=out.twists,
                     velocity=out.twist_rates, effort=out.torques),
                 'shaft': self.float64.encode_many(n, data=out.torques @ self.load_springs),
                 'speed': self.float64.encode_many(n, data=np.asarray(vehicle_speed, float))}
        if self.absorber is not None:
            torque = out.torque(self.absorber)
            host = a.names.index(a.description.element(self.absorber).on)
            disc = a.names.index(self.absorber)
            datas['absorber'] = self.float64.encode_many(n, data=torque)
            datas['absorber_state'] = self.absorber_state.encode_many(
                n, sec=sec, nanosec=nanosec,
                position=(out.angles[:, disc] - out.angles[:, host])[:, None],
                velocity=(out.speeds[:, disc] - out.speeds[:, host])[:, None],
                effort=torque[:, None])
        if self.clutches:
            slip = np.column_stack([out.angle(c.between[0]) - out.angle(c.between[1])
                                    for c in self.clutches])
            datas['clutch'] = self.clutch.encode_many(
                n, sec=sec, nanosec=nanosec, position=slip, velocity=out.slip_speed,
                effort=out.clutch_torque)
            datas['clutch_slip_energy'] = self.float64.encode_many(n, data=out.slip_energy[:, 0])
        datas['state'] = self.state.encode(
            stamps, out.angles, out.speeds, out.twists, out.twist_rates, out.torques,
            out.engine_torque, out.load_torque, np.asarray(vehicle_speed, float), inputs)
        if with_clock:
            datas['clock'] = self.clock.encode_many(n, sec=sec, nanosec=nanosec)
        return datas
