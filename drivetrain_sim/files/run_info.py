"""
What a recording holds, in numbers: its parameters, its duration, its peaks.

`drivetrain-sim info FILE.mcap` prints it (cli/info.py). Computation only:
it returns a RunInfo; the reading is files.recording's and ros.recorder's.
"""

from dataclasses import dataclass, field

import numpy as np

from ..core import parameters as P


@dataclass(frozen=True)
class Peak:
    """Lowest and highest value of one quantity, and when each happened (s from the start)."""

    quantity: str
    unit: str
    low: float
    low_time: float
    high: float
    high_time: float


@dataclass(frozen=True)
class RunInfo:
    """One recording: where, which namespace, how long, what was set, what peaked."""

    path: str
    namespace: str
    mode: str
    duration: float                 # s, first to last joint_states sample
    samples: int                    # joint_states messages
    topics: dict                    # {topic: messages}
    parameters: dict                # the node's start values (node parameters only)
    non_default: dict               # {name: (value, default)} of those that differ
    changes: list                   # [(time s from the start, {name: value})]
    peaks: tuple                    # Peak of each quantity with samples
    # From drivetrain/state: {source: cycles} and the oldest input in effect, s (None).
    input_sources: dict = field(default_factory=dict)
    oldest_input: float = None
    # A described drivetrain's element quantities (propshaft.stiffness), apart from the
    # node's parameters; their defaults are the description's values. Empty for the paper car.
    elements: dict = field(default_factory=dict)        # {name: start value}
    element_non_default: dict = field(default_factory=dict)  # {name: (value, description's)}
    #: Element quantities named as a paper car's parameter (an inertia named engine:
    #: engine.inertia), which in this run mean the element, not the paper car's.
    shadowed: tuple = ()


#: (Run field, label, unit) of the quantities whose extremes are reported.
QUANTITIES = (('shaft_torque', 'shaft torque M', 'N*m'),
              ('absorber_torque', 'absorber torque', 'N*m'),
              ('engine_torque', 'engine torque Te', 'N*m'),
              ('engine_speed', "engine speed phi1'", 'rad/s'),
              ('vehicle_speed', "shaft speed phi2'", 'rad/s'),
              ('vehicle_speed_mps', 'vehicle speed', 'm/s'),
              ('absorber_twist', 'absorber twist', 'rad'),
              ('throttle', 'throttle input', ''),
              ('torque_input', 'torque input', 'N*m'),
              ('mean_torque', 'mean torque Mg in effect', 'N*m'))
#: DrivetrainState.input_source numbers, by name (files/output_encoding.SOURCES).
SOURCE_NAMES = {0: 'parameter', 1: 'engine/torque', 2: 'engine/throttle', 3: 'stale'}


def peaks(run):
    """Return the Peak of each quantity of a files.recording.Run that has samples."""
    out = []
    for name, label, unit in QUANTITIES:
        series = getattr(run, name)
        if not len(series):
            continue
        lo, hi = int(np.argmin(series.value)), int(np.argmax(series.value))
        out.append(Peak(label, unit, float(series.value[lo]), float(series.time[lo]),
                        float(series.value[hi]), float(series.time[hi])))
    return tuple(out)


def run_info(run, initial, changes, topics=None):
    """
    Summarize a Run with the parameters read_parameters() gave (initial, changes).

    topics: {topic: messages} of every topic of the file (recording.topic_counts),
    else the Run's own topics.
    """
    defaults = P.defaults()
    element_defaults = _element_defaults(initial)
    parameters = {k: v for k, v in initial.items()
                  if k in P.SPECS and k not in element_defaults}
    non_default = {k: (v, defaults[k]) for k, v in parameters.items() if v != defaults[k]}
    elements = {k: initial.get(k, d) for k, d in element_defaults.items()}
    epoch = int(initial.get('run.epoch_ns', 0) or 0)
    start = run.start_ns
    timed = [((t - start) / 1e9 if start else (t - epoch) / 1e9, c) for t, c in changes]
    return RunInfo(path=run.path, namespace=run.namespace,
                   mode=str(initial.get('run.mode', 'unknown')), duration=run.duration,
                   samples=len(run.engine_angle),
                   topics=dict(run.topics if topics is None else topics),
                   parameters=parameters, non_default=non_default, changes=timed,
                   peaks=peaks(run), elements=elements,
                   element_non_default={k: (v, element_defaults[k])
                                        for k, v in elements.items()
                                        if v != element_defaults[k]},
                   shadowed=tuple(k for k in element_defaults if k in P.SPECS),
                   **inputs_in_effect(run))


def inputs_in_effect(run):
    """Return {input_sources, oldest_input} of a Run's drivetrain/state (empty without it)."""
    if not len(run.input_source):
        return {}
    codes, counts = np.unique(run.input_source.value.astype(int), return_counts=True)
    ages = run.input_age.value[np.isfinite(run.input_age.value)]
    return {'input_sources': {SOURCE_NAMES.get(int(c), str(c)): int(n)
                              for c, n in zip(codes, counts)},
            'oldest_input': float(ages.max()) if ages.size else None}


def _element_defaults(initial):
    """Return {element quantity: the description's value} of a recorded description, or {}."""
    from .description import from_values
    if not initial.get('model.description'):
        return {}
    description = from_values({'model.description': initial['model.description']})
    return {name: spec.default for name, spec in P.element_specs(description).items()}
