"""
`make mutate` (tools/mutate.py) stays runnable: its lists match the tree, and a smoke run works.

The full run takes hours and is not part of the suite; the smoke run mutates
two mutants of loads.py and the kernel's aero drag (v·|v| written v·v), in a
scratch copy, and must find the kernel mutant killed by the fast tests.
"""

import importlib.util
import json
from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parents[2]
TOOL = REPO / 'tools' / 'mutate.py'


def load_tool():
    """Import tools/mutate.py by path (it is a script, not a package module)."""
    spec = importlib.util.spec_from_file_location('mutate_tool', TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_mutated_modules_their_tests_and_the_kernel_mutants_exist():
    """Every listed module and test exists; each kernel mutant's text is once in it."""
    tool = load_tool()
    for module, tests in tool.MODULES.items():
        assert (REPO / module).is_file(), module
        assert tests, module
        for test in tests:
            # A file, or a test id (file::name) whose function is in that file.
            file, _, name = test.partition('::')
            assert (REPO / file).is_file(), (module, test)
            assert not name or f'def {name}(' in (REPO / file).read_text(), (module, test)
    source = (REPO / tool.KERNEL).read_text()
    for name, old, new in tool.KERNEL_MUTANTS:
        assert source.count(old) == 1 and old != new, name


def sources(tool):
    """Return the bytes of every file the tool mutates, by path."""
    return {path: (REPO / path).read_bytes() for path in [*tool.MODULES, tool.KERNEL]}


def test_a_smoke_run_reports_its_kill_rate(tmp_path):
    """Two Python mutants ran, the kernel's v·v drag was killed, the checkout left untouched."""
    tool = load_tool()
    before = sources(tool)
    report = tmp_path / 'mutate.json'
    done = subprocess.run([sys.executable, str(TOOL), '--smoke', '--json', str(report)],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    loads, kernel = json.loads(report.read_text())
    assert loads['module'] == 'drivetrain_sim/core/loads.py'
    assert loads['killed'] + loads['survived'] + loads['incompetent'] == 2
    assert (kernel['killed'], kernel['survived']) == (1, 0)
    assert 'drivetrain_sim/core/_kernel.c: 1/1 killed (100.0 %)' in done.stdout
    assert sources(tool) == before
