"""The one shared kinematics computation of the controller.

Every torque term of eq. (2) needs the same quantities of the robot: link poses,
link Jacobians, the mass matrix, the bias term.  ``RobotKinematics`` computes
them once per tick from the controller's own MultibodyPlant (never the simulated
plant) and hands them to all terms on one abstract output port, so no term
recomputes kinematics.

One pass per tick: for a serial chain of revolute joints (the iiwa, with or
without a tool welded to it) one compiled kernel (``kernels/chain.py``, its
model read from this plant at construction) gives the link poses, the
end-effector pose and Jacobian, the mass matrix, bias term, gravity and kinetic
energy.  Any other plant keeps Drake's own queries on one cached pose pass
(``kernel=False`` asks for them too; they are the kernel's test oracle).  The
pose ``X_WE`` is kept as the matrix ``A_WE`` and made a ``RigidTransform`` only
when read, since building one costs more than the whole pass.

The Jacobians of points fixed to links are never formed on the hot path.  For a
serial chain whose joint ``j`` turns about the z axis ``z_j`` of link frame ``j``
through its origin ``o_j`` (true for the iiwa model of this project, checked at
construction), the translational Jacobian of a point ``P`` fixed to link ``i``
has, for ``j <= i``, the column ``z_j x (p_WP - o_j)`` (and zeros for ``j > i``).
So the joint torques of forces ``f_P`` on points ``P`` are::

    tau_j = z_j . sum_{P moved by j} (p_WP - o_j) x f_P
          = z_j . (N_j - o_j x F_j),   F_j = sum f_P,  N_j = sum p_WP x f_P

(sums over the points that joint ``j`` moves): O(points + joints) instead of
O(points x joints), with two small cross products
(``KinematicsData.point_forces_to_joint_torques``).  Likewise a point's velocity
is ``w_i x p_WP + c_i`` with the link's angular velocity ``w_i = sum_{j<=i}
qdot_j z_j`` and ``c_i = -sum_{j<=i} qdot_j z_j x o_j``.  Tests compare both with
``MultibodyPlant.CalcJacobianTranslationalVelocity``.
"""

from __future__ import annotations

from dataclasses import dataclass

import logging
import math

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable, RevoluteJoint
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.kernels.chain import chain_model, chain_pass

_log = logging.getLogger(__name__)

#: Levi-Civita symbol as a (9, 3) matrix: ``(a b^T).reshape(9) @ _EPSILON = a x b``.
_EPSILON = np.zeros((3, 3, 3))
_EPSILON[0, 1, 2] = _EPSILON[1, 2, 0] = _EPSILON[2, 0, 1] = 1.0
_EPSILON[0, 2, 1] = _EPSILON[2, 1, 0] = _EPSILON[1, 0, 2] = -1.0
_EPSILON = np.ascontiguousarray(_EPSILON.transpose(1, 2, 0).reshape(9, 3))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (N, 3) arrays, exactly ``np.cross`` but several times faster on small arrays."""
    return (a[:, :, None] * b[:, None, :]).reshape(-1, 9) @ _EPSILON


def joint_selection(link_index, num_joints: int) -> np.ndarray:
    """(n, N) float matrix S with S[j, k] = 1 when joint j moves point k (j <= link_index[k]), else 0."""
    link_index = np.asarray(link_index, dtype=int).reshape(-1)
    return (np.arange(num_joints)[:, None] <= link_index[None, :]).astype(float)


@dataclass
class KinematicsData:
    """The robot's kinematics and dynamics at one instant (all in world W).

    Attributes:
        q, v: joint positions (rad) and velocities (rad/s), shape (n,).
        p_WL: origins of the link frames 1..n in W, shape (n, 3), m.
        R_WL: orientations of the link frames, shape (n, 3, 3).
        X_WE: pose of the end-effector frame E (given as None with ``A_WE``: it is
            made from ``A_WE`` when first read).
        J_WE: spatial-velocity Jacobian of E about Eo, expressed in W,
            shape (6, n), rows [angular; translational].
        M: mass matrix including reflected rotor inertia, shape (n, n).
        Cv: bias term C(q, v) v (Coriolis, centrifugal, gyroscopic), shape (n,), N m.
        tau_g: generalized force of gravity, shape (n,), N m (holding torque is -tau_g).
        T: kinetic energy 1/2 v^T M v, J.
        joint_axes: (6, n) Pluecker coordinates of the joint axes in W, rows
            [z_j; o_j x z_j]: the spatial-velocity Jacobian of the last link
            about the world origin Wo.  ``tau = joint_axes^T [sum p x f; sum f]``
            is the joint torque of forces f at points p on the last link.
        A_WE: X_WE as the (3, 4) matrix [R_WE | p_WE] (given as None: made from
            ``X_WE`` when first read).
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
    joint_axes: np.ndarray | None = None
    A_WE: np.ndarray | None = None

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
        p_WP = np.asarray(p_WP, dtype=float).reshape(-1, 3)
        N, n = p_WP.shape[0], self.q.shape[0]
        z_W = self.R_WL[:, :, 2]  # (n, 3) joint axes
        r = p_WP[:, None, :] - self.p_WL[None, :, :]  # (N, n, 3) from joint origins to points
        cols = cross(np.broadcast_to(z_W, r.shape).reshape(-1, 3), r.reshape(-1, 3)).reshape(N, n, 3)
        cols *= joint_selection(link_index, n).T[:, :, None]  # joint j moves link i iff j <= i
        return np.transpose(cols, (0, 2, 1))

    def point_forces_to_joint_torques(
        self, link_index, p_WP: np.ndarray, f_WP: np.ndarray, selection: np.ndarray | None = None
    ) -> np.ndarray:
        """Joint torques ``sum_P Jv_WP^T f_P`` of forces on points fixed to links, without forming Jv.

        ``tau_j = [z_j; o_j x z_j] . sum_{P moved by j} [p_WP x f_P; f_P]``: the wrench
        of the forces about Wo, summed over the points each joint moves, on the
        Pluecker coordinates of the joint axis (``joint_axes``).

        Args:
            link_index: (N,) zero-based link index of each point.
            p_WP: (N, 3) world positions of the points, m.
            f_WP: (N, 3) forces on the points, in W, N.
            selection: ``joint_selection(link_index, n)``, if the caller keeps it.
        Returns:
            (n,) joint torques, N m.
        """
        S = joint_selection(link_index, self.q.shape[0]) if selection is None else selection
        wrenches = S @ np.concatenate((cross(p_WP, f_WP), f_WP), axis=1)  # (n, 6) about Wo
        return np.vecdot(self._axes().T, wrenches)

    def _axes(self) -> np.ndarray:
        if self.joint_axes is None:  # built by hand: form them from the link frames
            z = self.R_WL[:, :, 2]
            self.joint_axes = np.concatenate((z, cross(self.p_WL, z)), axis=1).T
        return self.joint_axes

    def point_velocities(self, link_index, p_WP: np.ndarray, selection: np.ndarray | None = None) -> np.ndarray:
        """Velocities ``Jv_WP @ v`` of points fixed to links, in W, (N, 3) m/s, without forming Jv."""
        S = joint_selection(link_index, self.q.shape[0]) if selection is None else selection
        twists = S.T @ (self._axes() * self.v).T  # (N, 6): [w; v at Wo] of each point's link
        return cross(twists[:, :3], p_WP) + twists[:, 3:]


