"""Origin distance vs body distance over time: what body contact changes (docs/user/walls.md, "Body contact vs link origins").

The paper's walls act on the link-frame origins; with ``wall_field: {contact:
body}`` they act on each link's collision geometry (its capsule,
``body_geometry.py``).  For a run of either kind this module recomputes, from the
logged joint positions, both distances of every (link, wall) pair the wall acts
on: the origin's (``Wall.distance_and_direction``) and the capsule's
(``Wall.capsule_distance``, the side state tracked sample by sample as in the
controller), and plots the smallest of each over the links, per wall.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_energy_ctrl.robot.model import LINK_NAMES


def origin_and_body_distances(log, model, every: int = 10):
    """(t, d_origin, d_body): times (T,) and the smallest distance over the acted links per wall, (T, W) each, m."""
    from drake_energy_ctrl.robot.kinematics import RobotKinematics
    from drake_energy_ctrl.robot.model import make_controller_plant
    from drake_energy_ctrl.robot.body_geometry import link_capsules

    q = np.asarray(log["q"])[::every]
    t = np.asarray(log["time"])[::every]
    caps = link_capsules()
    kin_sys = RobotKinematics(make_controller_plant(), LINK_NAMES, LINK_NAMES[-1])
    walls = [w.shape for w in model.walls]
    acts = [np.array([LINK_NAMES[c.link_index] in w.links for c in caps.capsules]) for w in model.walls]
    d_o = np.full((len(q), len(walls)), np.inf)
    d_b = np.full((len(q), len(walls)), np.inf)
    sides = [np.ones(len(caps)) for _ in walls]
    for i, qi in enumerate(q):
        kin = kin_sys.compute(qi, np.zeros(7))
        a, b = caps.in_world(kin.p_WL, kin.R_WL)
        for w, wall in enumerate(walls):
            on = acts[w]
            if not on.any():
                continue
            d_o[i, w] = wall.distance_and_direction(kin.p_WL[caps.link_index[on]])[0].min()
            out = (
                wall.capsule_distance(a, b, caps.radius, sides[w])
                if hasattr(wall, "half_extents")
                else wall.capsule_distance(a, b, caps.radius)
            )
            if len(out) == 4:
                sides[w] = out[3]
            d_b[i, w] = out[0][on].min()
    return t, d_o, d_b


def body_vs_origins_figure(runs: dict, path, title: str = "") -> Path:
    """One panel per run (``{label: (log, model)}``): origin and body distance to each wall over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, len(runs), figsize=(6.0 * len(runs), 4.0), sharey=True, squeeze=False)
    data = {label: origin_and_body_distances(log, model) for label, (log, model) in runs.items()}
    finite = [d[np.isfinite(d)] for _, _, d in data.values()]
    lowest = min([-80.0] + [1e3 * float(d.min()) - 10.0 for d in finite if d.size])
    for ax, (label, (_log, model)) in zip(axes[0], runs.items()):
        t, d_o, d_b = data[label]
        for w, wall in enumerate(model.walls):
            (line,) = ax.plot(t, 1e3 * d_o[:, w], "--", label=f"{wall.name}: nearest link origin")
            ax.plot(t, 1e3 * d_b[:, w], "-", color=line.get_color(), label=f"{wall.name}: nearest link body")
        ax.axhline(0.0, color="k", lw=0.8)
        x = model.walls[0].activation_distance if model.walls else 0.05
        ax.axhline(1e3 * x, color="0.6", lw=0.8, ls=":", label="activation distance")
        ax.set_title(label)
        ax.set_xlabel("time, s")
        ax.grid(alpha=0.3)
        ax.set_ylim(lowest, 250.0)
    axes[0][0].set_ylabel("distance to the wall, mm (< 0: through it)")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
