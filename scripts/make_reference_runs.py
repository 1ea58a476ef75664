"""Write tests/data/reference_runs*.npz: short runs of the shipped scenarios, for the regression test.

``tests/test_reference_runs.py`` re-runs the same cases and requires every
stored signal to match to 1e-9, so that a change meant to keep behaviour (a
refactoring, a faster kernel) provably does.  Run this script only when a change
is *meant* to change what the controller does, and say so in the commit:

    .venv/bin/python scripts/make_reference_runs.py [none] [published]

One file per friction model of the simulated joints (``robot: !Sim {friction}``):

- ``reference_runs.npz``: ``!NoFriction``, the frictionless plant. It is the
  file written before the station had friction, kept unchanged when friction
  was added: that the test still passes on it shows that ``friction: none``
  runs exactly as the station did before.
- ``reference_runs_published.npz``: ``!PublishedFriction`` (the default).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: The reference file of each friction model (``stations.friction``): model kind -> path.
OUTS = {
    "none": ROOT / "tests" / "data" / "reference_runs.npz",
    "published": ROOT / "tests" / "data" / "reference_runs_published.npz",
}

#: (scenario file in diagrams/, controller as ``reproduce`` runs it, or ``shipped``: the file unchanged)
CASES = (
    ("scenario1_multi_wall", "paper"),
    ("scenario1_multi_wall", "zone_damping"),
    ("scenario2_multi_link", "paper"),
    ("scenario3_joint_limits", "zone_damping"),
    ("scenario4_manual_guidance", "paper"),
    ("edge_wrap", "paper"),
    # The shipped files as shipped: body contact, their zone damping, scenario 5's tool.
    ("scenario1_multi_wall", "shipped"),
    ("scenario2_multi_link", "shipped"),
    ("scenario4_manual_guidance", "shipped"),
    ("scenario5_tool", "shipped"),
)
DURATION = 2.0  # s of each run
EVERY = 20  # keep every 20th sample (20 ms)
SIGNALS = ("q", "v", "tau_commanded", "tau_walls", "tau_jla", "E_total", "lambda", "beta", "wall_distance", "sigma")


def reference_runs(friction: str) -> dict[str, np.ndarray]:
    """The stored signals of every case with the named friction model, keyed ``<scenario>/<controller>/<signal>``."""
    from drake_energy_ctrl.config.robot import FRICTIONS
    from drake_energy_ctrl.studies.reproduce import with_controller
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import load_scenario

    (model,) = [f for f in FRICTIONS if f.kind == friction]
    out = {}
    for name, controller in CASES:
        scenario = load_scenario(ROOT / "diagrams" / f"{name}.yaml")
        if controller != "shipped":
            scenario = with_controller(scenario, controller)
        scenario.robot.friction = model()
        log, _, _ = run_scenario(scenario, None, duration=DURATION, progress=False, plots=False)
        for key in SIGNALS:
            if key in log:  # a scenario without walls logs no wall_distance or sigma
                out[f"{name}/{controller}/{key}"] = np.asarray(log[key])[::EVERY]
    return out


if __name__ == "__main__":
    import sys

    # Arguments: the friction models to write (default: all), e.g. ``published``.
    chosen = sys.argv[1:] or list(OUTS)
    for friction in chosen:
        if friction not in OUTS:
            sys.exit(f"unknown friction model {friction!r}; known: {', '.join(OUTS)}")
    for friction in chosen:
        out = OUTS[friction]
        out.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out, **reference_runs(friction))
        print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB)")
