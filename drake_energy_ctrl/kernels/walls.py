"""Compiled kernels of the wall fields in body contact (eqs. 16-22 of the paper on link capsules).

The per-tick numerics of ``terms/wall_fields.py`` for capsules, as numba
functions on scalars: about one microsecond for 7 capsules x 3 walls, where the
vectorised numpy of ``constraints/capsule_plate.py`` costs some 60 calls on
(3, W, K) arrays (about 70 us).  Three kernels, each writing into arrays the
caller owns:

- :func:`capsule_ends`: the capsules' axis end points in W from the link poses;
- :func:`capsules_rectangles`: signed distance, witness point, direction and
  side state of K capsules against W rectangles (and planes: half-extents
  inf), the same rule and the same numbers (to round-off) as
  ``capsule_plate.segment_plate`` (its docstring states the rule);
- :func:`points_rectangles`: the same for points (origins contact), the
  point rule of ``constraints/rectangle.py`` (its module docstring);
- :func:`capsules_spheres` and :func:`points_spheres`: keep-out spheres
  (``constraints/sphere.py``: the nearest axis point ``q`` to the centre ``c``,
  ``d = |q - c| - R - r``, ``u = (q - c) / |q - c|``, ``+z`` at the centre);
- :func:`pair_field`: eqs. 19-20 (sigma and ``sigma l d``), the optional zone
  damping and the speed-aware brake on every (wall, row) pair, the forces summed per row and mapped to
  joint torques through the joint axes (``kinematics.KinematicsData``:
  ``tau_j = [z_j; o_j x z_j] . sum over the rows joint j moves of [p x f; f]``).

``tests/test_wall_kernels.py`` checks each against the numpy formulas.
"""

from __future__ import annotations

import math

import numpy as np
from drake_energy_ctrl.kernels.jit import njit
from drake_energy_ctrl.kernels.jla import brake_size


def kernel_array(a) -> np.ndarray:
    """``a`` as a writable, C-contiguous float array: one compiled specialisation per kernel (numba
    compiles read-only arrays separately), a copy only when needed."""
    a = np.ascontiguousarray(a, dtype=float)
    return a if a.flags.writeable else a.copy()


#: Stand-in for a zero axis component (a segment parallel to an edge line), as in ``capsule_plate``.
_TINY = 1e-30


@njit
def capsule_ends(p_WL, R_WL, link, a_L, b_L, a_W, b_W):
    """Axis end points in W of K capsules: ``a_W[k] = p_WL[link[k]] + R_WL[link[k]] a_L[k]`` (likewise b)."""
    for k in range(link.shape[0]):
        i = link[k]
        for r in range(3):
            a_W[k, r] = p_WL[i, r] + R_WL[i, r, 0] * a_L[k, 0] + R_WL[i, r, 1] * a_L[k, 1] + R_WL[i, r, 2] * a_L[k, 2]
            b_W[k, r] = p_WL[i, r] + R_WL[i, r, 0] * b_L[k, 0] + R_WL[i, r, 1] * b_L[k, 1] + R_WL[i, r, 2] * b_L[k, 2]


@njit
def _clip(x, h):
    return min(max(x, -h), h)


