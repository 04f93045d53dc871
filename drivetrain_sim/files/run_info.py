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
    parameters = {k: v for k, v in initial.items() if k in P.SPECS}
    non_default = {k: (v, defaults[k]) for k, v in parameters.items() if v != defaults[k]}
    epoch = int(initial.get('run.epoch_ns', 0) or 0)
    start = run.start_ns
    timed = [((t - start) / 1e9 if start else (t - epoch) / 1e9, c) for t, c in changes]
    return RunInfo(path=run.path, namespace=run.namespace,
                   mode=str(initial.get('run.mode', 'unknown')), duration=run.duration,
                   samples=len(run.engine_angle),
                   topics=dict(run.topics if topics is None else topics),
                   parameters=parameters, non_default=non_default, changes=timed,
                   peaks=peaks(run), **inputs_in_effect(run))


def inputs_in_effect(run):
    """Return {input_sources, oldest_input} of a Run's drivetrain/state (empty without it)."""
    if not len(run.input_source):
        return {}
    codes, counts = np.unique(run.input_source.value.astype(int), return_counts=True)
    ages = run.input_age.value[np.isfinite(run.input_age.value)]
    return {'input_sources': {SOURCE_NAMES.get(int(c), str(c)): int(n)
                              for c, n in zip(codes, counts)},
            'oldest_input': float(ages.max()) if ages.size else None}
