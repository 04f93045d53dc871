"""
`drivetrain-sim sweep --plot DIR`: each metric over each swept parameter (matplotlib, Agg).

One PNG per metric, one panel per axis: every successful run a point (its
drive by colour), and the worst over the drives of each design joined by a
line over that axis when the axis is the only one (else as points).
No ROS imports.
"""

import os

import numpy as np

from ..sweep.metrics import METRICS


def files(spec):
    """Return the files plot() writes for a spec: sweep_METRIC.png for each metric."""
    return [f'sweep_{name}.png' for name in spec.metrics]


def plot(spec, rows, directory):
    """Write sweep_METRIC.png into directory for each metric; return the paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    os.makedirs(directory, exist_ok=True)
    good = [r for r in rows if r['error'] is None]
    drives = list(dict.fromkeys(spec.drives))
    paths = []
    for name in spec.metrics:
        metric = METRICS[name]
        figure, panels = plt.subplots(1, len(spec.axes), squeeze=False,
                                      figsize=(4.5 * len(spec.axes), 3.8))
        for axis, panel in zip(spec.axes, panels[0]):
            numeric = not isinstance(spec.designs[0][axis], (bool, str))
            for index, drive in enumerate(drives):
                mine = [r for r in good if r['drive'] == drive]
                x = [r[axis] if numeric else str(r[axis]) for r in mine]
                panel.plot(x, [r[name] for r in mine], 'o', ms=4, alpha=0.7,
                           color=f'C{index % 10}', label=os.path.basename(drive))
            if numeric and len(spec.axes) == 1 and good:
                worst = {}
                for r in good:
                    worst[r[axis]] = max(worst.get(r[axis], -np.inf), r[name])
                xs = sorted(worst)
                panel.plot(xs, [worst[x] for x in xs], 'k-', lw=1, label='worst')
            panel.set_xlabel(axis)
            panel.set_ylabel(f'{name} [{metric.unit}]' if metric.unit else name)
            panel.grid(True, alpha=0.3)
        panels[0][0].legend(fontsize=7)
        figure.suptitle(metric.description)
        figure.tight_layout()
        path = os.path.join(directory, files(spec)[spec.metrics.index(name)])
        figure.savefig(path, dpi=90)
        plt.close(figure)
        paths.append(path)
    return paths
