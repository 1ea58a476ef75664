"""The walls of a run drawn in Meshcat, each by its shape type, with its activation band.

``draw_walls(meshcat, model)`` puts every wall of a ``RunModel`` at
``walls/<name>`` and its activation band (the zone ``d < x`` in which the
field of eqs. 16-22 acts) at ``bands/<name>``:

==============  ====================================  =====================================
shape           wall                                  band (translucent)
==============  ====================================  =====================================
rectangle       thin plate over its four corners      slab of thickness x on the allowed side
plane           large translucent square              slab of thickness x, same square
sphere          the sphere                            sphere of radius r + x
box             the box                               box grown by x on every side
cylinder        the cylinder                          cylinder grown by x in radius and length
keep-in box     translucent box (the allowed volume)  box shrunk by x: the field acts outside it
other           points on its surface (see below)     points at distance x on the allowed side
==============  ====================================  =====================================

A shape is drawn by its class name (``DRAWERS``), reading only the attributes
its constructor documents (``p_WC``, ``R_WC``, ``half_extents``, ``radius``,
``half_length`` or ``length``), so a new shape module needs no import here.  A shape
without a drawer, or whose drawer misses an attribute, is drawn as a cloud of
points on its surface: random points of the workspace projected with the
shape's own ``nearest_point`` (every ``constraints.Wall`` answers it), with a
warning naming the shape; its band is the same points moved by ``x`` along the
shape's repelling direction ``u``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from pydrake.geometry import Box, Cylinder, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.perception import BaseField, Fields, PointCloud

_log = logging.getLogger(__name__)

WALL_RGBA = Rgba(0.45, 0.55, 0.75, 0.5)
PLANE_RGBA = Rgba(0.55, 0.6, 0.7, 0.3)
BAND_RGBA = Rgba(1.0, 0.65, 0.1, 0.18)
KEEP_IN_RGBA = Rgba(0.55, 0.6, 0.7, 0.12)
PLATE_THICKNESS = 0.006  # m, a rectangle's plate
PLANE_SIZE = 3.0  # m, the side of an unbounded plane's square
#: The fallback's sampling box (m, W): the iiwa 7's reach around its base, and the number of samples.
WORKSPACE_LOW, WORKSPACE_HIGH, FALLBACK_SAMPLES = np.array([-1.0, -1.0, -0.2]), np.array([1.0, 1.0, 1.6]), 4000


@dataclass(frozen=True)
class Drawn:
    """What was drawn for one wall: the paths and how (``"plate"``, ..., ``"points"`` for the fallback)."""

    wall: str
    band: str
    how: str


def wall_path(name: str) -> str:
    return f"walls/{name}"


def band_path(name: str) -> str:
    return f"bands/{name}"


def _pose(shape) -> RigidTransform:
    return RigidTransform(RotationMatrix(np.asarray(shape.R_WC, dtype=float)), np.asarray(shape.p_WC, dtype=float))


def _draw_rectangle(meshcat, info) -> str:
    shape, x = info.shape, info.activation_distance
    h = np.asarray(shape.half_extents, dtype=float)
    n = np.asarray(shape.R_WC, dtype=float)[:, 2]
    bounded = bool(np.all(np.isfinite(h)))
    size = 2.0 * h if bounded else np.array([PLANE_SIZE, PLANE_SIZE])
    X_WC = _pose(shape)
    meshcat.SetObject(
        wall_path(info.name), Box(size[0], size[1], PLATE_THICKNESS), WALL_RGBA if bounded else PLANE_RGBA
    )
    meshcat.SetTransform(wall_path(info.name), X_WC)
    # The band: the slab 0 < d < x in front of the allowed face.
    meshcat.SetObject(band_path(info.name), Box(size[0], size[1], x), BAND_RGBA)
    meshcat.SetTransform(band_path(info.name), RigidTransform(X_WC.rotation(), X_WC.translation() + 0.5 * x * n))
    return "plate" if bounded else "plane"


def _draw_sphere(meshcat, info) -> str:
    shape, x = info.shape, info.activation_distance
    X = RigidTransform(np.asarray(shape.center, dtype=float))
    meshcat.SetObject(wall_path(info.name), Sphere(float(shape.radius)), WALL_RGBA)
    meshcat.SetTransform(wall_path(info.name), X)
    meshcat.SetObject(band_path(info.name), Sphere(float(shape.radius) + x), BAND_RGBA)
    meshcat.SetTransform(band_path(info.name), X)
    return "sphere"


def _draw_box(meshcat, info, *, keep_in: bool = False) -> str:
    shape, x = info.shape, info.activation_distance
    h = np.asarray(shape.half_extents, dtype=float).reshape(3)
    X_WC = _pose(shape)
    meshcat.SetObject(wall_path(info.name), Box(*(2.0 * h)), KEEP_IN_RGBA if keep_in else WALL_RGBA)
    meshcat.SetTransform(wall_path(info.name), X_WC)
    band = 2.0 * (h - x) if keep_in else 2.0 * (h + x)
    meshcat.SetObject(band_path(info.name), Box(*np.maximum(band, 1e-3)), BAND_RGBA)
    meshcat.SetTransform(band_path(info.name), X_WC)
    return "keep_in_box" if keep_in else "box"


def _draw_cylinder(meshcat, info) -> str:
    shape, x = info.shape, info.activation_distance
    r = float(shape.radius)
    length = float(shape.length) if hasattr(shape, "length") else 2.0 * float(shape.half_length)
    X_WC = _pose(shape)  # the cylinder's axis is the frame's z axis, as Drake's Cylinder
    meshcat.SetObject(wall_path(info.name), Cylinder(r, length), WALL_RGBA)
    meshcat.SetTransform(wall_path(info.name), X_WC)
    meshcat.SetObject(band_path(info.name), Cylinder(r + x, length + 2.0 * x), BAND_RGBA)
    meshcat.SetTransform(band_path(info.name), X_WC)
    return "cylinder"


#: Wall class name -> drawer(meshcat, WallInfo) -> how it was drawn.
DRAWERS = {
    "RectangleWall": _draw_rectangle,
    "PlaneWall": _draw_rectangle,
    "SphereWall": _draw_sphere,
    "BoxWall": _draw_box,
    "CylinderWall": _draw_cylinder,
    "KeepInBoxWall": lambda meshcat, info: _draw_box(meshcat, info, keep_in=True),
}


def surface_samples(shape, activation_distance: float, *, samples: int = FALLBACK_SAMPLES, seed: int = 0):
    """Points on a wall's surface and on its band's outer surface, from the shape's own queries.

    Random points of the workspace box are projected with ``nearest_point``;
    those that were on the allowed side (d > 0), moved by ``x`` along ``u``, lie
    at distance x: the band's outer surface.  Returns ((N, 3), (M, 3)) in W, m.
    """
    rng = np.random.default_rng(seed)
    p = rng.uniform(WORKSPACE_LOW, WORKSPACE_HIGH, size=(samples, 3))
    on = np.asarray(shape.nearest_point(p), dtype=float).reshape(-1, 3)
    d, u = shape.distance_and_direction(p)
    d, u = np.asarray(d, dtype=float).reshape(-1), np.asarray(u, dtype=float).reshape(-1, 3)
    keep = np.all(np.isfinite(on), axis=1)
    outside = keep & (d > 0)
    return on[keep], on[outside] + activation_distance * u[outside]


def _cloud(points: np.ndarray, rgba: Rgba) -> PointCloud:
    cloud = PointCloud(len(points), Fields(BaseField.kXYZs | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = points.T
    rgb = np.array([rgba.r(), rgba.g(), rgba.b()]) * 255
    cloud.mutable_rgbs()[:] = np.repeat(rgb.astype(np.uint8)[:, None], len(points), axis=1)
    return cloud


def _draw_fallback(meshcat, info) -> str:
    on, band = surface_samples(info.shape, info.activation_distance)
    meshcat.SetObject(wall_path(info.name), _cloud(on, WALL_RGBA), point_size=0.01)
    meshcat.SetObject(band_path(info.name), _cloud(band, BAND_RGBA), point_size=0.006)
    return "points"


def draw_wall(meshcat, info) -> Drawn:
    """Draw one wall (a ``run_model.WallInfo``) and its band; a shape without a drawer becomes points."""
    kind = type(info.shape).__name__
    drawer = DRAWERS.get(kind)
    how = None
    if drawer is not None:
        try:
            how = drawer(meshcat, info)
        except AttributeError as e:  # a shape class that keeps its geometry under other names
            _log.warning(
                "wall %r: the %s drawer cannot read the shape (%s); drawn as surface points", info.name, kind, e
            )
    else:
        _log.warning("wall %r: no Meshcat drawer for shape %s; drawn as surface points", info.name, kind)
    if how is None:
        how = _draw_fallback(meshcat, info)
    return Drawn(wall_path(info.name), band_path(info.name), how)


def draw_walls(meshcat, model) -> list[Drawn]:
    """Draw every wall of a ``RunModel`` with its band; returns what was drawn, in the model's order."""
    return [draw_wall(meshcat, w) for w in model.walls]