@njit
def _segment_plate(la, lb, h1, h2, side, use_side, out, knots, slope):
    """One segment (wall-frame end points ``la``, ``lb``) against one plate; writes delta, lam, u (3), s into ``out``.

    ``knots`` and ``slope`` are scratch arrays of 6 (no allocation per pair).
    """
    e0, e1, e2 = lb[0] - la[0], lb[1] - la[1], lb[2] - la[2]
    inv0 = 1.0 / (_TINY if abs(e0) < _TINY else e0)
    inv1 = 1.0 / (_TINY if abs(e1) < _TINY else e1)
    p1, p2 = (-h1 - la[0]) * inv0, (h1 - la[0]) * inv0
    q1, q2 = (-h2 - la[1]) * inv1, (h2 - la[1]) * inv1
    lo0, hi0 = min(p1, p2), max(p1, p2)
    lo1, hi1 = min(q1, q2), max(q1, q2)
    knots[0], knots[1], knots[2], knots[3], knots[4], knots[5] = 0.0, lo0, lo1, hi0, hi1, 1.0
    for i in range(6):
        knots[i] = min(max(knots[i], 0.0), 1.0)
    for i in range(1, 6):  # insertion sort of six numbers
        key = knots[i]
        j = i - 1
        while j >= 0 and knots[j] > key:
            knots[j + 1] = knots[j]
            j -= 1
        knots[j + 1] = key
    # Half the slope of g^2 at each knot; it is nondecreasing in lambda (g^2 is convex).
    for i in range(6):
        x0 = la[0] + knots[i] * e0
        x1 = la[1] + knots[i] * e1
        slope[i] = (x0 - _clip(x0, h1)) * e0 + (x1 - _clip(x1, h2)) * e1 + (la[2] + knots[i] * e2) * e2
    lam = 1.0 if slope[5] < 0.0 else 0.0
    for i in range(5):
        if slope[i] < 0.0 and not slope[i + 1] < 0.0:
            k0, k1 = knots[i], knots[i + 1]
            lam += k0 - slope[i] * (k1 - k0) / (slope[i + 1] - slope[i])
    q0, q1_, q2_ = la[0] + lam * e0, la[1] + lam * e1, la[2] + lam * e2
    o0, o1, o2 = q0 - _clip(q0, h1), q1_ - _clip(q1_, h2), q2_
    D = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
    # The part of the segment over the rectangle, its end values of z, and the side.
    in_lo = max(max(lo0, lo1), 0.0)
    in_hi = min(min(hi0, hi1), 1.0)
    over = in_lo <= in_hi
    z_lo = la[2] + in_lo * e2
    z_hi = la[2] + in_hi * e2
    entering = -1.0 if z_lo + z_hi < 0.0 else 1.0
    if not over:
        s = 0.0
    elif use_side and side != 0.0:
        s = side
    elif use_side:
        s = entering
    else:
        s = 1.0
    d_lo, d_hi = s * z_lo, s * z_hi
    deepest = min(d_lo, d_hi)
    pen = over and deepest < 0.0
    if pen:
        out[0] = deepest
        out[1] = in_lo if d_lo <= d_hi else in_hi
    else:
        out[0] = D
        out[1] = lam
    if pen or D == 0.0:
        out[2], out[3] = 0.0, 0.0
        out[4] = s if s != 0.0 else (-1.0 if o2 < 0.0 else 1.0)
    else:
        out[2], out[3], out[4] = o0 / D, o1 / D, o2 / D
    out[5] = s


#: Axis samples of a capsule for the spread application point (:func:`_spread_lambda`).
SPREAD_SAMPLES = 33


@njit
def _spread_lambda(la, lb, h1, h2, s, delta, lam):
    """Where along the axis the force of a capsule-plate pair acts: the nearest point, spread where the axis lies flat.

    The nearest (or deepest) point ``lam`` jumps from one end of the axis to
    the other when the axis turns through parallel to the plate (all its points
    equally near), and so would the joint torque of a force applied there (the
    moment arm changes by the whole capsule).  Instead the force acts at the
    mean of ``SPREAD_SAMPLES`` equally spaced axis points (spacing ``h``),
    each weighted ``(1 - (d_m - delta) / h)^2`` while its own distance ``d_m``
    (the point rule of the plate, with the pair's side ``s``) is within ``h``
    of the pair's ``delta``: a continuous function of the pose.  The nearest
    sample is within ``h / 2`` of the nearest point, so its weight is at least
    1/4.  Where the axis is steep the weights sit within about ``h`` of ``lam``
    (the application point moves by less than ``h / 2``); where it is flat
    they spread over the flat part.  Distance, direction and force are the
    nearest point's; only the moment arm is spread.
    """
    e0, e1, e2 = lb[0] - la[0], lb[1] - la[1], lb[2] - la[2]
    L = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if L == 0.0:
        return lam
    M = SPREAD_SAMPLES
    h = L / (M - 1)
    num, den = 0.0, 0.0
    for m in range(M):
        t = m / (M - 1)
        x0, x1, z = la[0] + t * e0, la[1] + t * e1, la[2] + t * e2
        ds, dt = x0 - _clip(x0, h1), x1 - _clip(x1, h2)
        if ds == 0.0 and dt == 0.0 and s != 0.0:
            dm = s * z
        else:
            dm = math.sqrt(ds * ds + dt * dt + z * z)
        g = (dm - delta) / h
        if g < 1.0:
            w = (1.0 - g) * (1.0 - g)
            num += w * t
            den += w
    return num / den if den > 0.0 else lam


