"""flake8 as ament_lint runs it, in the style of the ROS 2 ament_python template."""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

# Lint our sources only, never .venv/, build/, install/, log/ or other trees
# that happen to sit in the checkout. Paths are relative to the repository root.
REPO_ROOT = Path(__file__).resolve().parents[2]
LINT_PATHS = ['drivetrain_sim', 'test', 'examples', 'launch', 'setup.py']


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(REPO_ROOT)
    rc, errors = main_with_errors(argv=LINT_PATHS)
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
