"""`python -m drivetrain_sim.cli`: the drivetrain-sim command."""

import sys

from .main import main

sys.exit(main())
