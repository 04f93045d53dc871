"""flake8 as ament_lint runs it, in the style of the ROS 2 ament_python template."""

from pathlib import Path
import subprocess
import sys

import pytest

# Lint our sources only, never .venv/, build/, install/, log/ or other trees
# that happen to sit in the checkout. Paths are relative to the repository root.
REPO_ROOT = Path(__file__).resolve().parents[2]
LINT_PATHS = ['drivetrain_sim', 'test', 'examples', 'launch', 'setup.py']
# ament_flake8 checks files in a forked process pool; forked from a pytest process that
# has loaded DDS, arrow and rerun (their threads), a worker was seen to crash and the
# pool to wait for it forever. A fresh interpreter has nothing to fork but flake8.
_RUN = 'import sys; from ament_flake8.main import main; sys.exit(main(argv=sys.argv[1:]))'


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    done = subprocess.run([sys.executable, '-c', _RUN, *LINT_PATHS], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, 'flake8 found code style errors / warnings:\n' + done.stdout
