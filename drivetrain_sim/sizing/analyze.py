"""
The analysis of a configuration: what `drivetrain-sim analyze` reports.

Natural frequencies and mode shapes of eq. (1) with and without the
absorber, the speeds at which the engine order excites each mode, and the
shaft torque per N·m of excitation over engine and vehicle speed, undamped
and damped. Every number of the command's text is in Analysis.as_json();
cli/analyze.py formats it and cli/_sizing_plots.py draws it.

Damping, where the configuration has none (the paper's assumption b): the
undamped curves are as they are (infinite at the natural frequencies, None
in the lists), and the damped ones use the damping ratio on each link left
at 0 (frequency_response.damping_for_curves).
"""

import dataclasses

import numpy as np

from ._figures import float_list, parameters_dict, speeds
from .frequency_response import antiresonance, damped_mode_table, damping_for_curves, \
    DEFAULT_DAMPING_RATIO, frequency_grid, modes, refined_peaks, response, speed_scale

#: Points of the response curves.
CURVE_POINTS = 801


@dataclasses.dataclass(frozen=True)
class Analysis:
    """
    The analysis, one field per part of the report (dicts and lists of floats).

    parameters: the configuration's Drivetrain; speed_scale: the engine
    order, wheel radius and final drive behind the speeds; damping: the
    damping of the damped curves and where it comes from; with_absorber,
    without_absorber: modes, damped modes, response peaks (and the
    antiresonance); frequency_response: the curves over the grid.
    """

    parameters: dict
    speed_scale: dict
    excitation_amplitude_nm: float
    damping: dict
    with_absorber: dict
    without_absorber: dict
    frequency_response: dict

    def as_json(self):
        """Return the fields as one dict, in the order of the report."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def analyze(params, values, order=None, damping_ratio=DEFAULT_DAMPING_RATIO, rpm_range=None,
            points=CURVE_POINTS):
    """
    Return the Analysis of a Drivetrain (eq. 1) and its configuration's values.

    values: the flat ROS-named values the speeds come from (speed_scale);
    order: the engine order (default: the values' excitation.order, else 2);
    rpm_range: (low, high) engine rpm of the curves (default: 0.4 x the
    lowest to 1.6 x the highest natural frequency).
    """
    scale = speed_scale(values, order)
    with_abs = params.with_changes(absorber_enabled=True)
    without = params.with_changes(absorber_enabled=False)
    damping = damping_for_curves(with_abs, damping_ratio)
    undamped = {'shaft_damping': 0.0, 'absorber_damping': 0.0}
    damped = {'shaft_damping': damping.shaft, 'absorber_damping': damping.absorber}
    modes_with, modes_without = modes(with_abs, scale), modes(without, scale)
    if rpm_range is None:
        elastic = [m['frequency_rad_s'] for m in modes_with + modes_without]
        low, high = 0.4 * min(elastic), 1.6 * max(elastic)
    else:
        low, high = (float(w) for w in scale.frequency_at_rpm(rpm_range))
    grid = frequency_grid(low, high, points)
    curves, chains = {}, {}
    config_undamped = params.shaft_damping == 0.0 and params.absorber_damping == 0.0
    damping_entry = dict(damping.as_dict(), note=(
        'the configuration has no damping (the paper\'s assumption b): the undamped curves '
        'are infinite at the natural frequencies; the damped curves use the default damping '
        f'ratio {damping_ratio:g} on each link left at 0' if config_undamped else
        'damped curves: the configuration\'s damping, the default damping ratio '
        f'{damping_ratio:g} on a link left at 0; undamped curves: d = dn = 0'))
    for key, chain, found in (('with_absorber', with_abs, modes_with),
                              ('without_absorber', without, modes_without)):
        d_chain = chain.with_changes(**{k: v for k, v in damped.items()
                                        if chain.absorber_enabled or k == 'shaft_damping'})
        u_chain = chain.with_changes(**undamped)

        def magnitude(w, c=d_chain):
            return np.abs(response(c, w).shaft_torque)
        d_curve = magnitude(grid)
        u_curve = np.abs(response(u_chain, grid).shaft_torque)
        curves[key] = {'undamped': u_curve, 'damped': d_curve}
        peaks = [dict(speeds(scale, w), shaft_torque_per_nm=v,
                      shaft_torque_amplitude_nm=v * params.excitation_amplitude)
                 for w, v in refined_peaks(magnitude, grid, d_curve)]
        entry = {
            'natural_frequencies_rad_s': [m['frequency_rad_s'] for m in found],
            'natural_frequencies_hz': [m['frequency_hz'] for m in found],
            'modes': found,
            'damped_modes': damped_mode_table(d_chain),
            'damped_response_peaks': peaks,
        }
        if chain.absorber_enabled:
            entry['antiresonance'] = speeds(scale, antiresonance(chain))
        chains[key] = entry
    return Analysis(
        parameters=parameters_dict(params), speed_scale=scale.as_dict(),
        excitation_amplitude_nm=params.excitation_amplitude, damping=damping_entry,
        with_absorber=chains['with_absorber'], without_absorber=chains['without_absorber'],
        frequency_response={
            'quantity': 'shaft torque amplitude per N*m of excitation amplitude on J1',
            'frequency_rad_s': grid.tolist(),
            'engine_rpm': scale.engine_rpm(grid).tolist(),
            'vehicle_speed_km_h': scale.vehicle_speed_km_h(grid).tolist(),
            'with_absorber': {k: float_list(v) for k, v in curves['with_absorber'].items()},
            'without_absorber': {k: float_list(v)
                                 for k, v in curves['without_absorber'].items()},
        })
