"""
tools/mutate.py's hand-listed sign mutants stay runnable: each text is once in its file.

A mutant whose text a later edit changed would stop `--hand` at its start;
this finds it in the suite, before anyone runs the tool.
"""

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_each_hand_mutant_is_once_in_its_file_and_its_tests_exist():
    spec = importlib.util.spec_from_file_location('mutate_tool', REPO / 'tools' / 'mutate.py')
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert {'pendulum-kernel', 'hybrid-clutch'} <= set(tool.HAND_MUTANTS)
    for group, (tests, mutants) in tool.HAND_MUTANTS.items():
        assert tests and all((REPO / t.split('::')[0]).is_file() for t in tests), group
        assert mutants, group
        for name, file, old, new in mutants:
            assert (REPO / file).read_text().count(old) == 1 and old != new, (group, name)
