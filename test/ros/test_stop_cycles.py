"""A smoke run of tools/stop_cycles.py: a few start/stop cycles of real node processes."""

from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('extra', [['--record'], ['--signal', 'term', '--mode', 'fast']])
def test_stop_cycles_smoke_every_stop_within_a_second(extra):
    """Three cycles: each stop within the tool's 1-s limit, exit 0, and the worst reported."""
    done = subprocess.run([sys.executable, str(REPO / 'tools' / 'stop_cycles.py'),
                           '--cycles', '3', '--run', '0.2', *extra],
                          capture_output=True, text=True, timeout=300)
    print(done.stdout)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.rstrip().splitlines()
    assert lines[-1] == 'stop_cycles: pass'
    worst = re.search(r'stop worst (\d+\.\d+) s', lines[-2])
    assert worst and float(worst.group(1)) <= 1.0, lines[-2]
    assert 'late (> 1 s) 0, hung 0, exits other than 0 0' in lines[-2]
