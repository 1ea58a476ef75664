"""What the controller does, drawn in Meshcat while it runs: points coloured by sigma, the target, a trail.

``CellView`` is a Drake ``LeafSystem`` that publishes periodically (and once at
initialisation) from the controller's outputs:

- ``points/<point>``: each constrained point of the wall field as a small
  sphere at its place, coloured by its largest sigma (eq. 19) over the walls
  that act on it: grey outside every activation zone, then yellow, orange and
  red as ``log(1 + sigma) / log(1 + sigma(d_min))`` passes 0, 1/3 and 2/3
  (``SIGMA_LEVELS``), so red means the point is within a few millimetres of a wall.
  A point name with a ``/`` (an extra point, ``iiwa_link_7/p1``) is drawn at
  ``points/iiwa_link_7_p1``.
- ``desired``: the desired pose X_WD as a triad (x red, y green, z blue).
- ``trail/<k>``: the end effector's last ``TRAIL_LENGTH`` positions, one
  every ``TRAIL_PERIOD`` s.
- ``values/...``: the live values of ``viz.values`` (lambda, beta, E_total,
  the closest wall distance, the fault flag).

Everything is sent as transforms and visibilities, with the simulation time,
so a Meshcat recording (``StartRecording``) carries it into ``replay.html``.
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.geometry import Cylinder, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.viz.values import Gauges, closest_distance

POINT_RADIUS = 0.025  # m
#: Sphere colours by sigma level: outside every zone, then three levels of log(1 + sigma) / log(1 + sigma(d_min)).
SIGMA_COLOURS = (
    Rgba(0.6, 0.6, 0.6, 1.0),
    Rgba(1.0, 0.9, 0.1, 1.0),
    Rgba(1.0, 0.55, 0.0, 1.0),
    Rgba(0.9, 0.05, 0.05, 1.0),
)
SIGMA_LEVELS = (1.0 / 3.0, 2.0 / 3.0)
TRAIL_LENGTH, TRAIL_PERIOD = 30, 0.1  # positions, s: a 3 s trail
TRIAD_LENGTH, TRIAD_RADIUS = 0.12, 0.005  # m
PUBLISH_PERIOD = 1.0 / 25.0  # s


def point_path(name: str) -> str:
    return "points/" + name.replace("/", "_")


def sigma_level(sigma: np.ndarray, sigma_max: np.ndarray) -> np.ndarray:
    """Colour level 0..3 of each point from its sigma (P,) and sigma at d_min (P,) (see the module docstring)."""
    sigma = np.nan_to_num(np.asarray(sigma, dtype=float), nan=np.inf)
    active = sigma > 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.log1p(np.maximum(sigma, 0.0)) / np.log1p(np.maximum(sigma_max, 1e-12))
    level = 1 + np.searchsorted(np.asarray(SIGMA_LEVELS), np.minimum(frac, 1.0), side="right")
    return np.where(active, level, 0).astype(int)


def sigma_at_d_min(model) -> np.ndarray:
    """sigma(d_min) of eq. (19) for each point: its largest over the walls acting on it (P,)."""
    params = model.controller
    gamma = float(params.gamma) if params is not None else 2.0
    x = model.activation_distances()
    per_wall = (1.0 / gamma) * np.maximum(1.0 / model.d_min - 1.0 / x, 0.0) ** gamma if len(x) else np.zeros(0)
    if per_wall.size == 0:
        return np.ones(len(model.point_names))
    return np.max(np.where(model.acts_on, per_wall[None, :], 0.0), axis=1)


def draw_triad(meshcat, path: str, length: float = TRIAD_LENGTH, radius: float = TRIAD_RADIUS) -> None:
    """Three cylinders along the x (red), y (green) and z (blue) axes of the frame at ``path``."""
    axes = (
        ("x", RotationMatrix.MakeYRotation(np.pi / 2), [length / 2, 0, 0], Rgba(0.9, 0.1, 0.1, 1)),
        ("y", RotationMatrix.MakeXRotation(-np.pi / 2), [0, length / 2, 0], Rgba(0.1, 0.8, 0.1, 1)),
        ("z", RotationMatrix(), [0, 0, length / 2], Rgba(0.1, 0.2, 0.9, 1)),
    )
    for name, R, p, rgba in axes:
        meshcat.SetObject(f"{path}/{name}", Cylinder(radius, length), rgba)
        meshcat.SetTransform(f"{path}/{name}", RigidTransform(R, p))


class CellView(LeafSystem):
    """Publishes the points, the desired pose, the trail and the live values to Meshcat.

    .. pydrake_system::

        name: CellView
        input_ports:
        - point_positions
        - sigma
        - wall_distance
        - ee_position
        - lambda
        - beta
        - E_total
        - fault
        - X_WD (optional)

    The vector inputs are the controller's outputs of the same names (P points,
    W walls of ``model``); ``X_WD`` the desired pose (unconnected: the triad is hidden).

    Args:
        meshcat: the Meshcat to draw in.
        model: the run's ``RunModel`` (point and wall names, which wall acts on which point).
        publish_period: s.
    """

    def __init__(self, meshcat, model, publish_period: float = PUBLISH_PERIOD):
        super().__init__()
        self._meshcat, self._model = meshcat, model
        P, W = len(model.point_names), len(model.walls)
        self._P, self._W = P, W
        self._paths = [point_path(n) for n in model.point_names]
        self._sigma_max = sigma_at_d_min(model)
        self._acts_on = np.asarray(model.acts_on, dtype=bool)
        self._gauges = Gauges(meshcat, model)
        self._ports = {
            "point_positions": self.DeclareVectorInputPort("point_positions", 3 * P),
            "sigma": self.DeclareVectorInputPort("sigma", P * W),
            "wall_distance": self.DeclareVectorInputPort("wall_distance", P * W),
            "ee_position": self.DeclareVectorInputPort("ee_position", 3),
            "lambda": self.DeclareVectorInputPort("lambda", 1),
            "beta": self.DeclareVectorInputPort("beta", 1),
            "E_total": self.DeclareVectorInputPort("E_total", 1),
            "fault": self.DeclareVectorInputPort("fault", 1),
        }
        self._X_WD = self.DeclareAbstractInputPort("X_WD", AbstractValue.Make(RigidTransform()))
        self._level = None  # last colour level per point: visibilities are sent only when one changes
        self._trail_next, self._trail_k = 0.0, 0
        self.DeclareInitializationPublishEvent(self._initialize)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)

    @property
    def gauges(self) -> Gauges:
        return self._gauges

    def _initialize(self, context):
        m = self._meshcat
        for path in self._paths:
            for k, rgba in enumerate(SIGMA_COLOURS):
                m.SetObject(f"{path}/level{k}", Sphere(POINT_RADIUS), rgba)
        draw_triad(m, "desired")
        m.SetProperty("desired", "visible", self._X_WD.HasValue(context))  # manual guidance: no target to show
        for k in range(TRAIL_LENGTH):
            m.SetObject(f"trail/{k}", Sphere(0.01), Rgba(0.1, 0.4, 1.0, 0.9))
            m.SetProperty(f"trail/{k}", "visible", False)
        self._gauges.draw()
        self._level = None
        self._trail_next, self._trail_k = 0.0, 0
        self._publish(context)

    def _publish(self, context):
        m, t = self._meshcat, context.get_time()
        ev = {k: p.Eval(context) for k, p in self._ports.items()}
        p_WP = np.asarray(ev["point_positions"]).reshape(self._P, 3)
        sigma = np.asarray(ev["sigma"]).reshape(self._P, self._W)
        level = sigma_level(sigma.max(axis=1) if self._W else np.zeros(self._P), self._sigma_max)
        for i, path in enumerate(self._paths):
            if np.all(np.isfinite(p_WP[i])):
                m.SetTransform(path, RigidTransform(p_WP[i]), t)
            if self._level is None or level[i] != self._level[i]:
                for k in range(len(SIGMA_COLOURS)):
                    m.SetProperty(f"{path}/level{k}", "visible", bool(k == level[i]), t)
        self._level = level
        if self._X_WD.HasValue(context):
            m.SetTransform("desired", self._X_WD.Eval(context), t)
        ee = np.asarray(ev["ee_position"])
        if t >= self._trail_next and np.all(np.isfinite(ee)):
            path = f"trail/{self._trail_k % TRAIL_LENGTH}"
            m.SetTransform(path, RigidTransform(ee), t)
            if self._trail_k < TRAIL_LENGTH:
                m.SetProperty(path, "visible", True, t)
            self._trail_k += 1
            self._trail_next = t + TRAIL_PERIOD
        d = closest_distance(np.asarray(ev["wall_distance"]).reshape(self._P, self._W), self._acts_on)
        self._gauges.show(
            {
                "lambda": ev["lambda"][0],
                "beta": ev["beta"][0],
                "E_total": ev["E_total"][0],
                "closest_wall": d,
                "fault": ev["fault"][0],
            },
            t,
        )
