"""
One run of a sweep: a design on a drive, through the offline driver, to one row.

A Task carries everything a run needs (it is what an engine ships to a
worker); run(task) returns the row: the design's values, the drive's path
and content hash, the metrics, the wall time and the error (None if the run
succeeded). Any failure of the run (a missing, foreign or truncated drive
file, a design the model refuses) is that row's error: the sweep goes on.
A described drivetrain's run (model.description among the base values) is
ros.simulate_chain.drive, measured by sweep.metrics.chain_metrics.
The numbers depend only on the task (the same kernel, single-threaded BLAS),
not on the process or machine that ran it. No ROS imports.
"""

from dataclasses import dataclass
import functools
import hashlib
import json
import math
import time

import numpy as np

from ..core.offline import drive, Sink
from .metrics import chain_metrics, DriveSeries, measure, measure_chain

#: Read size when hashing a drive file, bytes.
_CHUNK = 1 << 20


@dataclass(frozen=True)
class Task:
    """One (design, drive) pair with the spec's base values and metrics."""

    design_index: int
    design: dict
    base: dict
    drive: str
    drive_sha256: object    # str, or None when the file could not be read
    metrics: tuple

    @property
    def key(self):
        """Identity of the row: what it was computed from (for resuming)."""
        text = json.dumps([self.design, self.base, self.drive, self.drive_sha256,
                           list(self.metrics)], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]


def file_sha256(path):
    """Return the SHA-256 of a file's content (hex), or None if it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, 'rb') as stream:
            for chunk in iter(lambda: stream.read(_CHUNK), b''):
                digest.update(chunk)
    except OSError:
        return None
    return digest.hexdigest()


class _Series(Sink):
    """Collect the shaft torque, vehicle speed and absorber twist of every tick."""

    def __init__(self, runtime):
        self.runtime = runtime
        self.parts = []

    def on_outputs(self, times, outputs):
        self.parts.append(np.column_stack([
            np.asarray(times, dtype=float), outputs.shaft_torque,
            self.runtime.vehicle_speed(outputs.vehicle_speed),
            np.asarray(outputs.absorber_angle) - np.asarray(outputs.engine_angle)]))

    def series(self):
        rows = np.concatenate(self.parts) if self.parts else np.empty((0, 4))
        return DriveSeries(*rows.T)


_BLAS_LIMITED = False


@functools.lru_cache(maxsize=8)
def _recording(path, sha256):
    """
    Read a recording once per process and content (keyed by its hash).

    Reading an MCAP costs 25 times the run of a 1-s drive (measured: 225 ms
    against 9 ms); the engines hand a worker one drive's designs in a row.
    """
    from ..ros.simulate import read_recording
    return read_recording(path)


def _simulate(task):
    global _BLAS_LIMITED
    if not _BLAS_LIMITED:
        # A worker process is not started by our CLI: limit its BLAS here too.
        from .. import single_threaded_blas
        single_threaded_blas()
        _BLAS_LIMITED = True
    from ..ros.simulate import from_recording, from_scenario
    if task.drive_sha256 is None:
        raise FileNotFoundError(f'cannot read {task.drive}')
    found = file_sha256(task.drive)
    if found != task.drive_sha256:
        raise OSError(f'{task.drive} is not the file the sweep hashed (sha256 '
                      f'{task.drive_sha256[:12]}..., here {str(found)[:12]}...)')
    overrides = dict(task.base, **task.design)
    if overrides.get('model.description'):
        return _simulate_chain(task, overrides)
    if task.drive.endswith('.mcap'):
        runtime, ticks, events, _, _ = from_recording(
            task.drive, overrides=overrides, recording=_recording(task.drive, found))
    else:
        runtime, ticks, events, _, _ = from_scenario(task.drive, overrides=overrides)
    sink = _Series(runtime)
    drive(runtime, ticks, events, sink)
    return measure(sink.series(), task.metrics)


def _simulate_chain(task, overrides):
    """Run a described drivetrain's design on a scenario or on its own kind of recording."""
    from dataclasses import replace
    from ..core.elements.assembly import assemble
    from ..files import description as D
    from ..files.scenario import load
    from ..ros.simulate_chain import drive, from_recording
    if task.drive.endswith('.mcap'):
        scenario, _ = from_recording(task.drive)
    else:
        scenario = load(task.drive)
    # The spec's values win over the drive's, as with the paper's car (from_scenario).
    scenario = replace(scenario, parameters=dict(scenario.parameters, **overrides))
    _, sim, outputs, _, _ = drive(scenario)
    known = chain_metrics(assemble(D.from_values(overrides)))
    return measure_chain(outputs, [known[name] for name in task.metrics])


def _error_text(error):
    text = ' '.join(str(error).split()) or 'no message'
    return f'{type(error).__name__}: {text}'[:500]


def run(task):
    """Run one task; return its row (a dict), the error recorded in it if the run failed."""
    start = time.perf_counter()
    try:
        metrics, error = _simulate(task), None
    except Exception as failure:  # noqa: B902 - any failure of one run is its row's error
        metrics, error = {name: math.nan for name in task.metrics}, _error_text(failure)
    row = {'key': task.key, 'design': task.design_index}
    row.update(task.design)
    row.update({'drive': task.drive, 'drive_sha256': task.drive_sha256})
    row.update(metrics)
    # Compiled and Python stepping round differently (docs/kernel.md): say which ran.
    from ..core import kernel
    row.update({'kernel': 'compiled' if kernel.available() else 'python',
                'wall_time_s': time.perf_counter() - start, 'error': error})
    return row
