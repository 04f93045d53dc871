"""
``drivetrain-sim view REC.mcap`` of a described drivetrain (model.description), by name.

The recording's joint_states and spring_torques (files.chain_recording) go to
entity paths named after the elements, on the sim_time timeline:

- chain/speed/NAME: every inertia's speed, rad/s (engine to road);
- chain/angle/NAME: every inertia's angle, rad;
- chain/torque/NAME: every spring's torque, N·m;
- chain/twist/NAME: every spring's twist φa/ratio − φb, rad;
- input/throttle (1) or input/torque (N·m): the input of each tick;
- summary: the peak |torque| of every spring, the engine's speed range and
  the dominant order;
- schematic/...: the chain's machine picture (chain_schematic.py);
- order/map, order/campbell: core.order_map of the torque into the load
  inertia (the node's drivetrain/shaft_torque) over the engine's speed.

The blueprint has a time-series view of each group (views(): the live view
of chain_live.py has the same), and the views are those
of view.py's file or viewer (this module logs; view.py sinks it).
"""

import os

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import chain_schematic
from . import live as viz
from .schematic import Schematic, SCHEMATIC_ROOT
from ..core.elements.assembly import assemble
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


def _input_paths(run):
    """Return the input series of a ChainRun: its input, and Mg in effect where recorded."""
    return [_input_path(run)] + (['input/mean_torque'] if run.state else [])


#: (entity path, legend name, unit) of the inputs a chain's view can show.
INPUTS = {'input/throttle': ('throttle', '1'), 'input/torque': ('torque input', 'N·m'),
          'input/mean_torque': ('Mg in effect (drivetrain/state)', 'N·m')}


def views(names, spring_names, inputs, window=None):
    """
    Return the blueprint's layout of a chain: speeds and spring torques left, the rest right.

    names, spring_names: the Assembly's inertias and springs (every element
    kind's outputs show up by name); inputs: entity paths of INPUTS;
    window: seconds of sim_time behind the cursor (a live run; None: all).
    """
    by_group = {'names': names, 'spring_names': spring_names}

    def series(group, unit):
        members = by_group[dict((g, n) for g, _, _, n in GROUPS)[group]]
        return viz.series_view(f'{group}, {unit}', [path_of(group, n) for n in members],
                               window)
    left = rrb.Vertical(series('speed', 'rad/s'), series('torque', 'N·m'))
    right = [series('angle', 'rad'), series('twist', 'rad')]
    right += [viz.series_view(f'{INPUTS[p][0]}, {INPUTS[p][1]}', [p], window, legend=False)
              for p in inputs]
    return left, right


def machine_view(machine):
    """Return the 2-D view of a chain's schematic (chain_schematic.Machine)."""
    return rrb.Spatial2DView(origin='/' + SCHEMATIC_ROOT,
                             name='machine (marks and bars × twist factor)',
                             visual_bounds=rrb.VisualBounds2D(x_range=machine.bounds[0],
                                                              y_range=machine.bounds[1]))


def _machine(run):
    return chain_schematic.machine(assemble(D.from_values(run.parameters)))


def blueprint(run):
    """Return the offline blueprint of a ChainRun: its machine, views, orders and summary."""
    left, right = views(run.names, run.spring_names, _input_paths(run))
    left = rrb.Vertical(machine_view(_machine(run)), left, row_shares=[1.0, 2.0])
    right.append(rrb.Tabs(
        rrb.Spatial2DView(origin='/' + viz.ORDER_MAP,
                          name='order map: |FFT| of the torque into the load'),
        rrb.Spatial2DView(origin='/' + viz.CAMPBELL,
                          name='Campbell: |FFT| over frequency and engine speed'),
        rrb.TextDocumentView(origin='/' + viz.SUMMARY, name='summary')))
    return rrb.Blueprint(rrb.Horizontal(left, rrb.Vertical(*right)),
                         rrb.TimePanel(timeline=viz.SIM_TIME), collapse_panels=False)


def log_styles(recording, names, spring_names, inputs):
    """Log the static legend name (with unit) and colour of every series of a chain."""
    by_group = {'names': names, 'spring_names': spring_names}
    for group, unit, _, names_field in GROUPS:
        for k, name in enumerate(by_group[names_field]):
            recording.log(path_of(group, name),
                          viz.series_lines(f'{name} {group}, {unit}',
                                           _PALETTE[k % len(_PALETTE)]), static=True)
    for path in inputs:
        recording.log(path, viz.series_lines(f'{INPUTS[path][0]}, {INPUTS[path][1]}',
                                             (235, 235, 235)), static=True)


def orders_of(run):
    """
    Return the core.order_map.OrderMap of the torque into the load inertia, or None.

    The torque: Assembly.load_springs() over the spring torques (the node's
    drivetrain/shaft_torque; the RWD car's two tyres) against the engine
    inertia's speed; None for a run too short for one frame.
    """
    from ..core.order_map import order_map
    assembly = assemble(D.from_values(run.parameters))
    engine = run.speeds[:, run.names.index(assembly.names[assembly.engine])]
    if run.stamps.size <= 8:
        return None
    try:
        return order_map(run.time, run.torques @ assembly.load_springs(), engine)
    except ValueError:
        return None


def _log_orders(recording, orders):
    from .view import log_map
    speed_label = 'engine speed, rad/s (× 9.55 = rpm)'
    log_map(recording, viz.ORDER_MAP, orders.amplitude, orders.orders, orders.speeds,
            'order', speed_label, lambda v: f'{v:g}')
    log_map(recording, viz.CAMPBELL, orders.campbell, orders.frequencies, orders.speeds,
            'frequency, rad/s', speed_label, lambda v: f'{v:g}')


def summary_text(run, orders=None):
    """Return the drive summary (markdown): spring peaks, engine speed range, dominant order."""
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
    if orders is not None:
        lines.append(f'- torque into the load: dominant order {orders.dominant_order:g}, '
                     f'up to {np.nanmax(orders.amplitude):.1f} N·m in the order map')
    return '\n'.join(lines)


def log_groups(recording, times, names, spring_names, blocks):
    """
    Send every inertia's and spring's series; return the values sent.

    blocks: {'speeds'|'angles'|'torques'|'twists': (ticks, n) array}, the
    columns in the order of names (inertias) or spring_names.
    """
    by_group = {'names': names, 'spring_names': spring_names}
    sent = 0
    for group, _, field, names_field in GROUPS:
        block = blocks[field]
        for k, name in enumerate(by_group[names_field]):
            sent += viz.log_series(recording, path_of(group, name), times, block[:, k])
    return sent


def log_chain(recording, run):
    """Log a files.chain_recording.ChainRun to `recording`; return the values sent."""
    t = run.time
    log_styles(recording, run.names, run.spring_names, _input_paths(run))
    sent = log_groups(recording, t, run.names, run.spring_names,
                      {field: getattr(run, field) for _, _, field, _ in GROUPS})
    sent += viz.log_series(recording, _input_path(run), t, run.inputs)
    if run.state:
        sent += viz.log_series(recording, 'input/mean_torque', t, run.state['mean_torque'])
    Schematic(machine=_machine(run)).log_angles(recording, t, run.angles.T)
    orders = orders_of(run)
    if orders is not None:
        _log_orders(recording, orders)
    recording.log(viz.SUMMARY, rr.TextDocument(summary_text(run, orders),
                                               media_type='text/markdown'), static=True)
    return sent
