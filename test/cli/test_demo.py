"""
`drivetrain-sim demo --paper` (the paper's run-up) is reproducible (docs/examples.md).

The real command starts its two nodes three times over loopback DDS; the
recordings are read back here with rosbags, independently of the demo's own
reader, and the ramp each node received and the peak shaft torque on it are
compared run to run.
"""

import glob
import os
import subprocess
import sys

from testkit import read_back, topic_ending

#: The agreement docs/examples.md states for the peak shaft torque of a 2-s run-up with the
#: offline run of its ramp: its peak is a crest near the ramp's steep end, where a late
#: cycle under load shows most. The spread between runs is printed, not asserted.
PEAK_TOLERANCE = 0.05


def ramp_peak(path, after=0.0):
    """
    Return (first throttle, last throttle, peak shaft torque between them) of a file.

    after: leave out the first `after` s of the ramp.
    """
    messages = read_back(path)
    throttle = [(t, m.data) for t, m in topic_ending(messages, '/engine/throttle')]
    torque = [(t, m.data) for t, m in topic_ending(messages, '/drivetrain/shaft_torque')]
    throttle.sort()
    start, end = throttle[0][0], throttle[-1][0]
    peak = max(v for t, v in torque if start + after * 1e9 <= t <= end)
    return throttle[0][1], throttle[-1][1], peak


def test_demo_ramp_starts_when_the_nodes_listen_and_repeats(tmp_path):
    out = subprocess.run(
        [sys.executable, '-m', 'drivetrain_sim.cli.main', 'demo', '--paper', '--duration', '2',
         '--repeat', '3', '--no-view', '--directory', str(tmp_path)],
        capture_output=True, text=True, timeout=240, env=dict(os.environ))
    assert out.returncode == 0, out.stderr[-2000:]
    assert 'spread over runs' in out.stdout
    scenario = tmp_path / 'ramp.yaml'
    scenario.write_text('duration: 2.0\ninterpolation: linear\npoints:\n'
                        '  - {time: 0.0, throttle: 0.3}\n  - {time: 2.0, throttle: 0.8}\n',
                        encoding='utf-8')
    for case in ('with_absorber', 'without_absorber'):
        files = sorted(glob.glob(str(tmp_path / f'runup-{case}-*.mcap')))
        assert len(files) == 3, files
        runs = [ramp_peak(f) for f in files]
        for first, last, _ in runs:
            # On the old demo the first throttle a node heard was mid-ramp (0.386).
            assert abs(first - 0.3) < 0.005 and abs(last - 0.8) < 0.005, runs
        # The spread of the peaks over the runs is how evenly real time went (printed, and
        # by the demo too): a figure of the machine's load, not of the demo's function.
        peaks = [p for _, _, p in runs]
        print(f'\n{case}: peaks {peaks}, spread {(max(peaks) - min(peaks)) / max(peaks):.1%}')
        # What ran is the ramp 0.3 -> 0.8: the offline run of that scenario peaks alike
        # (its start differs: it begins at Mg = 0, the demo at the ramp's first torque,
        # so the first second is left out of both).
        offline = tmp_path / f'offline-{case}.mcap'
        done = subprocess.run(
            [sys.executable, '-m', 'drivetrain_sim.cli.main', 'simulate', str(scenario),
             '--set', f'absorber.enabled={str(case == "with_absorber").lower()}',
             '--out', str(offline)], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        reference = ramp_peak(offline, after=1.0)[2]
        late = [ramp_peak(f, after=1.0)[2] for f in files]
        assert all(abs(p - reference) <= PEAK_TOLERANCE * reference for p in late), \
            (case, reference, late)
