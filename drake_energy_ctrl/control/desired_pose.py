"""The desired end-effector pose X_WD(t): waypoints or a constant pose.

Between consecutive waypoints the pose moves rest to rest: position by linear
interpolation and orientation by quaternion slerp, both along the time scaling
``s = 3 tau^2 - 2 tau^3`` (tau = normalised time in the segment), so velocity is
continuous and zero at every waypoint, and the peak speed of a segment is 1.5
times its mean speed.  Before the first waypoint and after the last, the pose
is held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem


@dataclass(frozen=True)
class PoseWaypoint:
    """A desired pose at a time: ``time`` (s), ``X_WD``."""

    time: float
    X_WD: RigidTransform


def _smoothstep(tau: float) -> float:
    tau = min(1.0, max(0.0, tau))
    return tau * tau * (3.0 - 2.0 * tau)


def _slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Shortest-path slerp between unit quaternions [w, x, y, z]."""
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)


class DesiredPoseTrajectory:
    """X_WD(t) through waypoints, rest to rest in each segment (see module doc)."""

    def __init__(self, waypoints: list[PoseWaypoint]):
        if not waypoints:
            raise ValueError("a trajectory needs at least one waypoint")
        times = np.array([w.time for w in waypoints], dtype=float)
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"waypoint times must increase strictly, got {times.tolist()}")
        self._times = times
        self._p = np.array([w.X_WD.translation() for w in waypoints])
        self._quat = np.array([w.X_WD.rotation().ToQuaternion().wxyz() for w in waypoints])
        self._R = [w.X_WD.rotation() for w in waypoints]
        # Segments that keep their orientation need no slerp (the common case).
        self._same_orientation = [
            abs(float(self._quat[k] @ self._quat[k + 1])) > 1.0 - 1e-15 for k in range(len(waypoints) - 1)
        ]

    @property
    def start_time(self) -> float:
        return float(self._times[0])

    @property
    def end_time(self) -> float:
        return float(self._times[-1])

    def value(self, t: float) -> RigidTransform:
        times = self._times
        if t <= times[0] or len(times) == 1:
            k, s = 0, 0.0
        elif t >= times[-1]:
            k, s = len(times) - 2, 1.0
        else:
            k = int(np.searchsorted(times, t, side="right")) - 1
            s = _smoothstep((t - times[k]) / (times[k + 1] - times[k]))
        if len(times) == 1:
            return RigidTransform(self._R[0], self._p[0])
        p = self._p[k] + s * (self._p[k + 1] - self._p[k])
        if self._same_orientation[k] or s == 0.0:
            return RigidTransform(self._R[k], p)
        if s == 1.0:
            return RigidTransform(self._R[k + 1], p)
        q = _slerp(self._quat[k], self._quat[k + 1], s)
        return RigidTransform(RotationMatrix(Quaternion(q / np.linalg.norm(q))), p)


class DesiredPoseSource(LeafSystem):
    """Outputs the desired pose of the end effector.

    .. pydrake_system::

        name: DesiredPoseSource
        output_ports:
        - X_WD
        - p_WD

    ``X_WD``: abstract ``RigidTransform``; ``p_WD`` (3): its position, m
    (for logging).

    Args:
        trajectory: a ``DesiredPoseTrajectory`` (use one waypoint for a
            constant pose).
    """

    def __init__(self, trajectory: DesiredPoseTrajectory):
        super().__init__()
        self._trajectory = trajectory
        time_only = {self.time_ticket()}
        self._pose_port = self.DeclareAbstractOutputPort(
            "X_WD", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose, prerequisites_of_calc=time_only
        )
        self.DeclareVectorOutputPort("p_WD", 3, self._calc_position, prerequisites_of_calc=time_only)

    @property
    def trajectory(self) -> DesiredPoseTrajectory:
        return self._trajectory

    def _calc_pose(self, context, output):
        output.set_value(self._trajectory.value(context.get_time()))

    def _calc_position(self, context, output):
        output.SetFromVector(self._pose_port.Eval(context).translation())


class FollowCurrentPose(LeafSystem):
    """Manual guidance: the desired pose is the current end-effector pose.

    With X_WD = X_WE the motion spring stores no energy and pulls nowhere,
    while walls, joint limits, damping and compensation stay active.

    .. pydrake_system::

        name: FollowCurrentPose
        input_ports:
        - kinematics
        output_ports:
        - X_WD
    """

    def __init__(self):
        super().__init__()
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self.DeclareAbstractOutputPort(
            "X_WD",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda context, out: out.set_value(self._kin.Eval(context).X_WE),
            prerequisites_of_calc={self._kin.ticket()},
        )
