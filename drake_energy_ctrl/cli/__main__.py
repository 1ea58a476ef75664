"""``python -m drake_energy_ctrl.cli``: the ``drake-energy-ctrl`` command (``drake_energy_ctrl.cli.main``)."""

import sys

from drake_energy_ctrl.cli import main

if __name__ == "__main__":
    sys.exit(main())
