"""
A recording as one table, a row per published sample: what `export` writes.

Columns (SI, REP 103): time_s (from the run's first sample), then the
joint_states of each joint (angle rad, speed rad/s, effort N·m), the shaft
and absorber torques, the absorber twist and the vehicle speed m/s; the
inputs, held from each message on (zero-order hold, NaN before the first).
Computation only: it returns a Table; writing is cli/export.py's.
"""

from dataclasses import dataclass

import numpy as np

#: (column, Run field, unit) in the order they are written.
COLUMNS = (('time_s', None, 's'),
           ('engine_angle_rad', 'engine_angle', 'rad'),
           ('engine_speed_rad_s', 'engine_speed', 'rad/s'),
           ('vehicle_angle_rad', 'vehicle_angle', 'rad'),
           ('vehicle_shaft_speed_rad_s', 'vehicle_speed', 'rad/s'),
           ('absorber_angle_rad', 'absorber_angle', 'rad'),
           ('absorber_speed_rad_s', 'absorber_speed', 'rad/s'),
           ('engine_torque_nm', 'engine_torque', 'N*m'),
           ('shaft_torque_nm', 'shaft_torque', 'N*m'),
           ('absorber_torque_nm', 'absorber_torque', 'N*m'),
           ('absorber_twist_rad', 'absorber_twist', 'rad'),
           ('vehicle_speed_m_s', 'vehicle_speed_mps', 'm/s'),
           ('throttle_input', 'throttle', ''),
           ('torque_input_nm', 'torque_input', 'N*m'))

#: Inputs arrive at their own times: held from each message on.
HELD = ('throttle', 'torque_input')


@dataclass(frozen=True)
class Table:
    """Named float64 columns of equal length, and their units."""

    columns: dict
    units: dict

    def __len__(self):
        """Return the number of rows."""
        return len(self.columns['time_s'])


def held(series, times):
    """Zero-order hold of a Series at `times` (NaN before its first sample)."""
    if not len(series):
        return np.full(len(times), np.nan)
    index = np.searchsorted(series.time, times, side='right') - 1
    return np.where(index >= 0, series.value[np.maximum(index, 0)], np.nan)


def table(run):
    """Return the Table of a files.recording.Run: a row per joint_states sample."""
    times = run.engine_angle.time
    if not len(times):
        raise ValueError(f'{run.path}: no drivetrain/joint_states samples to export')
    columns, units = {}, {}
    for column, field, unit in COLUMNS:
        if field is None:
            values = times
        elif field in HELD:
            values = held(getattr(run, field), times)
        else:
            series = getattr(run, field)
            # A topic the recording lacks, or one with another sample count, is held too.
            values = series.value if len(series) == len(times) and \
                np.array_equal(series.time, times) else held(series, times)
        columns[column] = np.asarray(values, dtype=float)
        units[column] = unit
    return Table(columns, units)
