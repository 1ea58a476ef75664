"""Write tests/data/reference_runs.npz: short runs of the shipped scenarios, for the regression test.

``tests/test_reference_runs.py`` re-runs the same cases and requires every
stored signal to match to 1e-9, so that a change meant to keep behaviour (a
refactoring, a faster kernel) provably does.  Run this script only when a change
is *meant* to change what the controller does, and say so in the commit:

    .venv/bin/python scripts/make_reference_runs.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "data" / "reference_runs.npz"

#: (scenario file in diagrams/, controller as ``reproduce`` runs it)
CASES = (
    ("scenario1_multi_wall", "paper"),
    ("scenario1_multi_wall", "zone_damping"),
    ("scenario2_multi_link", "paper"),
    ("scenario3_joint_limits", "zone_damping"),
    ("scenario4_manual_guidance", "paper"),
    ("edge_wrap", "paper"),
)
DURATION = 2.0  # s of each run
EVERY = 20  # keep every 20th sample (20 ms)
SIGNALS = ("q", "v", "tau_commanded", "tau_walls", "tau_jla", "E_total", "lambda", "beta", "wall_distance", "sigma")


def reference_runs() -> dict[str, np.ndarray]:
    """The stored signals of every case, keyed ``<scenario>/<controller>/<signal>``."""
    from drake_energy_ctrl.reproduce import with_controller
    from drake_energy_ctrl.run import run_scenario
    from drake_energy_ctrl.scenario import load_scenario

    out = {}
    for name, controller in CASES:
        scenario = with_controller(load_scenario(ROOT / "diagrams" / f"{name}.yaml"), controller)
        log, _, _ = run_scenario(scenario, None, duration=DURATION, progress=False, plots=False)
        for key in SIGNALS:
            if key in log:  # a scenario without walls logs no wall_distance or sigma
                out[f"{name}/{controller}/{key}"] = np.asarray(log[key])[::EVERY]
    return out


if __name__ == "__main__":
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, **reference_runs())
    print(f"wrote {OUT} ({OUT.stat().st_size / 1024:.0f} KiB)")
