"""Short runs of the shipped scenarios reproduce the stored reference to 1e-9.

The reference (``tests/data/reference_runs.npz``) was written by
``scripts/make_reference_runs.py``; a change that is meant to keep behaviour
must pass this unchanged, and one that is meant to change it regenerates the
file and says so.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from make_reference_runs import OUT, reference_runs  # noqa: E402


@pytest.fixture(scope="module")
def runs():
    return reference_runs()


def test_every_stored_signal_matches(runs):
    with np.load(OUT) as stored:
        assert sorted(stored.files) == sorted(runs)
        for key in stored.files:
            assert stored[key].shape == runs[key].shape, key
            np.testing.assert_allclose(runs[key], stored[key], rtol=0, atol=1e-9, err_msg=key)
