"""The figure of `tune --runup` on a pendulum absorber: runup_absorbers.png."""

import os

import numpy as np

#: Each drive's colour and line.
STYLES = {'no absorber': ('tab:gray', '-'), 'spring absorber': ('tab:blue', '-'),
          'pendulum absorber': ('tab:red', '-')}


def plot_absorbers(runup, directory):
    """Write runup_absorbers.png from RunUpComparison.as_json(); return its path."""
    from ._sizing_plots import _pyplot
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    rpm = np.array(runup['engine_rpm'])
    fig, ax = plt.subplots(figsize=(9, 5))
    s, p = runup['spring_absorber'], runup['pendulum_absorber']
    labels = {'no absorber': 'no absorber',
              'spring absorber': f"spring absorber (the paper's kind), tuned to "
                                 f"{s['frequency_rad_s']:.0f} rad/s",
              'pendulum absorber': f"pendulum absorber, order {p['order']:g}, "
                                   f"{p['mass']:g} kg"}
    for variant, amplitude in runup['amplitude_nm'].items():
        colour, line = STYLES.get(variant, ('black', '-'))
        ax.semilogy(rpm, np.array(amplitude, float), line, color=colour, lw=1.4,
                    label=labels.get(variant, variant))
    ax.set_xlabel('engine speed [rpm]')
    ax.set_ylabel(f"order {runup['order']:g} in {runup['spring']} torque [N·m]")
    ax.set_title(f"Full-throttle run-up: the same inertia ({s['inertia']:.3g} kg·m²) as a "
                 'spring absorber and as an order-tuned pendulum', fontsize=10)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    path = os.path.join(directory, 'runup_absorbers.png')
    fig.savefig(path, dpi=120, bbox_inches='tight')
    plt.close(fig)
    return path