@njit
def capsules_rectangles(a_W, b_W, radius, axes, offset, half, side, use_side, d, p, u, s_out, p_app, spread_below):
    """K capsules against W rectangles (planes: ``half`` inf), walls first.

    Args:
        a_W, b_W: (K, 3) axis end points in W, m; radius: (K,) m.
        axes: (W, 3, 3), rows a1, a2, n of each wall frame; offset: (W, 3) ``axes @ p_WC``;
            half: (W, 2) half-extents, m.
        side: (W, K) stored side state (+1, -1, 0 undecided); ``use_side`` False: +1 everywhere.
        d, p, u, s_out: outputs (W, K), (W, K, 3), (W, K, 3), (W, K): signed distance (m),
            witness point in W (m), unit repelling direction in W, side after this step.
        p_app: output (W, K, 3), where the pair's force acts (m, in W): the witness point, or
            where ``d < spread_below[w]`` (a field's reach) the spread point of :func:`_spread_lambda`.
    """
    W, K = axes.shape[0], a_W.shape[0]
    la = np.empty(3)
    lb = np.empty(3)
    out = np.empty(6)
    knots = np.empty(6)  # scratch of _segment_plate
    slope = np.empty(6)
    for w in range(W):
        for k in range(K):
            for c in range(3):
                la[c] = axes[w, c, 0] * a_W[k, 0] + axes[w, c, 1] * a_W[k, 1] + axes[w, c, 2] * a_W[k, 2] - offset[w, c]
                lb[c] = axes[w, c, 0] * b_W[k, 0] + axes[w, c, 1] * b_W[k, 1] + axes[w, c, 2] * b_W[k, 2] - offset[w, c]
            _segment_plate(la, lb, half[w, 0], half[w, 1], side[w, k], use_side, out, knots, slope)
            r = radius[k]
            d[w, k] = out[0] - r
            lam = out[1]
            for c in range(3):
                uc = out[2] * axes[w, 0, c] + out[3] * axes[w, 1, c] + out[4] * axes[w, 2, c]
                u[w, k, c] = uc
                p[w, k, c] = a_W[k, c] + lam * (b_W[k, c] - a_W[k, c]) - r * uc
            s_out[w, k] = out[5]
            lam_app = lam
            if d[w, k] < spread_below[w]:
                lam_app = _spread_lambda(la, lb, half[w, 0], half[w, 1], out[5], out[0], lam)
            for c in range(3):
                p_app[w, k, c] = a_W[k, c] + lam_app * (b_W[k, c] - a_W[k, c]) - r * u[w, k, c]


@njit
def points_rectangles(p_W, axes, offset, half, side, use_side, d, u, s_out):
    """N points against W rectangles (planes: ``half`` inf), walls first.

    A point beyond an edge (off the rectangle's extent) and off its plane takes
    the side ``sign(z)``; over the rectangle the stored side holds, ``d = side z``
    and ``u = side n``; elsewhere ``d`` is the Euclidean distance and ``u`` points
    from the rectangle's nearest point to the point.

    Args:
        p_W: (N, 3) points in W, m; axes, offset, half: as :func:`capsules_rectangles`.
        side: (W, N) stored side (+1, -1); ``use_side`` False: +1 everywhere.
        d, u, s_out: outputs (W, N), (W, N, 3) in W, (W, N).
    """
    W, N = axes.shape[0], p_W.shape[0]
    for w in range(W):
        h1, h2 = half[w, 0], half[w, 1]
        for k in range(N):
            e0 = axes[w, 0, 0] * p_W[k, 0] + axes[w, 0, 1] * p_W[k, 1] + axes[w, 0, 2] * p_W[k, 2] - offset[w, 0]
            e1 = axes[w, 1, 0] * p_W[k, 0] + axes[w, 1, 1] * p_W[k, 1] + axes[w, 1, 2] * p_W[k, 2] - offset[w, 1]
            z = axes[w, 2, 0] * p_W[k, 0] + axes[w, 2, 1] * p_W[k, 1] + axes[w, 2, 2] * p_W[k, 2] - offset[w, 2]
            ds, dt = e0 - _clip(e0, h1), e1 - _clip(e1, h2)
            dist = math.sqrt(ds * ds + dt * dt + z * z)
            beyond = ds != 0.0 or dt != 0.0
            s = side[w, k] if use_side else 1.0
            if beyond and z != 0.0:
                s = 1.0 if z > 0.0 else -1.0
            if not beyond or dist == 0.0:
                d[w, k] = s * z
                c0, c1, c2 = ds, dt, s
            else:
                d[w, k] = dist
                c0, c1, c2 = ds / dist, dt / dist, z / dist
            for c in range(3):
                u[w, k, c] = c0 * axes[w, 0, c] + c1 * axes[w, 1, c] + c2 * axes[w, 2, c]
            s_out[w, k] = s


