"""`drivetrain_node --help`: every topic, service, action and parameter, without rclpy."""

from ..core import parameters as P

USAGE = """usage: drivetrain_node [--help] [--version] [--ros-args -p NAME:=VALUE ...
                        --params-file FILE -r __ns:=/NAMESPACE ...]
       drivetrain_lifecycle_node [the same]

The drivetrain_sim node: the three-mass drivetrain of eq. (1) streaming over
ROS 2 (docs/interface.md). Stops on SIGINT, SIGTERM or timing.duration.
drivetrain_lifecycle_node is the same node managed (lifecycle): it waits
unconfigured until ~/change_state configure, activate (docs/test_rig.md).

subscribes (relative names are under the node's namespace):
  engine/torque       std_msgs/Float64       mean engine torque, N·m
  engine/throttle     std_msgs/Float64       pedal 0..1 (the latest fresh input wins)
  /clock              rosgraph_msgs/Clock    external mode (use_sim_time) only
publishes:
  drivetrain/state            drivetrain_sim_interfaces/DrivetrainState
                              the whole cycle, stamped: every inertia and
                              coupling by name, torques, vehicle speed, the
                              input in effect and its age
  drivetrain/joint_states     sensor_msgs/JointState   engine, vehicle, absorber
  drivetrain/shaft_torque     std_msgs/Float64         N·m
  drivetrain/absorber_torque  std_msgs/Float64         N·m
  drivetrain/absorber_state   sensor_msgs/JointState   absorber_twist
  drivetrain/vehicle_speed    std_msgs/Float64         m/s
  drivetrain/spring_torques   sensor_msgs/JointState   every spring (model.file only)
  drivetrain/clutch           sensor_msgs/JointState   each clutch's slip (with a clutch)
  drivetrain/clutch_slip_energy  std_msgs/Float64     J (with a clutch)
  /diagnostics                diagnostic_msgs/DiagnosticArray   once a second
  /clock                      rosgraph_msgs/Clock      fast mode only
  /rosout, /parameter_events  (every rclpy node's)
services (std_srvs/Trigger, kept for existing rigs):
  drivetrain/reset, drivetrain/pause, drivetrain/resume, drivetrain/step,
  drivetrain/get_state, drivetrain/get_features
services and action of simulation_interfaces (~ is the node, /drivetrain_sim):
  ~/get_simulator_features, ~/get_simulation_state, ~/set_simulation_state,
  ~/step_simulation, ~/reset_simulation, action ~/simulate_steps
rclpy's parameter services (rcl_interfaces):
  ~/describe_parameters, ~/get_parameter_types, ~/get_parameters,
  ~/list_parameters, ~/set_parameters, ~/set_parameters_atomically,
  ~/get_type_description (type_description_interfaces)
lifecycle_msgs services (drivetrain_lifecycle_node only):
  ~/change_state, ~/get_state, ~/get_available_states,
  ~/get_available_transitions, ~/get_transition_graph;
  publishes ~/transition_event (lifecycle_msgs/TransitionEvent)

examples:
  drivetrain_node --ros-args --params-file config/gaz_paper.yaml
  drivetrain_node --ros-args -r __ns:=/rig1 -p timing.mode:=fast -p timing.duration:=10
  drivetrain_node --ros-args -p use_sim_time:=true       # lockstep with /clock
  drivetrain_node --ros-args --log-level debug            # the node's reports too
  drivetrain_lifecycle_node --ros-args -r __ns:=/rig1     # then ~/change_state

parameters (NAME  default  [range unit]  meaning; * read-only while running):"""


def _default(spec):
    value = spec.default
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list):
        return '[' + ', '.join(f'{v:g}' for v in value) + ']'
    return f'{value:g}'


def usage():
    """Return the help text: usage, examples and one line per parameter."""
    import textwrap
    groups = sorted({name.split('.')[0] for name in P.SPECS if '.' in name})
    summary = textwrap.fill(
        'parameter groups: ' + ', '.join(groups) + '; and ' +
        ', '.join(n for n in P.SPECS if '.' not in n) + ', use_sim_time (ROS)', width=79)
    lines = [USAGE.replace('parameters (NAME', summary + '\n\nparameters (NAME')]
    for spec in P.SPECS.values():
        limits = f'  {spec.range_text()}' if spec.low is not None else \
            (f'  [{spec.unit}]' if spec.unit else '')
        choices = P.CHOICES.get(spec.name)
        if choices:
            limits = '  [' + ' | '.join(choices) + ']'
        lines.append(f'  {spec.name}{"" if spec.live else " *"}  {_default(spec)}{limits}')
        lines.append(f'      {spec.description}')
    return '\n'.join(lines)


def early_exit(argv):
    """Handle --help and --version before --ros-args; return the text to print, or None."""
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else list(argv)
    if '-h' in own or '--help' in own:
        return usage()
    if '--version' in own:
        from .. import version
        return f'drivetrain_node (drivetrain_sim) {version()}'
    return None
