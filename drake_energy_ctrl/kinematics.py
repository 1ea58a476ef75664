"""The one shared kinematics computation of the controller.

Every torque term of eq. (2) needs the same quantities of the robot: link poses,
link Jacobians, the mass matrix, the bias term.  ``RobotKinematics`` computes
them once per tick from the controller's own MultibodyPlant (never the simulated
plant) and hands them to all terms on one abstract output port, so no term
recomputes kinematics.

The link Jacobians are formed in one vectorised pass from the joint axes and
origins of a single pose pass: for a serial chain whose joint ``j`` turns about
the z axis of link frame ``j`` through its origin (true for the iiwa model of
this project, checked at construction), the spatial-velocity Jacobian of a
point ``P`` fixed to link ``i`` has, for ``j <= i``, the columns
``w = z_j`` and ``v = z_j x (p_WP - o_j)`` (and zeros for ``j > i``).  A test
compares them with ``MultibodyPlant.CalcJacobianSpatialVelocity``.
"""

from __future__ import annotations

from dataclasses import dataclass

import logging

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable, RevoluteJoint
from pydrake.systems.framework import LeafSystem

_log = logging.getLogger(__name__)


@dataclass
class KinematicsData:
    """The robot's kinematics and dynamics at one instant (all in world W).

    Attributes:
        q, v: joint positions (rad) and velocities (rad/s), shape (n,).
        p_WL: origins of the link frames 1..n in W, shape (n, 3), m.
        R_WL: orientations of the link frames, shape (n, 3, 3).
        X_WE: pose of the end-effector frame E.
        J_WE: spatial-velocity Jacobian of E about Eo, expressed in W,
            shape (6, n), rows [angular; translational].
        M: mass matrix including reflected rotor inertia, shape (n, n).
        Cv: bias term C(q, v) v (Coriolis, centrifugal, gyroscopic), shape (n,), N m.
        tau_g: generalized force of gravity, shape (n,), N m (holding torque is -tau_g).
        T: kinetic energy 1/2 v^T M v, J.
    """

    q: np.ndarray
    v: np.ndarray
    p_WL: np.ndarray
    R_WL: np.ndarray
    X_WE: RigidTransform
    J_WE: np.ndarray
    M: np.ndarray
    Cv: np.ndarray
    tau_g: np.ndarray
    T: float

    def point_positions(self, link_index: np.ndarray, p_LP: np.ndarray) -> np.ndarray:
        """World positions of points P fixed to links.

        Args:
            link_index: (N,) zero-based link indices (0 is iiwa_link_1).
            p_LP: (N, 3) point positions in their link frames, m.
        Returns:
            (N, 3) positions p_WP, m.
        """
        return self.p_WL[link_index] + np.einsum("nij,nj->ni", self.R_WL[link_index], p_LP)

    def translational_jacobians(self, link_index: np.ndarray, p_WP: np.ndarray) -> np.ndarray:
        """Translational velocity Jacobians of points P fixed to links, in W.

        Args:
            link_index: (N,) zero-based link index of each point.
            p_WP: (N, 3) world positions of the points, m.
        Returns:
            (N, 3, n) Jacobians Jv_WP with v_WP = Jv_WP @ qdot.
        """
        z_W = self.R_WL[:, :, 2]  # (n, 3) joint axes
        r = p_WP[:, None, :] - self.p_WL[None, :, :]  # (N, n, 3) from joint origins to points
        cols = np.cross(z_W[None, :, :], r)  # (N, n, 3)
        n = self.q.shape[0]
        mask = np.arange(n)[None, :] <= np.asarray(link_index)[:, None]  # joint j moves link i iff j <= i
        cols = cols * mask[:, :, None]
        return np.transpose(cols, (0, 2, 1))


