"""`--version` on both tools and a real `drivetrain_node --help`, through the installed scripts."""

import os
from pathlib import Path
import re
import subprocess
import sys

from drivetrain_sim.core import parameters as P

BIN = Path(sys.executable).parent
SETUP = (Path(__file__).resolve().parents[2] / 'setup.py').read_text(encoding='utf-8')


def run(*cmd):
    """Run a script beside this Python; a node that started instead would hit the timeout."""
    return subprocess.run([str(BIN / cmd[0]), *cmd[1:]], capture_output=True, text=True,
                          timeout=30, env=dict(os.environ))


def test_both_tools_print_the_setup_py_version():
    expected = re.search(r"version='([^']+)'", SETUP).group(1)
    for tool in ('drivetrain-sim', 'drivetrain_node'):
        out = run(tool, '--version')
        assert out.returncode == 0, out.stderr
        assert out.stdout.split()[-1] == expected, out.stdout


def test_node_help_lists_every_parameter_and_starts_nothing():
    out = run('drivetrain_node', '--help')
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith('usage: drivetrain_node')
    lines = out.stdout.splitlines()
    for name, spec in P.SPECS.items():
        row = next((line for line in lines if line.strip().startswith(name + ' ')
                    or line.strip().startswith(name + ' *')), None)
        assert row is not None, name
        if spec.low is not None:
            assert spec.range_text() in row, row
    # The node logs its mode when it starts: it did not.
    assert 'mode, step' not in out.stdout + out.stderr
