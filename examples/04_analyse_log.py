"""Analyse a run's log with numpy and plot it with matplotlib.

    python examples/04_analyse_log.py out/scenario1/log.npz      # a log written by simulate
    python examples/04_analyse_log.py --duration 2.0             # no log given: simulate 2 s of scenario 1 first

``load_log`` gives the arrays (first axis: samples) and the run's model (the
walls, links and limits the run used), so the log needs nothing else.  This
prints, per wall, the closest approach of any link and when, the time spent
inside the activation zone, the peak of E_total against E_max and the smallest
lambda, and draws the distances and the energy into ``analysis.png``.
"""

import argparse
from importlib.resources import files
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from drake_energy_ctrl.wiring.logs import load_log

SCENARIO_1 = files("drake_energy_ctrl.scenarios") / "scenario1_multi_wall.yaml"


def simulate(duration: float, out: Path) -> Path:
    from drake_energy_ctrl.config import load_scenario
    from drake_energy_ctrl.studies.run import run_scenario

    run_scenario(load_scenario(SCENARIO_1), out, duration=duration, progress=False, plots=False)
    return out / "log.npz"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", nargs="?", help="log.npz (or a run folder); default: simulate first")
    parser.add_argument("--duration", type=float, default=2.0, help="seconds to simulate when no log is given")
    parser.add_argument("--out", default="out/example_04", help="folder for the plot (and the simulated run)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    path = Path(args.log) if args.log else simulate(args.duration, out)

    log = load_log(path)
    model = log.model
    t = np.asarray(log["time"])
    d = np.asarray(log["wall_distance"])          # N x rows x walls, m (NaN where a wall does not act)
    rows = list(log["link_names"])
    walls = [w.name for w in model.walls]
    print(f"{path}: {t[-1]:.3f} s, {len(t)} samples, rows {rows}, walls {walls}")
    for w, wall in enumerate(model.walls):
        dw = d[:, :, w]
        i, r = np.unravel_index(np.nanargmin(dw), dw.shape)
        inside = np.nanmin(dw, axis=1) < wall.activation_distance
        dt = float(np.sum(np.diff(t)[inside[:-1]]))
        print(f"  {wall.name}: closest {1e3 * dw[i, r]:.2f} mm ({rows[r]} at {t[i]:.3f} s), "
              f"{dt:.3f} s inside its {1e3 * wall.activation_distance:.0f} mm zone")
    e_total, lam = np.asarray(log["E_total"]), np.asarray(log["lambda"])
    e_max = model.E_max
    print(f"  E_total peak {e_total.max():.3f} J = {e_total.max() / e_max:.3f} E_max; smallest lambda {lam.min():.3f}")

    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for w, name in enumerate(walls):
        top.plot(t, 1e3 * np.nanmin(d[:, :, w], axis=1), label=f"{name}: closest row")
    top.set_ylabel("distance to wall (mm)")
    top.legend()
    bottom.plot(t, e_total, label="E_total")
    bottom.axhline(e_max, color="k", lw=0.8, ls="--", label="E_max")
    bottom.plot(t, lam * e_max, label="lambda x E_max")
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("J")
    bottom.legend()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "analysis.png", dpi=100)
    print(f"wrote {out / 'analysis.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
