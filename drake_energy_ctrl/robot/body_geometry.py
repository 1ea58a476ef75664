"""The robot's links as capsules, read from the model's collision geometry at build time.

Body contact (``wall_field: {contact: body}``) keeps each link's body out of the
walls, not only its frame origin.  The controller needs, per tick, the signed
distance between every link body and every wall, analytically and on a few small
numpy arrays; a capsule (the set of points within ``radius`` of a segment) is the
shape for which that distance has a closed form against every wall shape
(``constraints``: ``Wall.capsule_distance``).  So each proximity geometry of the
model becomes the smallest capsule of this family that contains it:

- a cylinder (radius r, length L, axis z of its frame): the capsule with the same
  axis segment (length L) and radius r; it contains the cylinder and adds a half
  sphere of radius r over each end face;
- a capsule: itself;
- a sphere: a capsule of zero length;
- a box (sizes along x, y, z): the capsule along its longest axis, through the
  full length, with the half diagonal of the other two sizes as radius.

The geometry is read from a SceneGraph's model inspector (never typed in): the
proximity geometries of each moving link and of every body welded to it (a tool
welded to ``iiwa_link_7`` belongs to link 7), with the welded body's pose
composed.  A link's capsules are in its own frame L; per tick they are moved
with the link poses the controller's kinematics already computes
(``LinkCapsules.in_world``), one (K, 3) product, no Drake call.

``models/iiwa7_r800.sdf`` keeps its cylinders (the simulated robot and the
metrics judge the cylinders): the capsules contain them, so a capsule at a
positive distance from a wall implies the cylinder is too, and the controller
keeps at most one radius more clearance beyond a cylinder's end faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.kernels.walls import capsule_ends


@dataclass(frozen=True)
class LinkCapsule:
    """One capsule fixed to a moving link: axis end points ``a_L``, ``b_L`` (m, in link frame L), ``radius`` (m)."""

    name: str  # the link's name for its first capsule, "link/geometry" for further ones
    link_index: int  # 0 = iiwa_link_1
    a_L: tuple[float, float, float]
    b_L: tuple[float, float, float]
    radius: float
    source: str = ""  # the geometry it encloses, e.g. "cylinder r=0.092 L=0.262"


def shape_capsule(shape) -> tuple[np.ndarray, np.ndarray, float, str]:
    """The enclosing capsule of one Drake shape in its own geometry frame: (a_G, b_G, radius, description)."""
    from pydrake.geometry import Box, Capsule, Cylinder, Sphere

    if isinstance(shape, (Cylinder, Capsule)):
        h = 0.5 * shape.length()
        kind = "cylinder" if isinstance(shape, Cylinder) else "capsule"
        return (
            np.array([0.0, 0.0, -h]),
            np.array([0.0, 0.0, h]),
            float(shape.radius()),
            f"{kind} r={shape.radius():.4g} L={shape.length():.4g}",
        )
    if isinstance(shape, Sphere):
        z = np.zeros(3)
        return z, z.copy(), float(shape.radius()), f"sphere r={shape.radius():.4g}"
    if isinstance(shape, Box):
        size = np.array([shape.width(), shape.depth(), shape.height()], dtype=float)
        axis = int(np.argmax(size))
        others = np.delete(size, axis)
        a = np.zeros(3)
        a[axis] = 0.5 * size[axis]
        return -a, a, float(0.5 * np.hypot(*others)), f"box {size[0]:.4g}x{size[1]:.4g}x{size[2]:.4g}"
    raise ValueError(
        f"body contact needs cylinders, capsules, spheres or boxes as collision geometry, got {type(shape).__name__}"
    )


class LinkCapsules:
    """K capsules on the moving links, stacked for the per-tick transform to W.

    Args:
        capsules: the capsules, in row order (``read_link_capsules``).
    """

    def __init__(self, capsules):
        self.capsules = tuple(capsules)
        K = len(self.capsules)
        self.link_index = np.array([c.link_index for c in self.capsules], dtype=np.int64)
        self.a_L = np.array([c.a_L for c in self.capsules], dtype=float).reshape(K, 3)
        self.b_L = np.array([c.b_L for c in self.capsules], dtype=float).reshape(K, 3)
        self.radius = np.array([c.radius for c in self.capsules], dtype=float)
        for a in (self.link_index, self.a_L, self.b_L, self.radius):
            a.setflags(write=False)
        # Contiguous copies for the compiled kernel (``kernels.walls.capsule_ends``).
        self._a_L = np.array(self.a_L, dtype=float)  # writable copies: one kernel specialisation
        self._b_L = np.array(self.b_L, dtype=float)
        self._link = np.array(self.link_index)

    def __len__(self) -> int:
        return len(self.capsules)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.capsules)

    def in_world(self, p_WL: np.ndarray, R_WL: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Axis end points in W, (K, 3) each, from the link origins ``p_WL`` (n, 3) and orientations ``R_WL`` (n, 3, 3)."""
        K = len(self.capsules)
        a, b = np.empty((K, 3)), np.empty((K, 3))
        capsule_ends(
            np.ascontiguousarray(p_WL, dtype=float),
            np.ascontiguousarray(R_WL, dtype=float),
            self._link,
            self._a_L,
            self._b_L,
            a,
            b,
        )
        return a, b


