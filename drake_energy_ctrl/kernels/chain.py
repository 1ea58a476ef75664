"""The controller plant's serial revolute chain as one compiled kernel: the kinematics pass.

``RobotKinematics`` (``drake_energy_ctrl/robot/kinematics.py``) needs, every tick, the
link poses, the end-effector pose and Jacobian, the mass matrix M(q), the bias
term C(q, v) v, the gravity torques tau_g(q) and T = 1/2 v^T M v.  Drake
computes them in C++, but each query is a Python call with its own argument
conversion, and the seven of them cost several times the arithmetic.  For a
serial chain of revolute joints they fit in one compiled loop.

The chain is never typed by hand: :func:`chain_model` reads it from the
controller's own finalized MultibodyPlant (its default context) -- each joint's
fixed poses (``frame_on_parent`` in the previous link, ``frame_on_child`` in its
link) and axis, each link's spatial inertia with every body welded to it (a
tool on the flange) folded in as Drake folds it for M, the actuators' reflected
rotor inertia (Drake adds it to M's diagonal), the gravity vector and the pose
of the end-effector frame in its link.  A plant that is not such a chain is
refused with a ``ValueError``; ``RobotKinematics`` then keeps Drake's queries.

:func:`chain_pass` works in the world frame W, with spatial vectors about the
world origin Wo (rows [angular; translational]).  Joint i turns about the
world axis ``z_i`` through the point ``o_i``; its motion axis is
``s_i = [z_i; o_i x z_i]``.  Link i has mass ``m_i``, first moment
``h_i = m_i c_i`` (c_i its centre of mass) and rotational inertia ``I_i`` about
Wo.  Then

- M by the composite-rigid-body algorithm: with the composite of links
  i..n-1 (``m, h, I`` summed), ``M_ji = s_j . (I_c s_i)`` for j <= i, where a
  body's spatial inertia maps a twist [w; u] to the momentum
  ``[I w + h x u; m u - h x w]``; plus the reflected rotor inertia on the diagonal;
- C(q, v) v by recursive Newton-Euler with zero acceleration and no gravity:
  ``V_i = V_{i-1} + s_i v_i``, ``A_i = A_{i-1} + (V_i x s_i) v_i``, the body
  wrench ``F_i = I_i A_i + V_i x* (I_i V_i)``, and ``Cv_i = s_i . sum_{k>=i} F_k``
  (Featherstone, *Rigid Body Dynamics Algorithms*, ch. 5-6);
- ``tau_g,i = s_i . [h_c x g; m_c g]`` with the composite of links i..n-1;
- the Jacobian of E about Eo: column j is ``[z_j; z_j x (p_WE - o_j)]`` for the
  joints that move E's link, zero beyond.

``tests/test_chain_kernel.py`` checks every quantity against the plant's own
queries to 1e-10 at random states, with and without a tool.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pydrake.multibody.tree import RevoluteJoint

from drake_energy_ctrl.kernels.jit import njit

# Columns of one row of ChainModel.joints.
_R_PF, _P_PF, _AXIS, _R_MC, _P_MC, _MASS, _COM, _I_COM, _ROTOR = 0, 9, 12, 15, 24, 27, 28, 31, 40
_ROW = 41


@dataclass(frozen=True)
class ChainModel:
    """A serial revolute chain read from a MultibodyPlant, packed for :func:`chain_pass`.

    Attributes:
        link_names: the n moving links, base to tip.
        joints: (n, 41) per joint i: R_PF (9, row-major) and p_PF (3), the pose of
            the joint's parent frame F in link i-1 (in W for i = 0, the welds to
            the world folded in); its axis in F (3); R_MC (9) and p_MC (3), the
            pose of link i in the joint's child frame M; link i's mass (1, kg),
            centre of mass in link i (3, m), rotational inertia about it in link
            i (9, kg m^2), every body welded to the link included; the reflected
            rotor inertia of the joint's actuators (1, kg m^2).
        extra: (16,) gravity in W (3, m/s^2), the index of E's link (1), R_LE (9)
            and p_LE (3), the pose of E in that link.
        ee_link: index of the link E is fixed to.
    """

    link_names: tuple[str, ...]
    joints: np.ndarray
    extra: np.ndarray
    ee_link: int

    @property
    def num_joints(self) -> int:
        return len(self.link_names)


def _refuse(why: str):
    raise ValueError(f"not a serial chain of revolute joints: {why}")


def _link_inertia(plant, context, link, bodies):
    """Mass, centre of mass and rotational inertia about it, in ``link``'s frame, of ``bodies`` (welded together)."""
    masses, coms, inertias = [], [], []
    for body in bodies:
        X_LB = body.body_frame().CalcPose(context, link.body_frame())
        R_LB = X_LB.rotation().matrix()
        M_BBo_B = body.CalcSpatialInertiaInBodyFrame(context)
        m, c_B = M_BBo_B.get_mass(), M_BBo_B.get_com()
        I_BBo_B = M_BBo_B.CalcRotationalInertia().CopyToFullMatrix3()
        I_Bcm_B = I_BBo_B - m * (c_B @ c_B * np.eye(3) - np.outer(c_B, c_B))
        masses.append(m)
        coms.append(X_LB.translation() + R_LB @ c_B)
        inertias.append(R_LB @ I_Bcm_B @ R_LB.T)
    mass = float(sum(masses))
    com = sum(m * c for m, c in zip(masses, coms)) / mass if mass > 0.0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for m, c, I in zip(masses, coms, inertias):
        d = c - com
        inertia += I + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def chain_model(plant, link_names, end_effector_frame: str) -> ChainModel:
    """Read the serial revolute chain of ``plant`` (finalized, default context).

    Args:
        plant: a finalized MultibodyPlant whose only degrees of freedom are one
            revolute joint per link of ``link_names``, joint i (generalized
            position and velocity i) turning link i relative to link i-1 (the
            world, or bodies welded to it, for i = 0); any other body is welded.
        link_names: the n moving links, base to tip.
        end_effector_frame: a frame fixed to one of the links (or to a body welded to it).
    Raises:
        ValueError: the plant is not such a chain.
    """
    if not plant.is_finalized():
        raise ValueError("chain_model() needs a finalized MultibodyPlant")
    n = len(link_names)
    if plant.num_positions() != n or plant.num_velocities() != n:
        _refuse(
            f"the plant has {plant.num_positions()} positions and {plant.num_velocities()} velocities, "
            f"{n} links need {n} of each"
        )
    context = plant.CreateDefaultContext()
    links = [plant.GetBodyByName(name) for name in link_names]
    link_of = {body.index(): i for i, body in enumerate(links)}
    inboard = {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if joint.num_velocities() == 0:
            continue  # a weld
        if not isinstance(joint, RevoluteJoint):
            _refuse(f"joint {joint.name()!r} is a {joint.type_name()} joint")
        i = link_of.get(joint.child_body().index())
        if i is None:
            _refuse(f"joint {joint.name()!r} moves {joint.child_body().name()!r}, which is not one of the links")
        if joint.position_start() != i or joint.velocity_start() != i:
            _refuse(
                f"joint {joint.name()!r} of link {i} has position {joint.position_start()} and velocity "
                f"{joint.velocity_start()}, not {i}"
            )
        inboard[i] = joint
    welded = [{b.index() for b in plant.GetBodiesWeldedTo(link)} for link in links]
    ground = {b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())}
    gravity = plant.gravity_field()
    rows = np.zeros((n, _ROW))
    for i, link in enumerate(links):
        joint = inboard[i]
        parents = ground if i == 0 else welded[i - 1]
        if joint.parent_body().index() not in parents:
            _refuse(
                f"joint {joint.name()!r} hangs link {i} from {joint.parent_body().name()!r}, "
                f"not from {'the world' if i == 0 else repr(link_names[i - 1])} or a body welded to it"
            )
        reference = plant.world_frame() if i == 0 else links[i - 1].body_frame()
        X_PF = joint.frame_on_parent().CalcPose(context, reference)
        X_MC = joint.frame_on_child().CalcPoseInBodyFrame(context).inverse()
        bodies = [plant.get_body(b) for b in sorted(welded[i])]
        for body in bodies:
            if not gravity.is_enabled(body.model_instance()):
                _refuse(f"gravity is disabled for the model instance of {body.name()!r}")
        mass, com, inertia = _link_inertia(plant, context, link, bodies)
        axis = np.asarray(joint.revolute_axis(), dtype=float)
        rows[i, _R_PF:_P_PF] = X_PF.rotation().matrix().reshape(9)
        rows[i, _P_PF:_AXIS] = X_PF.translation()
        rows[i, _AXIS:_R_MC] = axis / np.linalg.norm(axis)
        rows[i, _R_MC:_P_MC] = X_MC.rotation().matrix().reshape(9)
        rows[i, _P_MC:_MASS] = X_MC.translation()
        rows[i, _MASS] = mass
        rows[i, _COM:_I_COM] = com
        rows[i, _I_COM:_ROTOR] = inertia.reshape(9)
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        i = link_of.get(actuator.joint().child_body().index())
        if i is not None and actuator.joint().num_velocities() == 1:
            rows[i, _ROTOR] += actuator.calc_reflected_inertia(context)
    frame_E = plant.GetFrameByName(end_effector_frame)
    ee_link = next((i for i in range(n) if frame_E.body().index() in welded[i]), None)
    if ee_link is None:
        raise ValueError(f"end-effector frame {end_effector_frame!r} is not fixed to a link of the chain")
    X_LE = frame_E.CalcPose(context, links[ee_link].body_frame())
    extra = np.concatenate(
        (gravity.gravity_vector(), [ee_link], X_LE.rotation().matrix().reshape(9), X_LE.translation())
    )
    return ChainModel(tuple(link_names), np.ascontiguousarray(rows), np.ascontiguousarray(extra, dtype=float), ee_link)


