"""
Rerun helpers of the viz and ROS tests: a run-up to log, .rrd files read back, a rerun server.

The .rrd files are read with rerun's own reader (rerun.chunk.RrdReader) and
verified by `rerun rrd verify`; the server is the rerun binary, started here
by pid and stopped by the caller.
"""

import os
from pathlib import Path
import socket
import subprocess
import sys
import time

import numpy as np

RERUN = str(Path(sys.executable).with_name('rerun'))


def runup(seconds=3.0, start=60.0, rate=20.0, every=2, step=5e-4, absorber=True):
    """Simulate an engine-order-2 run-up; return Outputs sampled every `every` steps."""
    from drivetrain_sim.core.model import Drivetrain
    from drivetrain_sim.core.simulator import ConstantTorque, Simulator
    params = Drivetrain().with_changes(excitation_order=2.0, mean_torque=200.0,
                                       absorber_enabled=absorber, shaft_damping=0.35,
                                       absorber_damping=0.05)
    inertia = params.engine_inertia + params.vehicle_inertia + params.absorber_inertia
    sim = Simulator(params, step, ConstantTorque(200.0 - rate * inertia))
    sim.steady_start(start)
    steps = int(round(seconds / step))
    return sim.run(steps - steps % every, every)


def read_rrd(path):
    """Return {entity path: (sim_time ns array, first-scalar array)} and the static paths."""
    import pyarrow as pa
    from rerun.chunk import RrdReader
    from drivetrain_sim.viz import live as viz
    store = RrdReader(path).store()
    temporal, static = {}, set()
    for chunk in store.stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if 'Scalars:scalars' not in names or viz.SIM_TIME not in names:
            temporal.setdefault(chunk.entity_path, None)
            continue
        t = batch.column(viz.SIM_TIME).cast(pa.int64()).to_numpy()
        v = np.array([row[0] for row in batch.column('Scalars:scalars').to_pylist()])
        old = temporal.get(chunk.entity_path)
        if old is not None:
            t, v = np.concatenate([old[0], t]), np.concatenate([old[1], v])
        temporal[chunk.entity_path] = (t, v)
    for key, value in temporal.items():
        if value is not None:
            order = np.argsort(value[0], kind='stable')
            temporal[key] = (value[0][order], value[1][order])
    return temporal, static


def verify(path):
    """Run `rerun rrd verify` on a file (bounded); return the completed process."""
    return subprocess.run([RERUN, 'rrd', 'verify', str(path)], capture_output=True,
                          text=True, timeout=60, env={**os.environ, 'RERUN_ANALYTICS': 'off'})


def free_port():
    """Return a loopback TCP port nothing listens on (just now)."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def rerun_server(port, path):
    """Start a rerun server on 127.0.0.1:port saving to path; return it once it listens."""
    import rerun_cli
    binary = str(Path(rerun_cli.__file__).with_name('rerun'))
    process = subprocess.Popen([binary, '--bind', '127.0.0.1', '--port', str(port),
                                '--save', str(path)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               env={**os.environ, 'RERUN_ANALYTICS': 'off'})
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(('127.0.0.1', port), timeout=0.2):
                return process
        except OSError:
            time.sleep(0.05)
    process.kill()
    process.communicate()
    raise RuntimeError('rerun server did not start')
