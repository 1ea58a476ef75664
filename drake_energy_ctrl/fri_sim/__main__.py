"""``python -m drake_energy_ctrl.fri_sim``: the fri-sim command line."""

import sys

from drake_energy_ctrl.fri_sim.cli import main

sys.exit(main())
