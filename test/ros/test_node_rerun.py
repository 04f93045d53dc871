"""The node streaming to rerun: a saved .rrd verified and read back; no viewer, no harm."""

import itertools
import os
import socket

import numpy as np
import pytest
from rclpy.parameter import Parameter

from drivetrain_sim.viz import live as viz
from ros_harness import Harness, params_from_file, to_ns
from rerun_kit import read_rrd, verify
from testkit import PAPER_CONFIG as CONFIG

MS = 1_000_000
_names = itertools.count()


pytestmark = pytest.mark.usefixtures('ros')


def viewer_node(*extra, lockstep=True):
    """Return a Harness whose node streams to rerun with the given parameters."""
    params = params_from_file(CONFIG) + list(extra)
    if lockstep:
        params.append(Parameter('use_sim_time', value=True))
    return Harness(f'/rerun_test_{os.getpid()}_{next(_names)}', params)


@pytest.mark.filterwarnings('ignore:RRD file has no footer')
def test_saved_stream_verifies_and_holds_the_published_values(tmp_path):
    """rerun.mode save: `rerun rrd verify` passes; torque/shaft equals the published torque."""
    path = tmp_path / 'live.rrd'
    h = viewer_node(Parameter('rerun.mode', value='save'),
                    Parameter('rerun.path', value=str(path)))
    try:
        h.wait_connected()
        h.tick(0)
        published = {}
        for k in range(1, 301):
            m = h.tick(k * MS)
            published[to_ns(m.header.stamp)] = m.effort[1]
    finally:
        h.close()
    check = verify(path)
    assert check.returncode == 0, check.stdout + check.stderr
    temporal, static = read_rrd(path)
    times, values = temporal['/torque/shaft']
    got = dict(zip(times.tolist(), values.tolist()))
    assert set(published) <= set(got)
    assert all(got[t] == v for t, v in published.items())
    for entity in ('/torque/absorber', '/angle/engine', '/speed/vehicle_kmh', '/absorber/twist'):
        assert entity in temporal, entity
    assert any(p.startswith('/schematic') for p in list(temporal) + list(static))


def test_no_viewer_listening_leaves_the_loop_untouched():
    """rerun.mode connect to a loopback port where nothing listens: outputs go on, WARN."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    h = viewer_node(Parameter('rerun.mode', value='connect'),
                    Parameter('rerun.url', value=f'rerun+http://127.0.0.1:{port}/proxy'),
                    lockstep=False)
    try:
        h.wait_for(lambda: len(h.joints) > 2000, 20.0, 'outputs without a viewer')
        stamps = np.array([to_ns(m.header.stamp) for m in h.joints[-1000:]])
        assert np.all(np.diff(stamps) == MS)
        h.wait_for(lambda: (h.diagnostic('drivetrain_sim: rerun') or (0, ''))[1].startswith(
            'waiting'), 5.0, 'the rerun status in /diagnostics')
        assert h.diagnostic('drivetrain_sim: rerun')[2]['url'].endswith(f'{port}/proxy')
        assert h.diagnostic('drivetrain_sim: timing')[2]['publish_rate_hz'] != '0.0'
    finally:
        h.close()
    assert viz.DEFAULT_URL.startswith('rerun+http://127.0.0.1')


@pytest.mark.filterwarnings('ignore:RRD file has no footer')
def test_view_cli_converts_a_recording_of_ours(tmp_path):
    """`drivetrain-sim view REC.mcap --save OUT.rrd` on a simulate recording: verified, same M."""
    import subprocess
    import sys
    from pathlib import Path
    from drivetrain_sim.files.recording import read_run
    from drivetrain_sim.ros.simulate import simulate
    scenario = tmp_path / 'short.yaml'
    scenario.write_text('duration: 1.0\npoints:\n  - {time: 0.0, throttle: 0.4}\n'
                        '  - {time: 1.0, throttle: 0.6}\n')
    mcap = tmp_path / 'short.mcap'
    simulate(str(scenario), out=str(mcap), namespace='/car')
    rrd = tmp_path / 'short.rrd'
    cli = Path(sys.executable).parent / 'drivetrain-sim'
    done = subprocess.run([str(cli), 'view', str(mcap), '--save', str(rrd)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert verify(rrd).returncode == 0
    temporal, _ = read_rrd(rrd)
    run = read_run(mcap)
    times, values = temporal['/torque/shaft']
    assert values.size == len(run.shaft_torque)
    np.testing.assert_array_equal(values, run.shaft_torque.value)
    assert '/envelope/max' in temporal and '/dynamic_factor/instant' in temporal