class RobotKinematics(LeafSystem):
    """Computes link poses, Jacobians, mass matrix and bias term once per tick.

    .. pydrake_system::

        name: RobotKinematics
        input_ports:
        - position
        - velocity
        output_ports:
        - kinematics
        - ee_position
        - link_positions
        - kinetic_energy

    ``kinematics`` is an abstract ``KinematicsData``; ``ee_position`` (3) is
    p_WE in m; ``link_positions`` (3 n) the link-frame origins, m, stacked;
    ``kinetic_energy`` (1) is T in J.

    Args:
        plant: the controller's finalized MultibodyPlant holding only the robot.
        link_names: names of the n moving links, base to tip; joint j turns
            link j.
        end_effector_frame: name of the end-effector frame E (the link 7
            frame, or a frame fixed to it).
    """

    def __init__(self, plant, link_names, end_effector_frame: str):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._n = plant.num_positions()
        if len(link_names) != self._n:
            raise ValueError(f"expected {self._n} link names, got {len(link_names)}")
        self._bodies = [plant.GetBodyByName(name) for name in link_names]
        self._frame_E = plant.GetFrameByName(end_effector_frame)
        self._world = plant.world_frame()
        self._use_axis_jacobians = self._joints_turn_about_link_z()
        self._ee_link_index = self._link_index_of_body(self._frame_E.body())
        self._X_LE = self._frame_E.GetFixedPoseInBodyFrame()
        self._warned_not_finite = False

        self._q_port = self.DeclareVectorInputPort("position", self._n)
        self._v_port = self.DeclareVectorInputPort("velocity", self._n)
        inputs = {self._q_port.ticket(), self._v_port.ticket()}
        self._kin_port = self.DeclareAbstractOutputPort(
            "kinematics",
            lambda: AbstractValue.Make(self._blank()),
            self._calc_kinematics,
            prerequisites_of_calc=inputs,
        )
        self.DeclareVectorOutputPort("ee_position", 3, self._calc_ee_position, prerequisites_of_calc=inputs)
        self.DeclareVectorOutputPort(
            "link_positions", 3 * self._n, self._calc_link_positions, prerequisites_of_calc=inputs
        )
        self.DeclareVectorOutputPort("kinetic_energy", 1, self._calc_kinetic_energy, prerequisites_of_calc=inputs)

    @property
    def num_joints(self) -> int:
        return self._n

    def link_index(self, link_name: str) -> int:
        """Zero-based index of a moving link (0 for the first link after the base)."""
        return self._link_index_of_body(self._plant.GetBodyByName(link_name))

    def _link_index_of_body(self, body) -> int:
        for i, b in enumerate(self._bodies):
            if b.index() == body.index():
                return i
        raise ValueError(f"frame or body {body.name()!r} is not on a moving link of the chain")

    def _joints_turn_about_link_z(self) -> bool:
        """True when joint j is revolute about z of link j through its origin."""
        for body in self._bodies:
            joints = [
                self._plant.get_joint(j)
                for j in self._plant.GetJointIndices()
                if self._plant.get_joint(j).child_body().index() == body.index()
            ]
            if len(joints) != 1 or not isinstance(joints[0], RevoluteJoint):
                return False
            joint = joints[0]
            X_CJ = joint.frame_on_child().GetFixedPoseInBodyFrame()
            if not X_CJ.IsNearlyIdentity(1e-12):
                return False
            if not np.allclose(joint.revolute_axis(), [0.0, 0.0, 1.0], atol=1e-12):
                return False
        return True

    def _blank(self) -> KinematicsData:
        n = self._n
        return KinematicsData(
            q=np.zeros(n), v=np.zeros(n), p_WL=np.zeros((n, 3)), R_WL=np.tile(np.eye(3), (n, 1, 1)),
            X_WE=RigidTransform(), J_WE=np.zeros((6, n)), M=np.eye(n), Cv=np.zeros(n),
            tau_g=np.zeros(n), T=0.0,
        )

    def compute(self, q: np.ndarray, v: np.ndarray) -> KinematicsData:
        """All kinematic and dynamic quantities at (q, v); the output port's calc."""
        plant, ctx = self._plant, self._plant_context
        q = np.asarray(q, dtype=float).copy()
        v = np.asarray(v, dtype=float).copy()
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            return self._not_finite(q, v)
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        poses = [plant.EvalBodyPoseInWorld(ctx, b) for b in self._bodies]
        p_WL = np.array([X.translation() for X in poses])
        R_WL = np.array([X.rotation().matrix() for X in poses])
        X_WE = poses[self._ee_link_index] @ self._X_LE
        if self._use_axis_jacobians:
            n = self._n
            J_WE = np.zeros((6, n))
            k = self._ee_link_index
            J_WE[:3, : k + 1] = R_WL[: k + 1, :, 2].T
            r = X_WE.translation()[None, :] - p_WL[: k + 1]
            J_WE[3:, : k + 1] = np.cross(R_WL[: k + 1, :, 2], r).T
        else:
            J_WE = plant.CalcJacobianSpatialVelocity(
                ctx, JacobianWrtVariable.kV, self._frame_E, np.zeros(3), self._world, self._world
            )
        M = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        T = 0.5 * float(v @ M @ v)
        return KinematicsData(q=q, v=v, p_WL=p_WL, R_WL=R_WL, X_WE=X_WE, J_WE=J_WE, M=M, Cv=Cv, tau_g=tau_g, T=T)

    def _not_finite(self, q: np.ndarray, v: np.ndarray) -> KinematicsData:
        """A NaN state (a broken sensor, a bad packet): every quantity NaN, so every
        term is NaN and ``TorqueSum`` commands zero torque and raises its fault flag.
        Drake's plant refuses non-finite positions, so it is never given them."""
        if not self._warned_not_finite:
            _log.warning("kinematics: non-finite joint state q=%s v=%s; all terms are NaN", q, v)
            self._warned_not_finite = True
        n = self._n
        nan = np.nan
        return KinematicsData(
            q=q, v=v, p_WL=np.full((n, 3), nan), R_WL=np.full((n, 3, 3), nan),
            X_WE=RigidTransform(), J_WE=np.full((6, n), nan), M=np.full((n, n), nan),
            Cv=np.full(n, nan), tau_g=np.full(n, nan), T=nan,
        )

    def _calc_kinematics(self, context, output):
        q = self._q_port.Eval(context)
        v = self._v_port.Eval(context)
        output.set_value(self.compute(q, v))

    def _kin(self, context) -> KinematicsData:
        return self._kin_port.Eval(context)

    def _calc_ee_position(self, context, output):
        output.SetFromVector(self._kin(context).X_WE.translation())

    def _calc_link_positions(self, context, output):
        output.SetFromVector(self._kin(context).p_WL.reshape(-1))

    def _calc_kinetic_energy(self, context, output):
        output.SetAtIndex(0, self._kin(context).T)