@njit
def chain_pass(q, v, joints, extra, q_out, v_out, p_WL, R_WL, A_WE, J_WE, M, Cv, tau_g, axes):
    """One kinematics pass of the chain at (q, v); see the module docstring.

    Writes q_out, v_out (copies of q, v), p_WL (n, 3), R_WL (n, 3, 3), A_WE
    (3, 4) = [R_WE | p_WE], J_WE (6, n), M (n, n), Cv (n), tau_g (n) and the
    joint axes (6, n) ``[z_j; o_j x z_j]``.  Returns T = 1/2 v^T M v, or NaN
    (writing nothing else) when q or v holds a NaN or an infinity.
    """
    n = q.shape[0]
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(v[i])):
            return math.nan
    z = np.empty((n, 3))  # joint axes in W
    o = np.empty((n, 3))  # a point on each joint axis
    h = np.empty((n, 3))  # first moments m c about Wo
    I = np.empty((n, 3, 3))  # rotational inertias about Wo
    R_WF = np.empty((3, 3))
    R_WM = np.empty((3, 3))
    R_FM = np.empty((3, 3))
    cW = np.empty(3)
    for i in range(n):
        r = joints[i]
        q_out[i] = q[i]
        v_out[i] = v[i]
        # Parent frame F of joint i in W (the previous link's pose, or W itself).
        for a in range(3):
            for b in range(3):
                if i == 0:
                    R_WF[a, b] = r[_R_PF + 3 * a + b]
                else:
                    R_WF[a, b] = (
                        R_WL[i - 1, a, 0] * r[_R_PF + b]
                        + R_WL[i - 1, a, 1] * r[_R_PF + 3 + b]
                        + R_WL[i - 1, a, 2] * r[_R_PF + 6 + b]
                    )
            if i == 0:
                o[i, a] = r[_P_PF + a]
            else:
                o[i, a] = p_WL[i - 1, a] + (
                    R_WL[i - 1, a, 0] * r[_P_PF] + R_WL[i - 1, a, 1] * r[_P_PF + 1] + R_WL[i - 1, a, 2] * r[_P_PF + 2]
                )
        x, y, w = r[_AXIS], r[_AXIS + 1], r[_AXIS + 2]
        for a in range(3):
            z[i, a] = R_WF[a, 0] * x + R_WF[a, 1] * y + R_WF[a, 2] * w
        # R_FM: rotation by q_i about the axis (Rodrigues).
        c, s = math.cos(q[i]), math.sin(q[i])
        t = 1.0 - c
        R_FM[0, 0], R_FM[0, 1], R_FM[0, 2] = c + t * x * x, t * x * y - s * w, t * x * w + s * y
        R_FM[1, 0], R_FM[1, 1], R_FM[1, 2] = t * x * y + s * w, c + t * y * y, t * y * w - s * x
        R_FM[2, 0], R_FM[2, 1], R_FM[2, 2] = t * x * w - s * y, t * y * w + s * x, c + t * w * w
        for a in range(3):
            for b in range(3):
                R_WM[a, b] = R_WF[a, 0] * R_FM[0, b] + R_WF[a, 1] * R_FM[1, b] + R_WF[a, 2] * R_FM[2, b]
        # Link i: X_WL = X_WM X_MC (Mo = Fo = o_i).
        for a in range(3):
            for b in range(3):
                R_WL[i, a, b] = (
                    R_WM[a, 0] * r[_R_MC + b] + R_WM[a, 1] * r[_R_MC + 3 + b] + R_WM[a, 2] * r[_R_MC + 6 + b]
                )
            p_WL[i, a] = o[i, a] + R_WM[a, 0] * r[_P_MC] + R_WM[a, 1] * r[_P_MC + 1] + R_WM[a, 2] * r[_P_MC + 2]
        # Inertia about Wo in W: I = R I_cm R^T + m (|c|^2 1 - c c^T).
        m = r[_MASS]
        for a in range(3):
            cW[a] = p_WL[i, a] + R_WL[i, a, 0] * r[_COM] + R_WL[i, a, 1] * r[_COM + 1] + R_WL[i, a, 2] * r[_COM + 2]
            h[i, a] = m * cW[a]
        cc = cW[0] * cW[0] + cW[1] * cW[1] + cW[2] * cW[2]
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for k in range(3):
                    for l in range(3):
                        acc += R_WL[i, a, k] * r[_I_COM + 3 * k + l] * R_WL[i, b, l]
                I[i, a, b] = acc + m * ((cc if a == b else 0.0) - cW[a] * cW[b])
        # Motion axis [z; o x z] of joint i about Wo.
        axes[0, i], axes[1, i], axes[2, i] = z[i, 0], z[i, 1], z[i, 2]
        axes[3, i] = o[i, 1] * z[i, 2] - o[i, 2] * z[i, 1]
        axes[4, i] = o[i, 2] * z[i, 0] - o[i, 0] * z[i, 2]
        axes[5, i] = o[i, 0] * z[i, 1] - o[i, 1] * z[i, 0]

    # End effector E and its Jacobian about Eo.
    e = int(extra[3])
    for a in range(3):
        for b in range(3):
            A_WE[a, b] = R_WL[e, a, 0] * extra[4 + b] + R_WL[e, a, 1] * extra[7 + b] + R_WL[e, a, 2] * extra[10 + b]
        A_WE[a, 3] = p_WL[e, a] + R_WL[e, a, 0] * extra[13] + R_WL[e, a, 1] * extra[14] + R_WL[e, a, 2] * extra[15]
    for j in range(n):
        if j <= e:
            dx, dy, dz = A_WE[0, 3] - o[j, 0], A_WE[1, 3] - o[j, 1], A_WE[2, 3] - o[j, 2]
            J_WE[0, j], J_WE[1, j], J_WE[2, j] = z[j, 0], z[j, 1], z[j, 2]
            J_WE[3, j] = z[j, 1] * dz - z[j, 2] * dy
            J_WE[4, j] = z[j, 2] * dx - z[j, 0] * dz
            J_WE[5, j] = z[j, 0] * dy - z[j, 1] * dx
        else:
            for a in range(6):
                J_WE[a, j] = 0.0

    # Bias term: RNEA with zero acceleration and no gravity; body wrenches F (n, 6) about Wo.
    F = np.empty((n, 6))
    V = np.zeros(6)
    A = np.zeros(6)
    for i in range(n):
        qd = v[i]
        for a in range(6):
            V[a] += axes[a, i] * qd
        # A += (V x s_i) qd, the motion cross product [w x zs; w x us + u x zs].
        w0, w1, w2, u0, u1, u2 = V[0], V[1], V[2], V[3], V[4], V[5]
        s0, s1, s2, s3, s4, s5 = axes[0, i], axes[1, i], axes[2, i], axes[3, i], axes[4, i], axes[5, i]
        A[0] += (w1 * s2 - w2 * s1) * qd
        A[1] += (w2 * s0 - w0 * s2) * qd
        A[2] += (w0 * s1 - w1 * s0) * qd
        A[3] += (w1 * s5 - w2 * s4 + u1 * s2 - u2 * s1) * qd
        A[4] += (w2 * s3 - w0 * s5 + u2 * s0 - u0 * s2) * qd
        A[5] += (w0 * s4 - w1 * s3 + u0 * s1 - u1 * s0) * qd
        m = joints[i, _MASS]
        h0, h1, h2 = h[i, 0], h[i, 1], h[i, 2]
        # Momentum P = I V = [I w + h x u; m u - h x w].
        P0 = I[i, 0, 0] * w0 + I[i, 0, 1] * w1 + I[i, 0, 2] * w2 + h1 * u2 - h2 * u1
        P1 = I[i, 1, 0] * w0 + I[i, 1, 1] * w1 + I[i, 1, 2] * w2 + h2 * u0 - h0 * u2
        P2 = I[i, 2, 0] * w0 + I[i, 2, 1] * w1 + I[i, 2, 2] * w2 + h0 * u1 - h1 * u0
        P3 = m * u0 - (h1 * w2 - h2 * w1)
        P4 = m * u1 - (h2 * w0 - h0 * w2)
        P5 = m * u2 - (h0 * w1 - h1 * w0)
        a0, a1, a2, b0, b1, b2 = A[0], A[1], A[2], A[3], A[4], A[5]
        # F = I A + V x* P, with [w; u] x* [n; f] = [w x n + u x f; w x f].
        F[i, 0] = (
            I[i, 0, 0] * a0
            + I[i, 0, 1] * a1
            + I[i, 0, 2] * a2
            + h1 * b2
            - h2 * b1
            + w1 * P2
            - w2 * P1
            + u1 * P5
            - u2 * P4
        )
        F[i, 1] = (
            I[i, 1, 0] * a0
            + I[i, 1, 1] * a1
            + I[i, 1, 2] * a2
            + h2 * b0
            - h0 * b2
            + w2 * P0
            - w0 * P2
            + u2 * P3
            - u0 * P5
        )
        F[i, 2] = (
            I[i, 2, 0] * a0
            + I[i, 2, 1] * a1
            + I[i, 2, 2] * a2
            + h0 * b1
            - h1 * b0
            + w0 * P1
            - w1 * P0
            + u0 * P4
            - u1 * P3
        )
        F[i, 3] = m * b0 - (h1 * a2 - h2 * a1) + w1 * P5 - w2 * P4
        F[i, 4] = m * b1 - (h2 * a0 - h0 * a2) + w2 * P3 - w0 * P5
        F[i, 5] = m * b2 - (h0 * a1 - h1 * a0) + w0 * P4 - w1 * P3

    # Backward: composites of links i..n-1 for M (CRBA), tau_g and Cv.
    g0, g1, g2 = extra[0], extra[1], extra[2]
    mc = 0.0
    hc = np.zeros(3)
    Ic = np.zeros((3, 3))
    Fc = np.zeros(6)
    for i in range(n - 1, -1, -1):
        mc += joints[i, _MASS]
        for a in range(3):
            hc[a] += h[i, a]
            for b in range(3):
                Ic[a, b] += I[i, a, b]
        for a in range(6):
            Fc[a] += F[i, a]
        s0, s1, s2, s3, s4, s5 = axes[0, i], axes[1, i], axes[2, i], axes[3, i], axes[4, i], axes[5, i]
        Cv[i] = s0 * Fc[0] + s1 * Fc[1] + s2 * Fc[2] + s3 * Fc[3] + s4 * Fc[4] + s5 * Fc[5]
        # Gravity wrench of the composite about Wo: [h_c x g; m_c g].
        tau_g[i] = (
            s0 * (hc[1] * g2 - hc[2] * g1)
            + s1 * (hc[2] * g0 - hc[0] * g2)
            + s2 * (hc[0] * g1 - hc[1] * g0)
            + mc * (s3 * g0 + s4 * g1 + s5 * g2)
        )
        # Momentum of the composite moving about joint i at unit rate: I_c s_i.
        n0 = Ic[0, 0] * s0 + Ic[0, 1] * s1 + Ic[0, 2] * s2 + hc[1] * s5 - hc[2] * s4
        n1 = Ic[1, 0] * s0 + Ic[1, 1] * s1 + Ic[1, 2] * s2 + hc[2] * s3 - hc[0] * s5
        n2 = Ic[2, 0] * s0 + Ic[2, 1] * s1 + Ic[2, 2] * s2 + hc[0] * s4 - hc[1] * s3
        f0 = mc * s3 - (hc[1] * s2 - hc[2] * s1)
        f1 = mc * s4 - (hc[2] * s0 - hc[0] * s2)
        f2 = mc * s5 - (hc[0] * s1 - hc[1] * s0)
        for j in range(i + 1):
            Mji = (
                axes[0, j] * n0
                + axes[1, j] * n1
                + axes[2, j] * n2
                + axes[3, j] * f0
                + axes[4, j] * f1
                + axes[5, j] * f2
            )
            M[j, i] = Mji
            M[i, j] = Mji
        M[i, i] += joints[i, _ROTOR]
    T = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += M[i, j] * v[j]
        T += v[i] * row
    return 0.5 * T