@njit
def _sphere_point(qx, qy, qz, c, R, out):
    ox, oy, oz = qx - c[0], qy - c[1], qz - c[2]
    dist = math.sqrt(ox * ox + oy * oy + oz * oz)
    if dist == 0.0:
        out[0], out[1], out[2], out[3] = -R, 0.0, 0.0, 1.0
    else:
        out[0], out[1], out[2], out[3] = dist - R, ox / dist, oy / dist, oz / dist


@njit
def capsules_spheres(a_W, b_W, radius, centers, radii, d, p, u):
    """K capsules against S keep-out spheres (``centers`` (S, 3), ``radii`` (S,)): d (S, K), p, u (S, K, 3)."""
    out = np.empty(4)
    for w in range(centers.shape[0]):
        c = centers[w]
        for k in range(a_W.shape[0]):
            e0, e1, e2 = b_W[k, 0] - a_W[k, 0], b_W[k, 1] - a_W[k, 1], b_W[k, 2] - a_W[k, 2]
            L2 = e0 * e0 + e1 * e1 + e2 * e2
            lam = ((c[0] - a_W[k, 0]) * e0 + (c[1] - a_W[k, 1]) * e1 + (c[2] - a_W[k, 2]) * e2) / (
                L2 if L2 > 0.0 else 1.0
            )
            lam = min(max(lam, 0.0), 1.0)
            qx, qy, qz = a_W[k, 0] + lam * e0, a_W[k, 1] + lam * e1, a_W[k, 2] + lam * e2
            _sphere_point(qx, qy, qz, c, radii[w], out)
            r = radius[k]
            d[w, k] = out[0] - r
            u[w, k, 0], u[w, k, 1], u[w, k, 2] = out[1], out[2], out[3]
            p[w, k, 0], p[w, k, 1], p[w, k, 2] = qx - r * out[1], qy - r * out[2], qz - r * out[3]


@njit
def points_spheres(p_W, centers, radii, d, u):
    """N points against S keep-out spheres: d (S, N), u (S, N, 3)."""
    out = np.empty(4)
    for w in range(centers.shape[0]):
        for k in range(p_W.shape[0]):
            _sphere_point(p_W[k, 0], p_W[k, 1], p_W[k, 2], centers[w], radii[w], out)
            d[w, k] = out[0]
            u[w, k, 0], u[w, k, 1], u[w, k, 2] = out[1], out[2], out[3]


#: Below this |J^T u| (N m per N) the joints cannot move the point along u: nothing to brake.
_BRAKE_MIN_LEVER = 1e-6


