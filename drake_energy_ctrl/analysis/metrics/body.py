"""The arm's body against the walls, judged from the logged joint positions on the model's own collision geometry.

The wall field acts on what the controller measures (link origins, or the
links' capsules); this module judges the run on a separate code path: a
``MultibodyPlant`` and ``SceneGraph`` parsed from the model file
(``model.add_iiwa``), with every wall added to SceneGraph as anchored
geometry, and Drake's signed distance queries between each link's collision
geometry (the model's cylinders) and each wall the link is subject to, at
every logged sample of ``q``.

Walls as SceneGraph geometry (the wall frame of ``constraints``):

- rectangle: a ``Box`` of the rectangle's size and thickness ``PLATE`` centred
  on it; the reported distance is the box's plus ``PLATE / 2``.  Over the
  rectangle's face this is exact; near its edges it exceeds the signed distance
  to the plate by less than ``PLATE / 2`` (0.05 mm), so only a graze of an edge
  shallower than that could read as clear;
- plane: a ``HalfSpace`` (the forbidden side is the solid);
- sphere, box, cylinder: ``Sphere``, ``Box``, ``Cylinder``;
- keep-in box: its six faces as ``HalfSpace`` solids, each the outside beyond
  one face (the box itself, without the rounded inner edges the controller's
  field uses, which keep the robot further in: the judge is the stricter).

Drake's ``QueryObject.ComputeSignedDistancePairClosestPoints`` supports
(documented in its pairs table for ``double``) a cylinder against a box,
sphere or cylinder, but not against a ``HalfSpace`` ("We don't currently
support queries between HalfSpace and any other shape (except for Sphere)").
For those pairs the distance is the closed form on the poses SceneGraph
reports: a convex shape G at centre c and a half-space with outward unit
normal n through p0 are at ``n . (c - p0) - h_G(n)``, where ``h_G(n)`` is
G's extent along -n from its centre: ``L/2 |n . a| + r sqrt(1 - (n . a)^2)``
for a cylinder of axis a, radius r and length L; ``L/2 |n . a| + r`` for a
capsule; ``r`` for a sphere; ``sum_i h_i |n . e_i|`` for a box.

Sampling.  Every logged sample is judged; nothing is subsampled (about
0.14 ms per sample for 7 links and 2 walls).  A simulated run logs every
control step (``logging.period: 0``), and its plant is discrete with that same
step, so the logged ``q`` is every configuration the simulation has: no
crossing can fall between two samples.  For a log of a real robot (or a coarser
logging period) the claim's detail states how far the body could have dipped
between two samples: at most half a period times the speed of its fastest
point, which is below ``sum_k |qdot_k| * REACH`` (every point of the arm and a
tool lies within ``REACH`` of every joint axis).
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from drake_energy_ctrl.analysis.metrics.core import Claim, LogProblem, _fmt_t, _guard, _time

if TYPE_CHECKING:  # annotations only
    from drake_energy_ctrl.wiring.run_model import RunModel

#: Thickness of the box that stands for a rectangle wall in SceneGraph, m.
PLATE = 1e-4
#: A bound on the distance of any point of the arm (1.27 m from base to flange) and a
#: tool to any joint axis, m: with the joint speeds it bounds every point's speed.
REACH = 1.5


@dataclass(frozen=True)
class _Pair:
    body: int  # row in the body axis
    wall: int  # column in the wall axis
    link_geometry: object  # GeometryId of the link's collision shape
    wall_geometry: object  # GeometryId of the wall's shape
    offset: float  # added to the signed distance (half the plate of a rectangle)
    half_space: tuple | None  # (n, p0) when the wall geometry is a HalfSpace: closed form


def _wall_geometries(shape):
    """[(drake Shape, RigidTransform X_WG, offset, half_space or None)] standing for one wall."""
    from pydrake.geometry import Box, Cylinder, HalfSpace, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    from drake_energy_ctrl.constraints import PlaneWall, RectangleWall, SphereWall
    from drake_energy_ctrl.constraints.box import BoxWall
    from drake_energy_ctrl.constraints.cylinder import CylinderWall
    from drake_energy_ctrl.constraints.keep_in_box import KeepInBoxWall

    def half_space(n, p0):
        n = np.asarray(n, dtype=float)
        return HalfSpace(), HalfSpace.MakePose(n, np.asarray(p0, dtype=float)), 0.0, (n, np.asarray(p0, float))

    def pose(shape_):
        return RigidTransform(RotationMatrix(np.asarray(shape_.R_WC)), np.asarray(shape_.p_WC))

    if isinstance(shape, PlaneWall):
        return [half_space(shape.normal, shape.p_WC)]
    if isinstance(shape, RectangleWall):
        h1, h2 = shape.half_extents
        return [(Box(2 * h1, 2 * h2, PLATE), pose(shape), 0.5 * PLATE, None)]
    if isinstance(shape, SphereWall):
        return [(Sphere(shape.radius), RigidTransform(np.asarray(shape.center)), 0.0, None)]
    if isinstance(shape, BoxWall):
        return [(Box(*shape.size), pose(shape), 0.0, None)]
    if isinstance(shape, CylinderWall):
        return [(Cylinder(shape.radius, shape.length), pose(shape), 0.0, None)]
    if isinstance(shape, KeepInBoxWall):
        out = []
        for i in range(3):
            e = shape.R_WC[:, i]
            for sign in (1.0, -1.0):
                face = shape.p_WC + sign * 0.5 * shape.size[i] * e
                out.append(half_space(-sign * e, face))  # solid beyond the face; normal into the box
        return out
    raise LogProblem(f"wall {shape.name!r}: no SceneGraph geometry for a {type(shape).__name__}")


@contextlib.contextmanager
def _quiet_drake():
    """Drake's warnings off for a moment (its log goes through Python's ``logging`` as "drake")."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _extent_along(shape, X_WG, n: np.ndarray) -> float:
    """How far the convex shape reaches from its centre along -n (its support in direction -n), m."""
    from pydrake.geometry import Box, Capsule, Cylinder, Sphere

    R = X_WG.rotation().matrix()
    if isinstance(shape, Cylinder):
        c = abs(float(n @ R[:, 2]))
        return 0.5 * shape.length() * c + shape.radius() * np.sqrt(max(0.0, 1.0 - c * c))
    if isinstance(shape, Capsule):
        return 0.5 * shape.length() * abs(float(n @ R[:, 2])) + shape.radius()
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Box):
        return float(np.sum(0.5 * np.array([shape.width(), shape.depth(), shape.height()]) * np.abs(n @ R)))
    raise LogProblem(f"no closed-form half-space distance for a {type(shape).__name__}")


