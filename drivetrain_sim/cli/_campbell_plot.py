"""The plots of `analyze` on a described drivetrain: campbell.png and chain_modes.png."""

import os

import numpy as np


def plot_chain(result, directory):
    """Write campbell.png and chain_modes.png from ChainAnalysis.as_json(); return the paths."""
    from ._sizing_plots import _pyplot
    plt = _pyplot()
    os.makedirs(directory, exist_ok=True)
    c = result['campbell']
    rpm = np.array(c['engine_rpm'])
    fig, ax = plt.subplots(figsize=(9, 6))
    top = max([k * rpm[-1] / 60.0 for k in c['orders']] or [1.0])
    top = max(top, 1.1 * max([m['frequency_hz'] for m in result['modes']] or [0.0]))
    # Labels of modes closer than 3 % of the height share one line (they would overlap).
    labels, last = [], -1.0
    for r, m in enumerate(result['modes'], 1):
        ax.axhline(m['frequency_hz'], color='tab:blue', lw=1.0)
        if labels and m['frequency_hz'] - last < 0.03 * top:
            labels[-1][0].append(f"{r}: {m['frequency_hz']:.1f}")
        else:
            labels.append(([f"mode {r}: {m['frequency_hz']:.1f}"], m['frequency_hz']))
            last = m['frequency_hz']
    pendulums = c.get('pendulum_orders') or []
    if pendulums:
        # Linearized at each speed, the frequencies move: drawn as curves over the lines.
        ax.plot(rpm, np.array(c['natural_frequencies_hz']), color='tab:green', lw=1.2)
        for p in pendulums:
            line = p['order'] * rpm / 60.0
            ax.plot(rpm, line, color='tab:orange', lw=1.5, ls='--')
            ax.annotate(f"{p['name']} (order {p['order']:g})", (rpm[len(rpm) // 2],
                        line[len(rpm) // 2]), fontsize=8, color='tab:orange')
    for texts, height in labels:
        ax.annotate(', '.join(texts) + ' Hz', (rpm[0], height), xytext=(2, 2),
                    textcoords='offset points', fontsize=8, color='tab:blue')
    for k in c['orders']:
        line = k * rpm / 60.0
        ax.plot(rpm, line, color='tab:gray', lw=0.8)
        ax.annotate(f'{k:g}', (rpm[-1], line[-1]), fontsize=8, color='tab:gray')
    for x in c['crossings']:
        ax.plot(x['engine_rpm'], x['frequency_hz'], 'o', color='tab:red', ms=5)
    ax.set_xlim(rpm[0], rpm[-1])
    ax.set_ylim(0.0, top * 1.05)
    ax.set_xlabel('engine speed [rpm]')
    ax.set_ylabel('frequency [Hz]')
    ax.set_title('Campbell diagram: natural frequencies (blue'
                 + (', with the pendulums linearized: green; their orders dashed'
                    if pendulums else '') + '), engine orders (grey), crossings (red)',
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    campbell = os.path.join(directory, 'campbell.png')
    fig.savefig(campbell, dpi=120, bbox_inches='tight')
    plt.close(fig)
    names = result['inertias']
    fig, ax = plt.subplots(figsize=(9, 5))
    for m in result['modes']:
        ax.plot(range(len(names)), [m['shape'][n] for n in names], 'o-',
                label=f"mode {m['mode']}: {m['frequency_hz']:.1f} Hz")
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names, rotation=30, ha='right')
    ax.set_ylabel('mode shape (largest |angle| 1)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    modes = os.path.join(directory, 'chain_modes.png')
    fig.savefig(modes, dpi=120, bbox_inches='tight')
    plt.close(fig)
    return [campbell, modes]
