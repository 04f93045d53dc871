"""
Parameter values from files: ROS 2 parameter YAML, node recordings, --set NAME=VALUE.

`analyze --config` and `tune --config` take a parameter file or a recording: a
recording's values are the ones its node started with (the
drivetrain_sim.parameters metadata record), less what only describes the run
(use_sim_time, run.*). Changes made while it ran are in its parameter_changes
topic and are not applied here. No ROS imports.
"""

from dataclasses import dataclass

from . import yamlfile
from ..core import parameters as P
from ..core.model import ParameterError
from ..core.parameters import check_values, drivetrain, flatten, NODE_NAME


def is_recording(path):
    """Tell whether `path` names an MCAP recording (by its name: .mcap, .mcap.part)."""
    name = str(path)
    return name.endswith('.mcap') or name.endswith('.mcap.part')


def recorded_start_values(path):
    """Return {name: value} of the node parameters a recording started with."""
    from .recording import PARAMETERS_METADATA, read_records, start_values
    values = start_values(read_records(str(path), lambda topic: False)[0])
    if not values:
        raise ValueError(f'{path}: no {PARAMETERS_METADATA} metadata record: not a '
                         'drivetrain_node recording')
    from .description import from_values
    known = P.model_specs(from_values(values))
    return {name: value for name, value in values.items() if name in known}


def load_values(path):
    """Return the flat parameter values of a parameter YAML file or a recording."""
    if is_recording(path):
        return recorded_start_values(path)
    return load_parameter_file(path)


#: Parameters rclpy declares on every node: valid in a params file, no meaning offline.
ROS_OWN = ('use_sim_time', 'start_type_description_service')


def _applies(key, node_name):
    """Whether a params file's node key applies to the node: '/**', '/**/NAME', '[/NS/]NAME'."""
    key = str(key)
    return key in ('/**', '/**/' + node_name, node_name) or key.endswith('/' + node_name)


def load_parameter_file(path, node_name=NODE_NAME):
    """
    Read a ROS 2 parameter YAML file: the ros__parameters that apply to the node, flattened.

    The sections that apply are those the node would take under any namespace
    ('/**', '/**/drivetrain_sim', 'drivetrain_sim', '/NS/drivetrain_sim'), in
    the file's order; rclpy's own parameters (ROS_OWN) are left out.
    """
    document = yamlfile.load(path, 'ROS 2 parameter file')
    if document is None:
        document = {}
    if not isinstance(document, dict):
        raise ParameterError(f'{path}: a ROS 2 parameter file is a mapping of node names '
                             f"to ros__parameters, e.g. '/**: {{ros__parameters: ...}}'")
    flat, found = {}, False
    for key, section in document.items():
        if not _applies(key, node_name):
            continue
        if not isinstance(section, dict) or 'ros__parameters' not in section:
            raise ParameterError(f'{path}: {key}: no ros__parameters mapping' + (
                f' (unknown key{"s" if len(section) > 1 else ""} '
                f'{", ".join(map(repr, section))})' if isinstance(section, dict) else ''))
        found = True
        flat.update(flatten(section['ros__parameters'] or {}))
    if not found:
        raise ParameterError(f"{path}: no section for {node_name} ('/**:' or "
                             f"'{node_name}:' with ros__parameters)")
    return {k: v for k, v in flat.items() if k not in ROS_OWN}


def parse_assignment(text):
    """'absorber.inertia=0.006' -> ('absorber.inertia', 0.006), typed by YAML rules."""
    name, sep, raw = text.partition('=')
    if not sep or not name.strip():
        raise ParameterError(f'{text!r} is not NAME=VALUE')
    if not raw.strip():
        raise ParameterError(f'{text!r}: no value after =')
    return name.strip(), yamlfile.loads(raw, source=f'--set {text}')


@dataclass(frozen=True)
class Config:
    """
    A configuration read for the tools: the Drivetrain and the values behind it.

    values: the checked, ROS-named values of the file and the --set
    assignments (unknown names are refused, none is set aside).
    """

    path: str
    params: object
    values: dict
    #: The described drivetrain (model.file), its quantities applied; None: the paper's car.
    description: object = None


def read_config(path=None, assignments=()):
    """
    Read a ROS parameter YAML file or a recording (or none) and NAME=VALUE over it.

    Unknown names are refused (ParameterError, with the closest known names),
    as the node refuses them: a misspelt name must not size another absorber.
    """
    flat = dict(load_values(path)) if path else {}
    for text in assignments:
        name, value = parse_assignment(text)
        flat[name] = value
    from .description import from_values
    description = from_values(flat)
    checked = check_values(flat, P.model_specs(description))
    if description is not None:
        description = P.described(description, checked)
    paper = {k: v for k, v in checked.items() if k in P.SPECS}
    return Config(path=path, params=drivetrain(paper), values=checked,
                  description=description)