def _get_X_WE(self) -> RigidTransform:
    if self._X_WE is None and self._A_WE is not None:
        A = self._A_WE  # a product of rotations, orthonormal to round-off
        self._X_WE = RigidTransform(RotationMatrix.MakeUnchecked(A[:, :3]), A[:, 3])
    return self._X_WE


def _set_X_WE(self, X_WE: RigidTransform | None):
    self._X_WE = X_WE


def _get_A_WE(self) -> np.ndarray:
    if self._A_WE is None and self._X_WE is not None:
        self._A_WE = self._X_WE.GetAsMatrix34()
    return self._A_WE


def _set_A_WE(self, A_WE: np.ndarray | None):
    self._A_WE = A_WE


# X_WE and A_WE are the dataclass's fields, each made from the other when first read (after the
# dataclass is built, so that its __init__ sets them through these properties).
KinematicsData.X_WE = property(_get_X_WE, _set_X_WE, doc="pose of the end-effector frame E")
KinematicsData.A_WE = property(_get_A_WE, _set_A_WE, doc="X_WE as the (3, 4) matrix [R_WE | p_WE]")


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
        kernel: compute with the compiled chain kernel when the plant is a
            serial revolute chain (False: Drake's queries, the reference).
    """

    def __init__(self, plant, link_names, end_effector_frame: str, kernel: bool = True):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._n = plant.num_positions()
        if len(link_names) != self._n:
            raise ValueError(f"expected {self._n} link names, got {len(link_names)}")
        self._bodies = [plant.GetBodyByName(name) for name in link_names]
        self._frame_E = plant.GetFrameByName(end_effector_frame)
        self._world = plant.world_frame()
        if not self._joints_turn_about_link_z():
            raise ValueError(
                "RobotKinematics needs a serial chain whose joint j is revolute about the z axis of link j "
                "through its origin (the point Jacobians are formed from the joint axes)"
            )
        self._ee_link_index = self._link_index_of_body(self._frame_E.body())
        self._X_LE = self._frame_E.GetFixedPoseInBodyFrame()
        self._E_is_link_frame = self._X_LE.IsExactlyIdentity()
        self._zero3 = np.zeros(3)
        self._tip_frame = self._bodies[-1].body_frame()
        self._warned_not_finite = False
        self._memo_key, self._memo = None, None  # the last (q, v) bytes and their KinematicsData
        self._chain = None
        if kernel:
            try:
                self._chain = chain_model(plant, link_names, end_effector_frame)
            except ValueError as error:
                _log.info("kinematics: %s; using Drake's queries", error)
            else:  # compile (or load from numba's cache) now, not in the first control tick
                self.compute(np.zeros(self._n), np.zeros(self._n))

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
            q=np.zeros(n),
            v=np.zeros(n),
            p_WL=np.zeros((n, 3)),
            R_WL=np.tile(np.eye(3), (n, 1, 1)),
            X_WE=RigidTransform(),
            J_WE=np.zeros((6, n)),
            M=np.eye(n),
            Cv=np.zeros(n),
            tau_g=np.zeros(n),
            T=0.0,
        )

    @property
    def uses_kernel(self) -> bool:
        """True when the compiled chain kernel computes the data (else Drake's queries)."""
        return self._chain is not None

    def compute(self, q: np.ndarray, v: np.ndarray) -> KinematicsData:
        """All kinematic and dynamic quantities at (q, v); the output port's calc.

        The data is new at every call (nothing aliases an earlier result or the
        caller's arrays), so a stored ``KinematicsData`` stays valid.
        """
        chain = self._chain
        if chain is None:
            return self._compute_with_drake(q, v)
        n = self._n
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (n,) or v.shape != (n,):
            raise ValueError(f"kinematics: q and v must have shape ({n},), got {q.shape} and {v.shape}")
        empty = np.empty
        q_out, v_out, p_WL, R_WL, A_WE = empty(n), empty(n), empty((n, 3)), empty((n, 3, 3)), empty((3, 4))
        J_WE, M, Cv, tau_g, axes = empty((6, n)), empty((n, n)), empty(n), empty(n), empty((6, n))
        T = chain_pass(q, v, chain.joints, chain.extra, q_out, v_out, p_WL, R_WL, A_WE, J_WE, M, Cv, tau_g, axes)
        if T != T:  # NaN: a NaN or an infinity in q or v
            return self._not_finite(q.copy(), v.copy())
        return KinematicsData(
            q=q_out,
            v=v_out,
            p_WL=p_WL,
            R_WL=R_WL,
            X_WE=None,
            J_WE=J_WE,
            M=M,
            Cv=Cv,
            tau_g=tau_g,
            T=T,
            joint_axes=axes,
            A_WE=A_WE,
        )

    def _compute_with_drake(self, q: np.ndarray, v: np.ndarray) -> KinematicsData:
        """``compute`` with Drake's queries on one cached pose pass."""
        plant, ctx, n = self._plant, self._plant_context, self._n
        x = np.concatenate((q, v), dtype=float)  # a copy: the data never aliases the caller's arrays
        if not math.isfinite(np.add.reduce(x)):  # NaN or inf anywhere (or a sum beyond 1e308)
            return self._not_finite(x[:n].copy(), x[n:].copy())
        q, v = x[:n], x[n:]
        plant.SetPositionsAndVelocities(ctx, x)
        poses = [plant.EvalBodyPoseInWorld(ctx, b) for b in self._bodies]  # copies, one pose pass
        A = np.array([X.GetAsMatrix34() for X in poses])  # (n, 3, 4)
        X_WE = poses[self._ee_link_index]
        if not self._E_is_link_frame:
            X_WE = X_WE @ self._X_LE
        J_WE = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._frame_E, self._zero3, self._world, self._world
        )
        A_tip = A[-1]
        axes = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._tip_frame, -(A_tip[:, 3] @ A_tip[:, :3]), self._world, self._world
        )
        M = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        T = 0.5 * float(v @ M @ v)
        return KinematicsData(
            q=q,
            v=v,
            p_WL=A[:, :, 3],
            R_WL=A[:, :, :3],
            X_WE=X_WE,
            J_WE=J_WE,
            M=M,
            Cv=Cv,
            tau_g=tau_g,
            T=T,
            joint_axes=axes,
        )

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
            q=q,
            v=v,
            p_WL=np.full((n, 3), nan),
            R_WL=np.full((n, 3, 3), nan),
            X_WE=RigidTransform(),
            J_WE=np.full((6, n), nan),
            M=np.full((n, n), nan),
            Cv=np.full(n, nan),
            tau_g=np.full(n, nan),
            T=nan,
            joint_axes=np.full((6, n), nan),
        )

    def _calc_kinematics(self, context, output):
        q = self._q_port.Eval(context)
        v = self._v_port.Eval(context)
        # Memo on (q, v), keyed on the values (so safe for any number of contexts): a simulator step
        # applies the per-step discrete updates (the wall field's side state) after the plant's step,
        # which invalidates every cache of the diagram although q and v have not changed since the
        # walls' update read them; the next tick then gets the same data without recomputing it.
        key = q.tobytes() + v.tobytes()
        if key != self._memo_key:
            self._memo = self.compute(q, v)
            self._memo_key = key
        output.set_value(self._memo)

    def _kin(self, context) -> KinematicsData:
        return self._kin_port.Eval(context)

    def _calc_ee_position(self, context, output):
        output.SetFromVector(self._kin(context).A_WE[:, 3])

    def _calc_link_positions(self, context, output):
        output.SetFromVector(self._kin(context).p_WL.reshape(-1))

    def _calc_kinetic_energy(self, context, output):
        output.SetAtIndex(0, self._kin(context).T)
