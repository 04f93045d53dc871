"""`drivetrain_node --help`: the usage and every parameter, without starting rclpy."""

from ..core import parameters as P

USAGE = """usage: drivetrain_node [--help] [--version] [--ros-args -p NAME:=VALUE ...
                        --params-file FILE -r __ns:=/NAMESPACE ...]

The drivetrain_sim node: the three-mass drivetrain of eq. (1) streaming over
ROS 2 (docs/interface.md). Subscribes engine/torque, engine/throttle (and
/clock in external mode); publishes drivetrain/joint_states, shaft_torque,
absorber_torque, absorber_state, vehicle_speed and /diagnostics; serves
drivetrain/reset, pause, resume, step, get_state, get_features (std_srvs/Trigger)
and simulation_interfaces' ~/get_simulator_features, ~/get_simulation_state,
~/set_simulation_state, ~/step_simulation, ~/reset_simulation and the action
~/simulate_steps (~ is the node, /drivetrain_sim). Stops on SIGINT, SIGTERM or
timing.duration.

examples:
  drivetrain_node --ros-args --params-file config/gaz_paper.yaml
  drivetrain_node --ros-args -r __ns:=/rig1 -p timing.mode:=fast -p timing.duration:=10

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
    lines = [USAGE]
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
