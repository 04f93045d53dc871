"""
A recording as one table, a row per published sample: what `export` writes.

Columns (SI, REP 103): time_s (from the run's first sample), then the
joint_states of each joint (angle rad, speed rad/s, effort N·m), the shaft
and absorber torques, the absorber twist and the vehicle speed m/s; the
inputs, held from each message on (zero-order hold, NaN before the first).
A described drivetrain's recording (model.description) has its own columns,
named after its elements (chain_table). Computation only: it returns a
Table; writing is cli/export.py's.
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
           ('torque_input_nm', 'torque_input', 'N*m'),
           ('mean_torque_nm', 'mean_torque', 'N*m'),
           ('input_source', 'input_source', ''),
           ('input_age_s', 'input_age', 's'))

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


#: The columns of each inertia and each spring of a described drivetrain: (suffix, unit).
INERTIA_COLUMNS = (('angle_rad', 'rad'), ('speed_rad_s', 'rad/s'),
                   ('external_torque_nm', 'N*m'))
SPRING_COLUMNS = (('twist_rad', 'rad'), ('twist_rate_rad_s', 'rad/s'), ('torque_nm', 'N*m'))
#: A described drivetrain's columns from drivetrain/state: (column, ChainRun.state key,
#: unit); the engine and load torque are already the inertias' external torques.
STATE_COLUMNS = (('vehicle_speed_m_s', 'vehicle_speed', 'm/s'),
                 ('mean_torque_nm', 'mean_torque', 'N*m'),
                 ('throttle_in_effect', 'throttle', ''),
                 ('input_source', 'input_source', ''),
                 ('input_age_s', 'input_age', 's'))


def chain_table(run):
    """
    Return the Table of a files.chain_recording.ChainRun: a row per tick, columns by name.

    time_s (from the first tick, as table()), then NAME_angle_rad,
    NAME_speed_rad_s and NAME_external_torque_nm (the engine torque on the
    engine's inertia, minus the road load on the load's, else 0) of every
    inertia, engine to road; NAME_twist_rad, NAME_twist_rate_rad_s and
    NAME_torque_nm of every spring; the input of each tick (throttle_input,
    or torque_input_nm); where the recording has drivetrain/state, its
    vehicle speed and input in effect (STATE_COLUMNS, as table()'s).
    """
    if not run.stamps.size:
        raise ValueError(f'{run.path}: no drivetrain/joint_states samples to export')
    columns = {'time_s': (run.stamps - run.stamps[0]) / 1e9}
    units = {'time_s': 's'}
    for names, blocks, suffixes in ((run.names, (run.angles, run.speeds, run.efforts),
                                     INERTIA_COLUMNS),
                                    (run.spring_names, (run.twists, run.twist_rates,
                                                        run.torques), SPRING_COLUMNS)):
        for k, name in enumerate(names):
            for block, (suffix, unit) in zip(blocks, suffixes):
                column = f'{name}_{suffix}'
                if column in columns:
                    raise ValueError(f'{run.path}: two columns named {column}')
                columns[column], units[column] = np.asarray(block[:, k], dtype=float), unit
    throttle = run.input_topic.endswith('throttle')
    column = 'throttle_input' if throttle else 'torque_input_nm'
    columns[column], units[column] = np.asarray(run.inputs, dtype=float), '' if throttle else 'N*m'
    for column, name, unit in STATE_COLUMNS if run.state else ():
        if column in columns:
            raise ValueError(f'{run.path}: two columns named {column}')
        columns[column], units[column] = np.asarray(run.state[name], dtype=float), unit
    return Table(columns, units)
