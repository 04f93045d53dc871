"""
Parameter values from a ROS 2 parameter YAML file or from a node recording (MCAP).

`analyze --config` and `tune --config` take either: a recording's values are
the ones its node started with (the drivetrain_sim.core.parameters metadata
record), less what only describes the run (use_sim_time, run.*). Changes
made while it ran are in its parameter_changes topic and are not applied
here. No ROS imports.
"""

import json

from ..core import parameters as P


def is_recording(path):
    """Tell whether `path` names an MCAP recording (by its name: .mcap, .mcap.part)."""
    name = str(path)
    return name.endswith('.mcap') or name.endswith('.mcap.part')


def recorded_start_values(path):
    """Return {name: value} of the node parameters a recording started with."""
    from ..ros.recorder import _read_records, PARAMETERS_METADATA
    metadata, _ = _read_records(str(path), lambda topic: False)
    values = {}
    for record in metadata:
        if record.name == PARAMETERS_METADATA:
            values.update({name: json.loads(text) for name, text in record.metadata.items()})
    if not values:
        raise ValueError(f'{path}: no {PARAMETERS_METADATA} metadata record: not a '
                         'drivetrain_node recording')
    return {name: value for name, value in values.items() if name in P.SPECS}


def load_values(path):
    """Return the flat parameter values of a parameter YAML file or a recording."""
    if is_recording(path):
        return recorded_start_values(path)
    return P.load_parameter_file(path)
