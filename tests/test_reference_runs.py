"""Short runs of the shipped scenarios reproduce the stored reference to 1e-9.

The references were written by ``scripts/make_reference_runs.py``, one per
friction model of the simulated joints: ``reference_runs.npz`` frictionless
(``!NoFriction``; the file of the station before it had friction, unchanged, so
``friction: none`` is exactly the frictionless station of before) and
``reference_runs_published.npz`` with the default published friction. A change
that is meant to keep behaviour must pass this unchanged, and one that is meant
to change it regenerates the files and says so.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from make_reference_runs import OUTS, reference_runs  # noqa: E402


@pytest.mark.parametrize("friction", sorted(OUTS))
def test_every_stored_signal_matches(friction):
    runs = reference_runs(friction)
    with np.load(OUTS[friction]) as stored:
        assert sorted(stored.files) == sorted(runs)
        for key in stored.files:
            assert stored[key].shape == runs[key].shape, key
            np.testing.assert_allclose(runs[key], stored[key], rtol=0, atol=1e-9, err_msg=key)