@njit
def _pair_brake(joint_axes, i, px, py, pz, ux, uy, uz, v, s, share, onset, effort, Minv, g):
    """The brake's force along u (N, >= 0) on a point of link i at p, s (m, > 0) to go, joint velocities v.

    The approach speed is taken as ``g . v`` with the same ``g = J^T u`` as the effective mass and
    ``F_drive``, so that ``T_u <= v^T M v / 2`` holds to round-off and the force stays bounded where
    ``g`` is nearly zero (a point on a joint axis, a direction the joints barely move it along).
    """
    cx, cy, cz = py * uz - pz * uy, pz * ux - px * uz, px * uy - py * ux  # p x u
    f_drive = np.inf
    g2 = 0.0
    vu = 0.0
    for j in range(i + 1):
        gj = (
            joint_axes[0, j] * cx
            + joint_axes[1, j] * cy
            + joint_axes[2, j] * cz
            + joint_axes[3, j] * ux
            + joint_axes[4, j] * uy
            + joint_axes[5, j] * uz
        )
        g[j] = gj
        g2 += gj * gj
        vu += gj * v[j]
        if gj != 0.0:
            f_drive = min(f_drive, effort[j] / abs(gj))
    if not (vu < 0.0 and g2 > _BRAKE_MIN_LEVER * _BRAKE_MIN_LEVER):
        return 0.0
    inv_mu = 0.0
    for j in range(i + 1):
        row = 0.0
        for k in range(i + 1):
            row += Minv[j, k] * g[k]
        inv_mu += g[j] * row
    if not (inv_mu > 0.0 and f_drive < np.inf):
        return 0.0
    fb = brake_size(0.5 * vu * vu / inv_mu, s, share * f_drive, onset)
    return fb if fb < f_drive else f_drive


@njit
def pair_field(
    d, u, p, mask, link, x, l, gamma, d_min, c_zone, joint_axes, v, sig, forces, torque, brake, onset, effort, Minv
):
    """Eqs. 19-20 and zone damping on every (wall, row) pair; forces per row and the joint torques.

    Args:
        d: (W, R) signed distances, m; u: (W, R, 3) unit directions in W; p: (W, R, 3) where each
            pair's force acts, m.
        mask: (W, R) bool, whether the pair acts; link: (R,) zero-based link index of each row.
        x, l: (W,) activation distance (m) and stiffness (N/m, the stiffness scale already applied);
            gamma, d_min: eq. 19's exponent and the saturation distance (m).
        c_zone: zone damping, N s/m (0: off); joint_axes: (6, n) Pluecker coordinates of the joint
            axes in W (``KinematicsData.joint_axes``); v: (n,) joint velocities, rad/s.
        sig (W, R), forces (R, 3) (N, in W, summed over walls) and torque (n,) (N m) are outputs.
        brake: the speed-aware brake's share rho of the drives' force along u (0: off); onset: the
            fraction r at which it starts; effort: (n,) effort limits, N m; Minv: (n, n) the inverse
            of the mass matrix (both read only with ``brake > 0``).

    The brake (``terms/wall_fields.py`` says why): for a pair whose point approaches the wall
    (``v_u = g . v < 0``), with ``g = J_P^T u`` (the joints' torque per newton along u),
    ``F_drive = min_j effort_j / |g_j|``, ``m_u = 1 / (g^T M^-1 g)``, ``T_u = m_u v_u^2 / 2`` and
    ``s = max(d - d_min, d_min)``: ``r = T_u / (rho F_drive s)`` and the force ``rho F_drive r w(r)``
    along u, at most ``F_drive``.
    """
    W, R = d.shape
    n = joint_axes.shape[1]
    # Twist [w; v at Wo] of each link: the sum over the joints that move it.
    twist = np.zeros((n, 6))
    g = np.zeros(n)
    if c_zone > 0.0:
        acc = np.zeros(6)
        for j in range(n):
            for c in range(6):
                acc[c] += joint_axes[c, j] * v[j]
                twist[j, c] = acc[c]
    wrench = np.zeros((n, 6))  # per link, about Wo: [sum p x f; sum f]
    forces[:, :] = 0.0
    for w in range(W):
        xw, inv_x, lw = x[w], 1.0 / x[w], l[w]
        for r in range(R):
            if not mask[w, r]:
                sig[w, r] = 0.0
                continue
            dw = d[w, r]
            d_eff = min(max(dw, d_min), xw)
            s = (1.0 / d_eff - inv_x) ** gamma / gamma
            sig[w, r] = s
            mag = lw * d_eff * s
            ux, uy, uz = u[w, r, 0], u[w, r, 1], u[w, r, 2]
            px, py, pz = p[w, r, 0], p[w, r, 1], p[w, r, 2]
            i = link[r]
            if c_zone > 0.0 and dw < xw:
                t = twist[i]
                vx = t[1] * pz - t[2] * py + t[3]
                vy = t[2] * px - t[0] * pz + t[4]
                vz = t[0] * py - t[1] * px + t[5]
                vu = ux * vx + uy * vy + uz * vz
                if vu < 0.0:
                    z = min(max(2.0 * (xw - dw) / xw, 0.0), 1.0)
                    mag += -c_zone * (z * z * (3.0 - 2.0 * z)) * vu
            if brake > 0.0:
                s_go = max(dw - d_min, d_min)  # held at d_min or more: continuous in v at and past d_min
                mag += _pair_brake(joint_axes, i, px, py, pz, ux, uy, uz, v, s_go, brake, onset, effort, Minv, g)
            if mag == 0.0:
                continue
            fx, fy, fz = ux * mag, uy * mag, uz * mag
            forces[r, 0] += fx
            forces[r, 1] += fy
            forces[r, 2] += fz
            wrench[i, 0] += py * fz - pz * fy
            wrench[i, 1] += pz * fx - px * fz
            wrench[i, 2] += px * fy - py * fx
            wrench[i, 3] += fx
            wrench[i, 4] += fy
            wrench[i, 5] += fz
    # tau_j = axis_j . (sum of the wrenches on links j..n-1).
    acc = np.zeros(6)
    for j in range(n - 1, -1, -1):
        tj = 0.0
        for c in range(6):
            acc[c] += wrench[j, c]
            tj += joint_axes[c, j] * acc[c]
        torque[j] = tj