class BodyDistance:
    """A plant of the model with the run's walls in SceneGraph; ``evaluate(q)`` gives (N, B, W) signed distances.

    Args:
        model: the run's ``RunModel`` (its walls and the links each acts on).
        add_robot: ``add_robot(plant)`` adds the robot to an unfinalized plant
            (default ``model.add_iiwa`` with the run's tool: the model file and
            ``model.add_tool``).  A tool welded to the flange with collision
            geometry is judged under its body's name, against the walls of
            ``iiwa_link_7``.

    ``body_names`` are the bodies with collision geometry, iiwa links 1-7 and
    then any other (a tool); a wall a body is not subject to gives NaN.
    """

    def __init__(self, model: RunModel, add_robot=None):
        with _quiet_drake():  # a HalfSpace's note that deformable contact ignores it
            self._build(model, add_robot)

    def _build(self, model, add_robot) -> None:
        from pydrake.geometry import GeometryInstance, ProximityProperties
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
        from pydrake.multibody.tree import BodyIndex
        from pydrake.systems.framework import DiagramBuilder

        from drake_energy_ctrl.robot.model import LINK_NAMES, add_iiwa

        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        tool = model.tool.config if getattr(model, "tool", None) is not None else None
        if add_robot is None:
            add_iiwa(plant, tool=tool)  # the model file, and the scenario's tool on the flange
        else:
            add_robot(plant)
        wall_ids = []
        for w, wall in enumerate(model.walls):
            ids = []
            for k, (shape, X_WG, offset, half) in enumerate(_wall_geometries(wall.shape)):
                # Straight into SceneGraph with a proximity role: anchored, no contact model.
                gid = scene_graph.RegisterAnchoredGeometry(
                    plant.get_source_id(), GeometryInstance(X_WG, shape, f"wall_{w}_{wall.name}_{k}")
                )
                scene_graph.AssignRole(plant.get_source_id(), gid, ProximityProperties())
                ids.append((gid, offset, half))
            wall_ids.append(ids)
        plant.Finalize()
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()
        self._plant = plant
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._query_port = scene_graph.get_query_output_port()
        self._sg_context = scene_graph.GetMyContextFromRoot(self._context)
        inspector = scene_graph.model_inspector()
        self._shapes = {}

        bodies = [plant.GetBodyByName(n) for n in LINK_NAMES]
        link_index = {b.index() for b in bodies}
        for i in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(i))
            if (
                body.index() not in link_index
                and body.name() != "iiwa_link_0"
                and body.index() != 0
                and plant.GetCollisionGeometriesForBody(body)
            ):
                bodies.append(body)
        self.body_names = tuple(b.name() for b in bodies)
        self.wall_names = tuple(w.name for w in model.walls)
        subject = []
        for b in bodies:
            link = b.name() if b.name() in LINK_NAMES else LINK_NAMES[-1]
            subject.append([link in wall.links for wall in model.walls])
        self.subject = np.array(subject, dtype=bool).reshape(len(bodies), len(model.walls))
        pairs = []
        for bi, body in enumerate(bodies):
            for gid in plant.GetCollisionGeometriesForBody(body):
                self._shapes[gid] = inspector.GetShape(gid)
                for w in range(len(model.walls)):
                    if self.subject[bi, w]:
                        pairs += [_Pair(bi, w, gid, wid, off, half) for wid, off, half in wall_ids[w]]
        self._pairs = tuple(pairs)

    def at(self, q) -> np.ndarray:
        """Signed distances (B, W) at one configuration, m (NaN where a body is not subject to a wall).

        A configuration that is not finite (a run that failed) gives NaN everywhere.
        """
        q = np.asarray(q, dtype=float)
        if not np.all(np.isfinite(q)):
            return np.full(self.subject.shape, np.nan)
        self._plant.SetPositions(self._plant_context, np.asarray(q, dtype=float))
        query = self._query_port.Eval(self._sg_context)
        out = np.full(self.subject.shape, np.inf)
        for p in self._pairs:
            if p.half_space is None:
                d = query.ComputeSignedDistancePairClosestPoints(p.link_geometry, p.wall_geometry).distance
            else:
                n, p0 = p.half_space
                X_WG = query.GetPoseInWorld(p.link_geometry)
                d = float(n @ (X_WG.translation() - p0)) - _extent_along(self._shapes[p.link_geometry], X_WG, n)
            out[p.body, p.wall] = min(out[p.body, p.wall], d + p.offset)
        out[~self.subject] = np.nan
        return out

    def evaluate(self, q) -> np.ndarray:
        """Signed distances (N, B, W) at N configurations (N, 7), m."""
        q = np.asarray(q, dtype=float)
        return np.stack([self.at(qi) for qi in q]) if len(q) else np.zeros((0,) + self.subject.shape)


