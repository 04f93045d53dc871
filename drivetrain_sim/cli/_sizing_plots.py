"""
The plots of analyze and tune: response.png, modes.png, tuning_response.png, runup.png.

They draw the JSON-ready dicts the commands print (Analysis.as_json() and
Recommendation.as_json() with non-finite numbers as None).
"""

import math
import os

import numpy as np

from ..core.model import Drivetrain
from ..sizing.frequency_response import frequency_grid, response

_RPM = 60.0 / (2.0 * math.pi)


#: The files analyze --plot writes.
ANALYSIS_FILES = ('response.png', 'modes.png')


def tuning_files(runup):
    """Return the files tune --plot writes (runup.png only with --runup)."""
    return ('tuning_response.png',) + (('runup.png',) if runup else ())


def plot_analysis(result, directory):
    """Write response.png (shaft torque over rpm and km/h) and modes.png into directory."""
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    fr, s = result['frequency_response'], result['speed_scale']
    rpm = np.array(fr['engine_rpm'])
    fig, ax = plt.subplots(figsize=(9, 5))
    for key, colour in (('without_absorber', 'tab:red'), ('with_absorber', 'tab:blue')):
        for kind, style in (('undamped', ':'), ('damped', '-')):
            values = np.array([np.nan if v is None else v for v in fr[key][kind]])
            ax.semilogy(rpm, values, style, color=colour,
                        label=f"{key.replace('_', ' ')}, {kind}")
        for m in result[key]['modes']:
            ax.axvline(m['engine_rpm'], color=colour, lw=0.5, alpha=0.5)
    ax.set_xlabel(f"engine speed [rpm] (order {s['order']:g} excitation, direct gear)")
    ax.set_ylabel('shaft torque per N·m of excitation')
    ax.set_ylim(1e-2, None)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    factor = s['wheel_radius_m'] / s['final_drive_ratio'] * 3.6 / _RPM
    top = ax.secondary_xaxis('top', functions=(lambda x: x * factor, lambda v: v / factor))
    top.set_xlabel('vehicle speed [km/h]')
    paths = [os.path.join(directory, 'response.png')]
    fig.tight_layout()
    fig.savefig(paths[0], dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax, key in zip(axes, ('without_absorber', 'with_absorber')):
        found = result[key]['modes']
        names = list(found[0]['shape'])
        for r, m in enumerate(found):
            ax.bar(np.arange(len(names)) + 0.35 * r, list(m['shape'].values()), width=0.35,
                   label=f"{m['frequency_rad_s']:.1f} rad/s ({m['vehicle_speed_km_h']:.1f} km/h)")
        ax.set_xticks(np.arange(len(names)) + 0.175 * (len(found) - 1))
        ax.set_xticklabels(names)
        ax.set_title(key.replace('_', ' '))
        ax.axhline(0.0, color='k', lw=0.5)
        ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(os.path.join(directory, 'modes.png'))
    fig.savefig(paths[1], dpi=120)
    plt.close(fig)
    return paths


def plot_tuning(result, directory):
    """Write tuning_response.png (each candidate over the band) and runup.png if run."""
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    p = result['parameters']
    params = Drivetrain(**{k: p[k] for k in (
        'engine_inertia', 'vehicle_inertia', 'shaft_stiffness', 'absorber_stiffness',
        'absorber_inertia', 'absorber_damping')}, shaft_damping=result['shaft_damping']['value'])
    s = result['speed_scale']
    low, high = result['band']['frequency_rad_s']
    grid = frequency_grid(low, high, 1001)
    kmh = grid / s['order'] * s['wheel_radius_m'] / s['final_drive_ratio'] * 3.6
    amplitude = result['excitation_amplitude_nm']
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    bare = response(params.with_changes(absorber_enabled=False), grid)
    top.semilogy(kmh, amplitude * np.abs(bare.shaft_torque), 'k:', label='no absorber')
    cases = [('configured', result['before']['configured_absorber'])]
    cases += list(result['recommendations'].items())
    for name, f in cases:
        r = response(params, grid, f['stiffness'], f['inertia'], f['damping'])
        label = '%s: Cn %.4g, Jn %.4g, dn %.3g' % (
            name, f['stiffness'], f['inertia'], f['damping'])
        top.semilogy(kmh, amplitude * np.abs(r.shaft_torque), label=label)
        bottom.semilogy(kmh, amplitude * np.abs(r.absorber_twist), label=name)
    # The undamped antiresonance dips to ~0: show four decades below the top only.
    for ax in (top, bottom):
        high = max(line.get_ydata().max() for line in ax.get_lines())
        ax.set_ylim(high * 1e-4, high * 2.0)
    top.set_ylabel('shaft torque amplitude [N·m]')
    bottom.set_ylabel('absorber twist amplitude [rad]')
    bottom.set_xlabel(f"vehicle speed [km/h] (engine order {s['order']:g}, direct gear)")
    if result['limits']['max_twist_rad'] is not None:
        bottom.axhline(result['limits']['max_twist_rad'], color='k', lw=0.8, ls='--',
                       label='twist limit')
    for ax in (top, bottom):
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    paths = [os.path.join(directory, 'tuning_response.png')]
    fig.savefig(paths[0], dpi=120)
    plt.close(fig)
    if 'runup' in result:
        u = result['runup']
        fig, ax = plt.subplots(figsize=(9, 5))
        for name, c in u['cases'].items():
            rpm = np.array(c['trace']['envelope_ramp_engine_speed_rad_s']) * _RPM
            ax.fill_between(rpm, c['trace']['envelope_min_shaft_torque_nm'],
                            c['trace']['envelope_max_shaft_torque_nm'], alpha=0.35,
                            label='%s: K = %.2f' % (name.replace('_', ' '), c['dynamic_factor']))
        ax.set_xlabel('engine speed [rpm] (ramp)')
        ax.set_ylabel('shaft torque, envelope over one period [N·m]')
        ax.set_title('run-up at %g rpm/s' % u['rate_rpm_per_s'])
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        paths.append(os.path.join(directory, 'runup.png'))
        fig.savefig(paths[1], dpi=120)
        plt.close(fig)
    return paths


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    return plt
