"""
`drivetrain_node`: the arguments, the start's refusals, the executor thread, the stop.

--help and --version come before rclpy (node_usage.py); a --params-file
that is unreadable or applies to nothing, refused parameters and a node of
this name already running each end the start with one line and exit code 2.
"""

import faulthandler
import os
import signal
import sys
import threading

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions

from .. import single_threaded_blas
from ..core import parameters as P
from ..core.model import ParameterError
from .node_diagnostics import duplicate_of
from .node_publishing import rcl_error_text
from .spinning import BackgroundSpin

#: Longest the executor thread waits before it looks at the stop flag, s.
SPIN_SLICE = 0.05
#: A stop still under way after this long is reported with every thread's stack and
#: the process ends with code 1, s (a stop takes 0.1 s idle, about 1 s loaded; the
#: callers that wait for a stop, launch files and tests, wait 30 s).
STOP_WATCHDOG = 20.0


def params_files(argv):
    """Return the --params-file paths of a command line's --ros-args sections."""
    files, ros = [], False
    for k, arg in enumerate(argv):
        if arg == '--ros-args':
            ros = True
        elif arg == '--':
            ros = False
        elif ros and arg == '--params-file' and k + 1 < len(argv):
            files.append(argv[k + 1])
    return files


def check_params_files(argv):
    """
    Refuse, in one line, a --params-file that is missing, unreadable or not YAML.

    rcl would refuse it too, as an RCLError traceback naming its C sources;
    here it is the path and the OS error (or YAML's line), before rcl starts.
    """
    from ..core.errors import os_error_text, UserError
    from ..files.yamlfile import load
    for path in params_files(argv):
        try:
            load(path, 'ROS 2 parameter file')
        except OSError as error:
            raise UserError(f'--params-file {os_error_text(error, path)}') from None


def params_file_refusal(node, argv):
    """
    Return the line refusing a --params-file of which nothing applies to `node`, or None.

    rcl hands a node only the sections that match it (its name, its full
    name, '/**' and other wildcards) and drops the rest without a word: a
    file for `my_drivetrain:` would leave this node on its defaults. A file
    with sections for several nodes is fine as long as one of them matched;
    rcl matched none when no name of the file is among the node's overrides.
    """
    from ..files.yamlfile import load
    for path in params_files(argv):
        tree = load(path, 'ROS 2 parameter file')
        if not isinstance(tree, dict):
            continue
        sections = {key: value['ros__parameters'] for key, value in tree.items()
                    if isinstance(value, dict) and isinstance(value.get('ros__parameters'),
                                                              dict)}
        names = set()
        for values in sections.values():
            names.update(P.flatten(values))
        if sections and names and not names & set(node._parameter_overrides):
            full = node.get_fully_qualified_name()
            return (f'--params-file {path}: nothing in it applies to this node {full}: its '
                    f'sections are {", ".join(repr(str(k)) for k in sections)}; name the '
                    f"node ('{node.get_name()}:' or '{full}:') or use '/**:'")
    return None


def arm_stop_watchdog(seconds=STOP_WATCHDOG):
    """
    End the process with code 1 if it is still running `seconds` from now.

    Before it ends, one line says so on stderr, followed by where each
    thread was (faulthandler's dump): a stop that hangs is then a failure
    that shows its cause, not a process the user has to kill.
    """
    def overdue():
        print(f'drivetrain_node: the stop did not finish in {seconds:g} s; ending the '
              'process with exit code 1 (a recording left as NAME.mcap.part is '
              "mended by `drivetrain-sim recover`); each thread's stack follows",
              file=sys.stderr, flush=True)
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        sys.stderr.flush()
        os._exit(1)
    timer = threading.Timer(seconds, overdue)
    timer.name = 'drivetrain_stop_watchdog'
    timer.daemon = True
    timer.start()
    return timer


def main(args=None, node_class=None):
    """
    Run the node until SIGINT, SIGTERM or timing.duration: 0 on a clean stop, 1 on a fault.

    node_class: DrivetrainNode by default; node_lifecycle's managed node for
    `drivetrain_lifecycle_node`, whose loop its activate transition starts
    and whose shutdown transition ends the process.
    """
    from .node import DrivetrainNode
    from .node_usage import early_exit
    node_class = node_class or DrivetrainNode
    text = early_exit(sys.argv[1:] if args is None else list(args))
    if text is not None:
        print(text)
        return 0
    from ..core.errors import UserError
    # First: a SIGINT during the start (rclpy, the node, the duplicate wait) stops it too.
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    single_threaded_blas()
    argv = sys.argv if args is None else args
    try:
        check_params_files(argv)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except UserError as error:
        print(f'drivetrain_node: {error}', file=sys.stderr)
        return error.code
    except _rclpy.RCLError as error:
        print(f'drivetrain_node: refused arguments: {rcl_error_text(error)}', file=sys.stderr)
        return 2
    try:
        node = node_class(stop_event=stop)
    except (ParameterError, InvalidParameterValueException,
            InvalidParameterTypeException) as error:
        print(f'drivetrain_node: refused parameters: {error}; nothing ran', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    refusal = params_file_refusal(node, argv)
    if refusal:
        print(f'drivetrain_node: refused parameters: {refusal}; nothing ran', file=sys.stderr)
        node.stop()
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    # Before the executor spins: a refused node answers no service and reports nothing.
    if not node.get_parameter('node.allow_duplicate_name').value:
        other = duplicate_of(node, stop)
        if other:
            print(f'drivetrain_node: refused to start: a node named {other} is already '
                  f'running on ROS_DOMAIN_ID {node.context.get_domain_id()}; stop it, start '
                  'this one under another name or namespace (--ros-args -r __ns:=/rig2), '
                  'or set node.allow_duplicate_name:=true', file=sys.stderr)
            node.stop()                     # closes a recording it opened
            node.destroy_node()
            rclpy.try_shutdown()
            return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = BackgroundSpin(executor, name='drivetrain_executor', slice_s=SPIN_SLICE)
    spinner.start()
    if node.starts_at_once:
        node.start()
    while not stop.wait(0.1) and not node.finished():
        pass
    if args is None:
        arm_stop_watchdog()         # a process of its own: never left hanging
    node.stop()
    # The spinner ends first, then the executor: shutdown() under a spin() still in
    # its wait destroyed the guard condition it waited on, and left the process hanging
    # for over 20 s in about one stop in 20 (tools/stop_cycles.py counts them).
    spinner.stop(bounded=True)
    failed = node.failed
    node.destroy_node()
    rclpy.try_shutdown()
    code = 1 if failed is not None else 0
    if args is None:
        # The run is closed (recording, viewer, rclpy): the interpreter's own teardown
        # (numpy, scipy, Fast DDS's globals) took 0.3 s idle and over 1 s under load,
        # beyond the 1 s a stop may take. A caller passing args gets the code back.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(main())
