"""A solid cylinder the robot must stay out of: ``shape: !Cylinder {center, axis or rpy, radius, length}``.

In the cylinder's frame C (origin at its ``center``, z along its axis), a
point at local coordinates ``(x, y, z)`` has radial distance
``rho = |(x, y)|`` and::

    q_r = rho - radius,   q_z = |z| - length / 2
    d = |(max(q_r, 0), max(q_z, 0))|   outside   (side, cap faces, or rim circles)
    d = max(q_r, q_z)                  inside    (minus the depth below the nearer surface)

and ``u`` the gradient of ``d`` (radially out from the axis on the side, along
the axis over a cap, from the nearest rim point beyond the rim).  As for every
convex solid, ``d`` is continuous and 1-Lipschitz everywhere and ``u`` is
continuous outside, round the rims included, so the field of eqs. 17-20 on
``d`` has no jump.  On the axis itself (inside, where the radial direction is
undefined) the radial direction is taken as the frame's x axis.  Capsules are
measured by ``solid.SolidWall.capsule_distance``: every kink of ``d`` along
the capsule's axis line is in closed form (``|z| = length / 2``,
``rho = radius``, side and cap equally deep, the closest approach to the
axis), so is the stationary point of the side, and the one piece left, beyond
a rim (the distance to a circle), is searched by safeguarded Newton steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from drake_energy_ctrl.constraints.solid import SolidWall, finite_point, frame_with_z, rotation_from_rpy
from drake_energy_ctrl.common.validation import ConfigError


class CylinderWall(SolidWall):
    """A keep-out cylinder of ``radius`` and ``length`` (m, > 0) centred at ``center``, its axis the z of ``R_WC``."""

    def __init__(self, center, R_WC, radius, length, name: str):
        w = f"wall {name!r}"
        c = finite_point(center, f"{w}: the centre")
        r, length_ = float(radius), float(length)
        if not np.isfinite(r) or r <= 0.0:
            raise ValueError(f"{w}: the radius must be a finite number > 0 m, got {radius!r}")
        if not np.isfinite(length_) or length_ <= 0.0:
            raise ValueError(f"{w}: the length must be a finite number > 0 m, got {length!r}")
        self._radius, self._length = r, length_
        super().__init__(name, c, R_WC)

    @property
    def radius(self) -> float:
        return self._radius

    @property
    def length(self) -> float:
        return self._length

    @property
    def axis(self) -> np.ndarray:
        """The unit axis in W."""
        return self.R_WC[:, 2]

    def _segment_candidates(self, a, v):
        """The kinks of ``sdf`` along the lines, and the closest approach to the axis (module docstring)."""
        half, R = 0.5 * self._length, self._radius
        caps = (np.array([half, -half])[None, :] - a[:, 2:3]) / v[:, 2:3]  # |z| = L/2
        w0, w1 = a[:, :2], v[:, :2]
        A, B, C = np.sum(w1 * w1, axis=1), np.sum(w0 * w1, axis=1), np.sum(w0 * w0, axis=1)
        axis = -B / A  # nearest the axis (and where rho = 0 if it crosses it)
        out = [caps, axis[:, None], _roots(A, 2 * B, C - R * R)]  # rho = R
        for sign in (1.0, -1.0):  # inside, side and cap equally near: rho = sign z - L/2 + R
            alpha, beta = sign * a[:, 2] - half + R, sign * v[:, 2]
            out.append(_roots(A - beta * beta, 2 * (B - alpha * beta), C - alpha * alpha))
        return np.concatenate(out, axis=1)

    _NEWTON_STEPS = 6

    def _search_piece(self, a, v, s, best):
        """The minimiser beyond a rim: safeguarded Newton on the squared distance to that rim circle.

        Beyond a rim (``rho > radius``, ``|z| > length / 2``) ``d`` is the
        distance to the rim circle, ``g = (rho - radius)^2 + (z - z_rim)^2``
        its square, smooth and convex there.  Newton's steps on ``g'`` are kept
        inside the bracket between the candidates round the best one, which
        shrinks with the sign of ``g'`` (bisection where a step would leave it).
        Elsewhere the best candidate is already the minimiser, and this extra
        point (judged by ``sdf`` with the others) changes nothing.
        """
        K = len(a)
        rows = np.arange(K)
        s_best = s[rows, best]
        below = np.maximum(np.where(s < s_best[:, None], s, -np.inf).max(axis=1), 0.0)
        above = np.minimum(np.where(s > s_best[:, None], s, np.inf).min(axis=1), 1.0)
        left = self._slope(a, v, s_best) > 0.0  # the side of the best candidate the minimiser is on
        lo, hi = np.where(left, below, s_best), np.where(left, s_best, above)
        z_rim = np.where(a[:, 2] + s_best * v[:, 2] >= 0.0, 0.5, -0.5) * self._length
        ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
        vx, vy, vz = v[:, 0], v[:, 1], v[:, 2]
        A, R = vx * vx + vy * vy, self._radius
        x = 0.5 * (lo + hi)
        for _ in range(self._NEWTON_STEPS):
            wx, wy = ax + x * vx, ay + x * vy
            rho = np.sqrt(wx * wx + wy * wy) + 1e-300
            drho = (wx * vx + wy * vy) / rho
            dz = az + x * vz - z_rim
            g1 = (rho - R) * drho + dz * vz
            g2 = drho * drho + (rho - R) * (A - drho * drho) / rho + vz * vz
            rising = g1 > 0.0
            hi = np.where(rising, x, hi)
            lo = np.where(rising, lo, x)
            step = x - g1 / g2
            x = np.where((step >= lo) & (step <= hi), step, 0.5 * (lo + hi))  # g2 <= 0 or NaN: bisect
        return x[:, None]

    def _sdf_value(self, x):
        q_r = np.sqrt(x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]) - self._radius
        q_z = np.abs(x[..., 2]) - 0.5 * self._length
        out_r, out_z = np.maximum(q_r, 0.0), np.maximum(q_z, 0.0)
        out = np.sqrt(out_r * out_r + out_z * out_z)
        return np.where(out > 0.0, out, np.maximum(q_r, q_z))

    def _sdf(self, x):
        radial = x[..., :2]
        rho = np.sqrt(np.sum(radial * radial, axis=-1))
        on_axis = rho == 0.0
        e = np.where(on_axis[..., None], (1.0, 0.0), radial / np.where(on_axis, 1.0, rho)[..., None])
        sz = np.where(x[..., 2] >= 0.0, 1.0, -1.0)
        q_r = rho - self._radius
        q_z = np.abs(x[..., 2]) - 0.5 * self._length
        out_r, out_z = np.maximum(q_r, 0.0), np.maximum(q_z, 0.0)
        out = np.sqrt(out_r * out_r + out_z * out_z)
        outside = out > 0.0
        radial_face = q_r >= q_z
        safe = np.where(outside, out, 1.0)
        g_r = np.where(outside, out_r / safe, radial_face * 1.0)
        g_z = np.where(outside, out_z / safe, (~radial_face) * 1.0) * sz
        g = np.concatenate([g_r[..., None] * e, g_z[..., None]], axis=-1)
        return np.where(outside, out, np.maximum(q_r, q_z)), g


def _roots(A, B, C) -> np.ndarray:
    """Both real roots (K, 2) of ``A s^2 + B s + C`` (NaN where there are none; the linear root if A = 0)."""
    disc = np.sqrt(np.where(B * B - 4 * A * C >= 0.0, B * B - 4 * A * C, np.nan))
    linear = A == 0.0
    safe = np.where(linear, 1.0, 2 * A)
    r1 = np.where(linear, -C / B, (-B - disc) / safe)
    r2 = np.where(linear, -C / B, (-B + disc) / safe)
    return np.stack([r1, r2], axis=1)


@dataclass
class Cylinder:
    """A keep-out cylinder: a scenario's ``shape: !Cylinder {center, axis, radius, length}``.

    ``center``: its centre in W, m; ``axis``: the direction of its axis in W
    (any nonzero length) or else ``rpy``: roll, pitch, yaw (rad) of a frame
    whose z is the axis (neither: the axis is W's z); ``radius`` and
    ``length`` (along the axis), m.
    """

    center: list[float] = field(default_factory=list)
    axis: Optional[list[float]] = None
    rpy: Optional[list[float]] = None
    radius: float = 0.0
    length: float = 0.0

    def validate(self, name: str = "wall") -> None:
        """Raise ``ConfigError`` naming ``center``, ``axis``, ``rpy``, ``radius`` or ``length``."""
        try:
            self.build(name)
        except ValueError as e:
            raise ConfigError(f"{_field_of(str(e))}: {e}") from None

    def build(self, name: str) -> CylinderWall:
        """The wall (``CylinderWall``); ``ValueError`` naming the wall if a field is wrong."""
        w = f"wall {name!r}"
        if self.axis is not None and self.rpy is not None:
            raise ValueError(f"{w}: give the axis or rpy, not both")
        if self.rpy is not None:
            R = rotation_from_rpy(self.rpy, w)
        else:
            R = frame_with_z([0.0, 0.0, 1.0] if self.axis is None else self.axis, w)
        return CylinderWall(self.center, R, self.radius, self.length, name)


def _field_of(message: str) -> str:
    for name in ("axis", "rpy", "radius", "length"):
        if name in message:
            return name
    return "center"
