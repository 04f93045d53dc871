"""
The node's driver inputs of a chain with a clutch and a gearbox: driver/clutch, driver/gear.

driver/clutch (std_msgs/Float64): the first clutch's engagement, 0 (pedal
down) … 1 (pedal up), latest wins, refused in one WARN line if not a number
in [0, 1], stale after input_timeout (then the parameter clutch.engagement
holds). driver/gear (std_msgs/Int32: a whole number, signed so that a
reverse gear, −1, can come without a new type; UInt8 would need one, and
Float64 would let 2.5 through to be refused by hand): the first gearbox's
gear, 0 neutral; a change with the clutch engaged is refused with a WARN.
Both are taken by the loop thread with the engine inputs (ros_take), in
their publishers' order, recorded as received (refused ones too), and
offered to ChainRuntime (core.driver_inputs). A node without a clutch or a
gearbox subscribes to neither.
"""

import struct

from std_msgs.msg import Float64, Int32

from ..core.chain_runtime import ChainRuntime
from ..core.driver_inputs import CLUTCH, GEAR
from . import messages as M
from .take import float64

_LE_INT, _BE_INT = struct.Struct('<i'), struct.Struct('>i')
TYPES = {CLUTCH: (Float64, 'std_msgs/msg/Float64'), GEAR: (Int32, 'std_msgs/msg/Int32')}


def subscribe(node):
    """Return ((topic, subscription), …) of the driver topics node.runtime takes."""
    runtime = node.runtime
    if not isinstance(runtime, ChainRuntime):
        return ()
    return tuple((topic, node.taker.subscribe(TYPES[topic][0], topic, M.INPUT_QOS))
                 for topic in runtime.driver.topics())


def recorded(node):
    """Return the (subscription, type name, QoS) of the driver topics, for the recorder."""
    return tuple((sub, TYPES[topic][1], M.INPUT_QOS) for topic, sub in node._inputs
                 if topic in TYPES)


def decode(topic, data):
    """Return an input's value from its CDR bytes: a Float64, or driver/gear's Int32."""
    if topic == GEAR:
        return (_LE_INT if data[1] & 1 else _BE_INT).unpack_from(data, 4)[0]
    return float64(data)


def status(runtime):
    """
    Return [the /diagnostics part 'driver'] of a chain with clutches (else []).

    Its values: each clutch's state (stuck, slipping forward/backward), slip
    speed (rad/s), slip energy dissipated since the start (J) and
    engagement, the gear, and the driver inputs refused so far.
    """
    chain = getattr(runtime, 'chain', None)
    fine = getattr(chain, 'fine', None)
    if fine is None or not (fine.clutches or fine.gearboxes):
        return []
    record = chain.outputs()
    words = {0.0: 'stuck', 1.0: 'slipping forward', -1.0: 'slipping backward'}
    values = {}
    for i, c in enumerate(fine.clutches):
        values[f'{c.name}.state'] = words.get(float(record.clutch_state[i]), '?')
        values[f'{c.name}.slip_speed_rad_s'] = f'{float(record.slip_speed[i]):.3f}'
        values[f'{c.name}.slip_energy_j'] = f'{float(record.slip_energy[i]):.1f}'
        values[f'{c.name}.engagement'] = f'{c.engagement:g}'
    for g in fine.gearboxes:
        values[f'{g.name}.gear'] = g.gear
    values['refused'] = runtime.driver.refused
    summary = ', '.join(f'{c.name} {values[c.name + ".state"]}' for c in fine.clutches)
    gears = ', '.join(f'{g.name} in {g.gear or "neutral"}' for g in fine.gearboxes)
    return [('driver', M.OK, '; '.join(p for p in (summary, gears) if p), values)]
