"""Live values in Meshcat: lambda, beta, E_total, the closest wall distance and the fault flag as gauges.

Each value is a gauge under ``values/<name>``: a labelled rail (the label, a
small textured plate, names the value and the rail's range) and a marker that
slides along it; the fault flag is a lamp, red while the controller reports a
non-finite term.  Markers move by transforms and the lamp by visibility, sent
with the simulation time, so a Meshcat recording carries the values into
``replay.html`` (whose overlay, ``viz.replay``, also prints them as numbers).

========================  ==========================  =========================================
gauge                     rail                        source
========================  ==========================  =========================================
``lambda``                0 .. 1                      energy scale, eq. (12)
``beta``                  1 .. ``BETA_FULL_SCALE``    damping scale, eq. (15) (beyond: at the end)
``E_total``               0 .. E_max, J               T + lambda U, eq. (11)
``closest_wall``          0 .. 2 x, m                 smallest d over the (point, wall) pairs that act
``fault``                 lamp                        ``TorqueSum``'s fault output
========================  ==========================  =========================================
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pydrake.geometry import Box, Mesh, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

BETA_FULL_SCALE = 5.0
#: Where the panel stands (W): its rails run along its y axis, one below the other, its labels face its +x,
#: turned towards the camera of ``viz.scene.CAMERA`` and put beside the robot, clear of the walls of the scenarios.
PANEL_POSE = RigidTransform(RotationMatrix.MakeZRotation(-np.pi / 2), [-0.75, -0.1, 0.8])
RAIL_LENGTH, ROW_SPACING, LABEL_WIDTH, LABEL_HEIGHT = 0.6, 0.11, 0.42, 0.085


@dataclass(frozen=True)
class Gauge:
    name: str
    label: str
    low: float
    high: float
    rgba: Rgba


def gauges_for(model) -> tuple[Gauge, ...]:
    """The gauges of a run: ranges from its E_max and activation distances."""
    x = float(np.max(model.activation_distances())) if model.walls else 0.05
    return (
        Gauge("lambda", "lambda  0 .. 1", 0.0, 1.0, Rgba(0.2, 0.5, 1.0, 1)),
        Gauge("beta", f"beta  1 .. {BETA_FULL_SCALE:g}", 1.0, BETA_FULL_SCALE, Rgba(0.6, 0.3, 0.9, 1)),
        Gauge("E_total", f"E_total  0 .. {model.E_max:g} J", 0.0, float(model.E_max), Rgba(0.1, 0.7, 0.3, 1)),
        Gauge("closest_wall", f"wall  0 .. {1000 * 2 * x:g} mm", 0.0, 2.0 * x, Rgba(1.0, 0.5, 0.0, 1)),
        Gauge("fault", "fault", 0.0, 1.0, Rgba(0.9, 0.05, 0.05, 1)),
    )


def closest_distance(distance: np.ndarray, acts_on: np.ndarray) -> float:
    """Smallest signed distance (m) over the (point, wall) pairs on which the wall acts; NaN without any."""
    d = np.where(np.asarray(acts_on, dtype=bool), np.asarray(distance, dtype=float), np.inf)
    v = float(np.min(d)) if d.size else np.inf
    return v if np.isfinite(v) else float("nan")


def _label_mesh(text: str, folder: Path, stem: str) -> Path:
    """A textured plate facing +x with ``text`` on it (OBJ + MTL + PNG in ``folder``); returns the OBJ path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    png, mtl, obj = folder / f"{stem}.png", folder / f"{stem}.mtl", folder / f"{stem}.obj"
    fig = plt.figure(figsize=(LABEL_WIDTH * 10, LABEL_HEIGHT * 10), dpi=64)
    fig.patch.set_facecolor("white")
    fig.text(0.03, 0.5, text, fontsize=22, va="center", ha="left", weight="bold", color="#202020")
    fig.savefig(png, facecolor="white")
    plt.close(fig)
    mtl.write_text(f"newmtl label\nKa 1 1 1\nKd 1 1 1\nmap_Kd {png.name}\n")
    w, h = LABEL_WIDTH / 2, LABEL_HEIGHT / 2
    obj.write_text(
        f"mtllib {mtl.name}\n"
        f"v 0 {-w} {-h}\nv 0 {w} {-h}\nv 0 {w} {h}\nv 0 {-w} {h}\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 1 0 0\n"
        "usemtl label\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"
    )
    return obj


class Gauges:
    """The value panel of one run (see the module docstring)."""

    def __init__(self, meshcat, model):
        self._meshcat = meshcat
        self.gauges = gauges_for(model)
        self._lamp_on = None
        self._folder = None  # label files, kept while the panel lives (Meshcat reads them when drawn)

    def _at(self, k: int, y: float = 0.0) -> RigidTransform:
        """The pose in W of the point ``y`` along row ``k`` of the panel."""
        return PANEL_POSE @ RigidTransform([0.0, y, -k * ROW_SPACING])

    def draw(self) -> None:
        m = self._meshcat
        self._folder = tempfile.TemporaryDirectory(prefix="drake_energy_ctrl_labels_")
        folder = Path(self._folder.name)
        for k, g in enumerate(self.gauges):
            path = f"values/{g.name}"
            label = _label_mesh(g.label, folder, g.name)
            m.SetObject(f"{path}/label", Mesh(str(label)), Rgba(1, 1, 1, 1))
            m.SetTransform(f"{path}/label", self._at(k, -(RAIL_LENGTH + LABEL_WIDTH) / 2 - 0.02))
            if g.name == "fault":
                m.SetObject(f"{path}/off", Sphere(0.02), Rgba(0.3, 0.3, 0.3, 1))
                m.SetObject(f"{path}/on", Sphere(0.025), g.rgba)
                for part in ("off", "on"):
                    m.SetTransform(f"{path}/{part}", self._at(k, -RAIL_LENGTH / 2 + 0.03))
                m.SetProperty(f"{path}/on", "visible", False)
                continue
            m.SetObject(f"{path}/rail", Box(0.01, RAIL_LENGTH, 0.01), Rgba(0.35, 0.35, 0.35, 1))
            m.SetTransform(f"{path}/rail", self._at(k))
            m.SetObject(f"{path}/marker", Box(0.03, 0.02, 0.05), g.rgba)
        self._lamp_on = None

    def marker_pose(self, gauge: Gauge, k: int, value: float) -> RigidTransform:
        """Where a value puts its marker (W): along the rail, held at the ends, at the start for NaN."""
        frac = (value - gauge.low) / (gauge.high - gauge.low) if np.isfinite(value) else 0.0
        frac = min(1.0, max(0.0, frac))
        return self._at(k, (frac - 0.5) * RAIL_LENGTH)

    def show(self, values: dict, t: float) -> None:
        """Move the markers to ``values`` (by gauge name) at simulation time ``t``."""
        m = self._meshcat
        for k, g in enumerate(self.gauges):
            v = float(values.get(g.name, np.nan))
            if g.name == "fault":
                on = bool(v > 0.5)
                if on != self._lamp_on:
                    m.SetProperty(f"values/{g.name}/on", "visible", on, t)
                    m.SetProperty(f"values/{g.name}/off", "visible", not on, t)
                    self._lamp_on = on
                continue
            m.SetTransform(f"values/{g.name}/marker", self.marker_pose(g, k, v), t)