def add_body_distance(log, model: RunModel | None = None) -> None:
    """Put ``body_distance`` (N, B, W) and ``body_names`` (B) into a run's log, from its ``q``."""
    model = log.model if model is None else model
    judge = BodyDistance(model)
    log["body_distance"] = judge.evaluate(log["q"])
    log["body_names"] = np.array(judge.body_names, dtype=str)


def _dip_between_samples(log: Mapping, t: np.ndarray) -> float | None:
    """How much closer than at either end any point could get between two samples, m (None without ``v``)."""
    if "v" not in log or len(t) < 2:
        return None
    speed = np.sum(np.abs(np.asarray(log["v"], dtype=float)), axis=1) * REACH
    fastest = np.maximum(speed[1:], speed[:-1])
    return float(np.max(0.5 * np.diff(t) * fastest))


def min_body_distance(
    log: Mapping,
    model: RunModel,
    *,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
    name: str = "min_body_distance",
) -> Claim:
    """No link's collision geometry ever crosses a wall it is subject to: min signed distance > 0 (m).

    Measured on the logged ``body_distance`` (from ``q`` on the model's own
    collision geometry, see the module docstring), or computed from ``q`` when
    the log has none; ``links`` and ``walls`` restrict the pairs.
    """
    head = dict(
        name=name,
        statement="No link's collision geometry ever crosses a wall it is subject to: the minimum signed "
        "distance between each link's shape and each wall, over all samples, is > 0.",
        bound=0.0,
        unit="m",
        relation=">",
    )

    def body():
        t = _time(log)
        if "body_distance" in log:
            d, names = np.asarray(log["body_distance"], dtype=float), [str(n) for n in log["body_names"]]
        else:
            if "q" not in log:
                raise LogProblem("the log has no 'q' to judge the body from")
            judge = BodyDistance(model)
            d, names = judge.evaluate(log["q"]), list(judge.body_names)
        wall_names = list(model.wall_names)
        for n in links or ():
            if n not in names:
                raise LogProblem(f"no body {n!r}; the bodies are {names}")
        for n in walls or ():
            if n not in wall_names:
                raise LogProblem(f"no wall {n!r}; the walls are {wall_names}")
        rows = [i for i, n in enumerate(names) if links is None or n in links]
        cols = [j for j, n in enumerate(wall_names) if walls is None or n in walls]
        sel = d[:, rows][:, :, cols]
        if sel.size == 0 or np.all(np.isnan(sel)):
            raise LogProblem("no (body, wall) pair to judge")
        subject = ~np.all(np.isnan(sel), axis=0)  # NaN marks the pairs no wall acts on
        if np.any(np.isnan(sel) & subject):
            bad = int(np.argmax(np.any(np.isnan(sel) & subject, axis=(1, 2))))
            raise LogProblem(f"body_distance is not finite from {_fmt_t(t[bad])} (the logged q is not)")
        flat = np.where(np.isnan(sel), np.inf, sel).reshape(len(t), -1)
        i, k = np.unravel_index(np.argmin(flat), flat.shape)
        value = float(flat[i, k])
        b, w = rows[k // len(cols)], cols[k % len(cols)]
        label = f"{names[b]}/{wall_names[w]}"
        passed = value > 0
        verdict = "stays clear" if passed else "CROSSES the wall"
        detail = f"closest: {label} at {_fmt_t(t[i])}, {1e3 * value:.2f} mm ({verdict})"
        dip = _dip_between_samples(log, t)
        if dip is not None:
            detail += f"; between two samples at most {1e3 * dip:.2f} mm closer"
        if not passed:
            crossing = sorted(
                {
                    f"{names[rows[kk // len(cols)]]}/{wall_names[cols[kk % len(cols)]]}"
                    for kk in np.flatnonzero((flat <= 0).any(axis=0))
                }
            )
            detail += f"; crossing pairs: {', '.join(crossing)}"
        return dict(value=value, passed=passed, detail=detail, data={"pair": label, "time": float(t[i])})

    return _guard(head, body)
