"""
The command's layout: a module per subcommand, and the three ways to start it.

Each name of cli.main.SUBCOMMANDS is the module cli/NAME.py with
add_arguments and main and a docstring that names `drivetrain-sim NAME`;
the console script, `python -m drivetrain_sim.cli` and `python -m
drivetrain_sim.cli.main` print the same and exit with the same code.
"""

import importlib
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from drivetrain_sim.cli.main import SUBCOMMANDS

CLI = Path(__file__).resolve().parents[2] / 'drivetrain_sim' / 'cli'


@pytest.mark.parametrize('name', [n for n, _ in SUBCOMMANDS])
def test_each_subcommand_is_its_own_module(name):
    """cli/NAME.py, with add_arguments(parser) and main(args), says which command it is."""
    module = importlib.import_module(f'drivetrain_sim.cli.{name}')
    assert (CLI / f'{name}.py').is_file()
    assert callable(module.add_arguments) and callable(module.main)
    assert module.__doc__.lstrip().startswith(f'`drivetrain-sim {name}'), module.__doc__


def _starts():
    script = shutil.which('drivetrain-sim', path=os.path.dirname(sys.executable))
    assert script, 'the console script is installed beside this Python (make venv)'
    return {'console script': [script],
            'python -m drivetrain_sim.cli': [sys.executable, '-m', 'drivetrain_sim.cli'],
            'python -m drivetrain_sim.cli.main': [sys.executable, '-m',
                                                  'drivetrain_sim.cli.main']}


@pytest.mark.parametrize('args, code', [(['--version'], 0),
                                        (['tune', '--frequency', '-3'], 2),
                                        (['nope'], 2)])
def test_every_way_to_start_it_answers_the_same(args, code, tmp_path):
    """Same stdout, stderr and exit code, whichever way the command is started."""
    seen = {}
    for how, start in _starts().items():
        out = subprocess.run(start + args, capture_output=True, text=True, timeout=120,
                             cwd=tmp_path)
        seen[how] = (out.returncode, out.stdout, out.stderr)
    assert {s[0] for s in seen.values()} == {code}, seen
    assert len({s[1:] for s in seen.values()}) == 1, seen
    assert any(s[1] or s[2] for s in seen.values())
