"""
ROS messages of the drivetrain_sim interface, built from the core's Outputs.

Joint conventions (REP 103: rad, rad/s, N·m):

- drivetrain/joint_states: joints ``engine`` (φ1), ``vehicle`` (φ2), ``absorber`` (φn);
  effort is the torque driving each: the engine torque Te on J1, the shaft
  torque M on J2, the absorber spring torque on Jn.
- drivetrain/absorber_state: joint ``absorber_twist``: φn − φ1, φn' − φ1', and the
  spring torque Cn(φ1 − φn) + dn(φ1' − φn').
"""

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..files.output_encoding import ABSORBER_JOINT, JOINTS as _JOINTS

JOINTS = list(_JOINTS)

#: Outputs: reliable, so default (reliable) subscribers connect, and a deep
#: keep-last history, so a best-effort subscriber with a deep queue gets every
#: message on loopback. Keep-last never blocks the loop on a slow reader.
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: Inputs: best effort accepts reliable and best-effort publishers alike; the
#: latest value wins, so a short queue is enough (a flood is coalesced).
INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.BEST_EFFORT)
#: /clock in lockstep: best effort (as players publish it) with a deep queue.
CLOCK_IN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                          reliability=ReliabilityPolicy.BEST_EFFORT)
#: /diagnostics: reliable, keep last 10 (the depth rclpy gives an int).
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE)
#: /clock when the node owns time: reliable, so both kinds of subscriber connect.
CLOCK_OUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                           reliability=ReliabilityPolicy.RELIABLE)


def stamp(nanoseconds):
    """Return a builtin_interfaces/Time for a time in integer nanoseconds."""
    nanoseconds = int(nanoseconds)
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def nanoseconds(time_msg):
    """Return the integer nanoseconds of a builtin_interfaces/Time."""
    return time_msg.sec * 1_000_000_000 + time_msg.nanosec


def float64(value):
    """Return a std_msgs/Float64 (a plain float, never a numpy scalar)."""
    return Float64(data=float(value))


def joint_states(out, stamp_msg):
    """Return drivetrain/joint_states for one Outputs."""
    msg = JointState()
    msg.header.stamp = stamp_msg
    msg.header.frame_id = ''
    msg.name = JOINTS
    msg.position = [float(out.engine_angle), float(out.vehicle_angle), float(out.absorber_angle)]
    msg.velocity = [float(out.engine_speed), float(out.vehicle_speed), float(out.absorber_speed)]
    msg.effort = [float(out.engine_torque), float(out.shaft_torque), float(out.absorber_torque)]
    return msg


def absorber_state(out, stamp_msg):
    """Return drivetrain/absorber_state: the absorber's twist against the flywheel."""
    msg = JointState()
    msg.header.stamp = stamp_msg
    msg.name = [ABSORBER_JOINT]
    msg.position = [float(out.absorber_angle - out.engine_angle)]
    msg.velocity = [float(out.absorber_speed - out.engine_speed)]
    msg.effort = [float(out.absorber_torque)]
    return msg


def status(name, level, message, values, hardware_id='drivetrain_sim'):
    """Return a DiagnosticStatus with key/values (values formatted as strings)."""
    return DiagnosticStatus(
        level=level, name=name, message=message, hardware_id=hardware_id,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def diagnostic_array(stamp_msg, statuses):
    """Return a DiagnosticArray of the statuses."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp_msg
    msg.status = list(statuses)
    return msg


OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
