"""
``drivetrain-sim view REC.mcap`` of a described drivetrain (model.description), by name.

The recording's joint_states and spring_torques (files.chain_recording) go to
entity paths named after the elements, on the sim_time timeline:

- chain/speed/NAME: every inertia's speed, rad/s (engine to road);
- chain/angle/NAME: every inertia's angle, rad;
- chain/torque/NAME: every spring's torque, N·m;
- chain/twist/NAME: every spring's twist φa/ratio − φb, rad;
- input/throttle (1) or input/torque (N·m): the input of each tick;
- summary: the peak |torque| of every spring and the engine's speed range.

The blueprint has a time-series view of each group, and the views are those
of view.py's file or viewer (this module logs; view.py sinks it). The three-
mass schematic and order map are the paper car's, not drawn here.
"""

import os

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import live as viz
from ..files import description as D

#: (group, unit, the ChainRun field, the names' field) of the logged series.
GROUPS = (('speed', 'rad/s', 'speeds', 'names'), ('angle', 'rad', 'angles', 'names'),
          ('torque', 'N·m', 'torques', 'spring_names'),
          ('twist', 'rad', 'twists', 'spring_names'))
_PALETTE = ((230, 120, 60), (90, 160, 230), (120, 200, 110), (220, 90, 160),
            (240, 200, 80), (150, 120, 230), (80, 200, 200), (200, 200, 200),
            (250, 140, 140), (140, 250, 180))


def path_of(group, name):
    """Return the entity path of one element's series."""
    return f'chain/{group}/{name}'


def _input_path(run):
    return 'input/throttle' if run.input_topic.endswith('throttle') else 'input/torque'


def blueprint(run):
    """Return the blueprint: speeds and spring torques on the left, angles and twists right."""
    def series(group, unit):
        names = getattr(run, dict((g, n) for g, _, _, n in GROUPS)[group])
        return rrb.TimeSeriesView(origin='/', name=f'{group}, {unit}',
                                  contents=['+ /' + path_of(group, n) for n in names],
                                  plot_legend=rrb.PlotLegend(visible=True))
    unit = '1' if run.input_topic.endswith('throttle') else 'N·m'
    left = rrb.Vertical(series('speed', 'rad/s'), series('torque', 'N·m'))
    right = rrb.Vertical(series('angle', 'rad'), series('twist', 'rad'),
                         rrb.TimeSeriesView(origin='/', name=f'input, {unit}',
                                            contents=['+ /' + _input_path(run)]),
                         rrb.TextDocumentView(origin='/' + viz.SUMMARY, name='summary'))
    return rrb.Blueprint(rrb.Horizontal(left, right),
                         rrb.TimePanel(timeline=viz.SIM_TIME), collapse_panels=False)


def summary_text(run):
    """Return the drive summary (markdown): spring peaks, engine speed range."""
    lines = ['## drive summary (a described drivetrain)', '',
             f'- file: `{os.path.basename(run.path)}`, namespace `{run.namespace or "/"}`',
             f'- {len(run.names)} inertias, {len(run.spring_names)} springs, '
             f'{run.stamps.size} ticks, {run.time[-1] - run.time[0]:.3f} s']
    name = D.from_values(run.parameters).engine_inertia
    if name in run.names:
        engine = run.speeds[:, run.names.index(name)]
        lines.append(f'- {name} speed {engine.min():.1f} .. {engine.max():.1f} rad/s')
    lines.append('- peak |torque|: ' + ', '.join(
        f'{name} {np.max(np.abs(run.torques[:, k])):.1f} N·m'
        for k, name in enumerate(run.spring_names)))
    return '\n'.join(lines)


def log_chain(recording, run):
    """Log a files.chain_recording.ChainRun to `recording`; return the values sent."""
    t = run.time
    sent = 0
    for group, unit, field, names_field in GROUPS:
        block = getattr(run, field)
        for k, name in enumerate(getattr(run, names_field)):
            path = path_of(group, name)
            recording.log(path, viz.series_lines(f'{name} {group}, {unit}',
                                                 _PALETTE[k % len(_PALETTE)]), static=True)
            sent += viz.log_series(recording, path, t, block[:, k])
    path = _input_path(run)
    recording.log(path, viz.series_lines(run.input_topic.split('/')[-1], (235, 235, 235)),
                  static=True)
    sent += viz.log_series(recording, path, t, run.inputs)
    recording.log(viz.SUMMARY, rr.TextDocument(summary_text(run), media_type='text/markdown'),
                  static=True)
    return sent