def read_link_capsules(plant, scene_graph, link_names=LINK_NAMES, plant_context=None) -> LinkCapsules:
    """The capsules of every proximity geometry on the moving links, from ``scene_graph``'s model inspector.

    Args:
        plant: a finalized MultibodyPlant registered with ``scene_graph``.
        scene_graph: its SceneGraph.
        link_names: the moving links, base to tip.
        plant_context: a context of ``plant`` (default one when None), for the poses of welded bodies.

    Returns:
        ``LinkCapsules`` in the order of the links, each link's own geometries first and then those of the
        bodies welded to it; a link's first capsule is named after the link.

    Raises:
        ValueError: a link without proximity geometry, or a shape that is not a cylinder, capsule, sphere or box.
    """
    from pydrake.geometry import Role

    inspector = scene_graph.model_inspector()
    ctx = plant.CreateDefaultContext() if plant_context is None else plant_context
    capsules = []
    for i, link_name in enumerate(link_names):
        link = plant.GetBodyByName(link_name)
        bodies = [link] + [b for b in plant.GetBodiesWeldedTo(link) if b.index() != link.index()]
        found = []
        for body in bodies:
            frame_id = plant.GetBodyFrameIdOrThrow(body.index())
            X_LB = plant.CalcRelativeTransform(ctx, link.body_frame(), body.body_frame())
            for gid in inspector.GetGeometries(frame_id, Role.kProximity):
                a_G, b_G, r, what = shape_capsule(inspector.GetShape(gid))
                X_LG = X_LB @ inspector.GetPoseInFrame(gid)
                found.append((inspector.GetName(gid), X_LG.multiply(a_G), X_LG.multiply(b_G), r, what))
        if not found:
            raise ValueError(f"body contact: link {link_name!r} has no collision geometry in the model")
        for k, (gname, a, b, r, what) in enumerate(found):
            name = link_name if k == 0 else f"{link_name}/{gname.split('::')[-1]}"
            capsules.append(LinkCapsule(name, i, tuple(map(float, a)), tuple(map(float, b)), r, what))
    return LinkCapsules(capsules)


def model_link_capsules(link_names=LINK_NAMES, tool=None) -> LinkCapsules:
    """The capsules of the shipped model (``models/iiwa7_r800.sdf``), with ``tool`` (a ``ToolConfig``) on its flange."""
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_energy_ctrl.robot.model import add_iiwa

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    add_iiwa(plant, tool=tool)
    plant.Finalize()
    return read_link_capsules(plant, scene_graph, link_names)


_LINK_CAPSULES: dict = {}


def link_capsules(tool=None):
    """The link capsules of the shipped model with ``tool`` (a ``ToolConfig``, or None) on its flange.

    Read from the model's SceneGraph (:func:`model_link_capsules`) once per tool; a tool's
    collision shapes are capsules of link 7, the body they are welded to.
    """
    key = None if tool is None else repr(tool)
    if key not in _LINK_CAPSULES:
        _LINK_CAPSULES[key] = model_link_capsules(LINK_NAMES, tool=tool)
    return _LINK_CAPSULES[key]
