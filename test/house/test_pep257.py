"""PEP 257 docstring checks as ament_lint runs them (ROS 2 ament_python template style)."""

from pathlib import Path

from ament_pep257.main import main
import pytest

# Same paths as test_flake8.py: our sources only, relative to the repository root.
REPO_ROOT = Path(__file__).resolve().parents[2]
LINT_PATHS = ['drivetrain_sim', 'test', 'examples', 'launch', 'setup.py']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    monkeypatch.chdir(REPO_ROOT)
    rc = main(argv=LINT_PATHS)
    assert rc == 0, 'Found code style errors / warnings'
