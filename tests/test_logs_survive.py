"""Logs that survive: a run stopped by Ctrl-C (SIGINT) or killed (SIGKILL) keeps what it logged.

Real ``drake-energy-ctrl simulate`` subprocesses on scenario 1.  The test
waits for the run's own streamed parts (``log.parts/``) to appear, a
condition on the files, not on the machine's speed, then sends the signal.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.wiring.logs import load_log

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "scenario1_multi_wall.yaml"
H = 0.001  # scenario 1's logging period, s


def _start(out: Path) -> subprocess.Popen:
    # SIGINT at its default disposition in the child even if this process was
    # started in the background (where the shell ignores it), so Python turns
    # it into KeyboardInterrupt as a terminal's Ctrl-C does.
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen(
        [sys.executable, "-m", "drake_energy_ctrl.cli", "simulate", str(SCENARIO), "--out", str(out),
         "--duration", "20", "--no-plots", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_parts(process, out: Path, parts: int, limit: float = 240.0) -> None:
    """Until the run has streamed ``parts`` parts (bounded, so a broken run cannot hang the suite)."""
    start = time.monotonic()
    while len(list((out / "log.parts").glob("[0-9]*.npz"))) < parts:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() - start < limit, "the run streamed no parts"
        time.sleep(0.1)


def _assert_contiguous_prefix(log, at_least: int) -> None:
    t = log["time"]
    assert len(t) >= at_least and len(t) < 20 / H, len(t)
    np.testing.assert_allclose(np.diff(t), H, atol=1e-9)  # no sample lost or repeated
    assert t[0] == 0.0
    for key in ("q", "v", "tau_commanded", "E_total", "wall_distance"):
        assert len(log[key]) == len(t) and np.all(np.isfinite(log[key])), key
    assert log["wall_distance"].shape[1:] == (7, 2)


@pytest.fixture
def process():
    children = []
    yield children
    for child in children:
        if child.poll() is None:
            child.kill()
        child.communicate(timeout=30)


def test_ctrl_c_writes_the_log_and_metrics_of_the_part_that_ran(tmp_path, process):
    out = tmp_path / "run"
    process.append(_start(out))
    _wait_for_parts(process[0], out, 5)
    process[0].send_signal(signal.SIGINT)
    _, err = process[0].communicate(timeout=120)
    assert process[0].returncode == 1, err
    assert "interrupted" in err and "Traceback" not in err, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["run"]["status"] == "interrupted"
    assert metrics["run"]["failure"].startswith("interrupted at t = ")
    log = load_log(out / "log.npz")
    _assert_contiguous_prefix(log, 5 * 100)
    assert metrics["run"]["samples"] == len(log["time"])
    assert not (out / "log.parts").exists()  # merged into log.npz


def test_sigkill_leaves_parts_that_load_log_merges(tmp_path, process):
    out = tmp_path / "run"
    process.append(_start(out))
    _wait_for_parts(process[0], out, 4)
    process[0].send_signal(signal.SIGKILL)
    process[0].communicate(timeout=60)
    assert process[0].returncode == -signal.SIGKILL
    assert not (out / "log.npz").exists()
    parts = sorted((out / "log.parts").glob("[0-9]*.npz"))
    assert len(parts) >= 4 and not list((out / "log.parts").glob("*.tmp"))  # a part is whole or absent
    log = load_log(out)  # the folder: no log.npz, so the parts are merged
    _assert_contiguous_prefix(log, 4 * 100)
    assert log.model is not None and log.model.wall_names == ("C1", "C2")
    with np.load(parts[0]) as first:
        np.testing.assert_array_equal(log["q"][:len(first["time"])], first["log_q"])