@njit
def _binomial_terms(a, terms, out):
    """Generalised binomial coefficients C(a, k), k = 0 .. terms-1, into ``out``."""
    out[0] = 1.0
    for k in range(1, terms):
        out[k] = out[k - 1] * (a - (k - 1)) / k


@njit
def _field_integral(t0, gamma, terms, c_up, c_low):
    """``G(t0)`` of ``constraints.potential._field_integral`` for one ``t0`` in (0, 1] (the same series)."""
    _binomial_terms(1.0 - gamma, terms, c_up)

    def upper(s):
        total = 0.0
        for k in range(terms):
            e = gamma + k + 1.0
            total += c_up[k] * (1.0 if k % 2 == 0 else -1.0) / e * s**e
        return total

    if t0 >= 0.5:
        return upper(1.0 - t0)
    total = upper(0.5)
    m = round(gamma)
    if abs(gamma - m) < 1e-12:
        mi = int(m)
        _binomial_terms(float(mi), mi + 1, c_low)
        for j in range(mi + 1):
            p = j + 2 - mi
            part = (math.log(0.5) - math.log(t0)) if p == 0 else (0.5**p - t0**p) / p
            total += c_low[j] * (1.0 if j % 2 == 0 else -1.0) * part
    else:
        _binomial_terms(gamma, terms, c_low)
        for k in range(terms):
            p = k + 2.0 - gamma
            total += c_low[k] * (1.0 if k % 2 == 0 else -1.0) / p * (0.5**p - t0**p)
    return total


@njit
def walls_potential(d, mask, x, l, gamma, d_min, terms):
    """V_walls: the sum over acting pairs of ``constraints.potential.wall_potential`` (J).

    Args:
        d: (P, W) signed distances, m; mask: (P, W) bool, the pairs that act; x, l: (W,)
            activation distances (m) and stiffnesses (N/m); gamma, d_min: eq. 19's exponent and
            saturation distance (m); terms: the series' length (``potential.SERIES_TERMS``).
    """
    c_up = np.empty(terms)
    c_low = np.empty(max(terms, int(abs(gamma)) + 2))
    total = 0.0
    P, W = d.shape
    for i in range(P):
        for w in range(W):
            if not mask[i, w] or d[i, w] >= x[w]:
                continue
            xw = x[w]
            d_eff = min(max(d[i, w], d_min), xw)
            v = l[w] / gamma * xw ** (2.0 - gamma) * _field_integral(d_eff / xw, gamma, terms, c_up, c_low)
            f_min = l[w] * d_min * (1.0 / d_min - 1.0 / xw) ** gamma / gamma
            total += v + f_min * max(d_min - d[i, w], 0.0)
    return total
