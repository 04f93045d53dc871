"""
A described drivetrain streamed live to rerun: every inertia and spring by name.

The node running a chain (model.file) feeds ChainLiveLogger a batch of
cycles at a time (add_rows); its background thread, sink handling, status
and close are live.LiveLogger's. The entity paths are those of the offline
view (chain_view.py), named after the Assembly's inertias and springs, so a
new element kind's outputs show up with no change here:

- chain/speed/NAME, chain/angle/NAME (rad/s, rad): every inertia;
- chain/torque/NAME, chain/twist/NAME (N·m, rad): every spring;
- input/throttle (1) and input/torque (N·m, the mean torque Mg the cycle
  ran on), speed/vehicle_kmh (the vehicle speed × 3.6), as the paper car's;
- schematic/...: the chain's machine picture (chain_schematic.py), every
  inertia a disc whose mark turns with its vibration, drawn by the paper
  car's schematic.Schematic at its frame rate.
"""

import time

import numpy as np
import rerun.blueprint as rrb

from . import chain_schematic, chain_view
from . import live as viz

#: The inputs shown live: both, as the paper car's live view.
INPUTS = ('input/throttle', 'input/torque')
_SPEED = viz.SERIES_BY_KEY['vehicle_speed_mps']
_FIELDS = tuple(field for _, _, field, _ in chain_view.GROUPS)


class ChainLiveLogger(viz.LiveLogger):
    """
    live.LiveLogger of a chain: rows of core.chain_simulator outputs instead of samples.

    assembly: the chain's Assembly (its inertias and springs are the columns
    of the rows given to add_rows; its machine the schematic's). `capacity`
    bounds the batches queued (one a cycle in real time; a fast-mode batch
    holds many cycles).
    """

    def __init__(self, assembly, mode='off', url=None, path=None, **kwargs):
        """Check the arguments (ValueError) and start the sender (not for mode off)."""
        # Before the base class starts the thread whose _open reads them.
        self.names, self.spring_names = tuple(assembly.names), tuple(assembly.spring_names)
        super().__init__(mode, url, path, machine=chain_schematic.machine(assembly), **kwargs)

    def add_rows(self, times, rows, vehicle_speed_mps, throttle, torque_input):
        """
        Queue a batch of cycles; never blocks, never raises.

        times: simulation times, s; rows: an object with the (cycles, n)
        arrays speeds, angles (n inertias), torques, twists (n springs);
        vehicle_speed_mps: per cycle; throttle, torque_input: the batch's.
        """
        if self._closed or self._thread is None:
            return
        count = len(times)
        if len(self._queue) >= self.capacity:
            self._dropped_full += count
            return
        blocks = {field: getattr(rows, field) for field in _FIELDS}
        self._queue.append((np.asarray(times, dtype=float), blocks,
                            np.asarray(vehicle_speed_mps, dtype=float).reshape(-1),
                            float(throttle), float(torque_input)))
        self._added += count

    def _blueprint(self):
        left, right = chain_view.views(self.names, self.spring_names, INPUTS, self.window)
        left = rrb.Vertical(chain_view.machine_view(self.schematic.machine), left,
                            row_shares=[1.0, 2.0])
        right.append(viz.series_view(_SPEED.name, [_SPEED.path], self.window, legend=False))
        return rrb.Blueprint(rrb.Horizontal(left, rrb.Vertical(*right)),
                             rrb.TimePanel(timeline=viz.SIM_TIME, play_state='following'),
                             collapse_panels=False)

    def _log_static(self, rec):
        chain_view.log_styles(rec, self.names, self.spring_names, INPUTS)
        rec.log(_SPEED.path, viz.series_lines(_SPEED.name, _SPEED.color), static=True)
        self.schematic.log_static(rec)
        self.schematic.forget_sent_scale()  # a new viewer needs the 'twist ×N' label too

    def _send(self, items):
        started, cpu = time.perf_counter(), time.thread_time()
        times = np.concatenate([item[0] for item in items])
        blocks = {field: np.concatenate([item[1][field] for item in items])
                  for field in _FIELDS}
        chain_view.log_groups(self.recording, times, self.names, self.spring_names, blocks)
        viz.log_series(self.recording, _SPEED.path, times,
                       np.concatenate([item[2] for item in items]), _SPEED.scale)
        for k, path in enumerate(INPUTS):
            viz.log_series(self.recording, path, times, np.concatenate(
                [np.full(len(item[0]), item[3 + k]) for item in items]))
        time.sleep(0)  # let a waiting real-time thread have the GIL (live.py)
        self.schematic.stream_angles(self.recording, times, blocks['angles'].T)
        self._sent += len(times)
        self._batches += 1
        self._send_seconds += time.perf_counter() - started
        self._send_cpu_seconds += time.thread_time() - cpu
