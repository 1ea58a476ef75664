"""The safety envelope: what the walls' and joint limits' fields can stop, from the plant and the fields' parameters.

The controller's own motion carries at most E_max of energy (eqs. 10-12); people
add their work on top.  A wall or a joint limit holds only if its field (with
the brakes of ``terms/wall_fields.py`` and ``terms/joint_limit_field.py``) can
take that kinetic energy out before the limit.  This module states, for one start pose ``q0``:

Per wall (eqs. 16-22), at each link origin the wall acts on, with ``u`` the
wall's repelling direction there, the point's translational Jacobian ``J`` and
the effort limits ``tau_max``:

- ``F_drive = min_i tau_max,i / |(J^T u)_i|``: the largest force the drives can
  push the point with along ``u`` (the weakest of the wall's links);
- ``d_sat``: where the field's force ``sigma(d) l d`` (eq. 20) reaches ``F_drive``
  (``d_min`` if it never does);
- the field alone: ``E_field = integral from d_min to x of min(sigma(d) l d, F_drive) dd``,
  the kinetic energy the field takes out between its activation distance and ``d_min``;
- with the brake (share rho): ``E_stop = max(E_field, rho F_drive (x - d_min))`` from the
  zone's edge (the brake starts earlier for faster points, as the joints' does);
- ``v_stop = sqrt(2 E_stop / m_u)``, ``m_u = 1 / (u^T J M^-1 J^T u)``: the largest
  approach speed of the point along ``u`` it stops (a kinetic energy T moves the
  point along ``u`` at most at ``sqrt(2 T / m_u)``, so a wall with
  ``E_stop >= T`` stops any motion of energy T);
- a point the joints cannot move along ``u`` at q0 (``|J^T u| < 1e-6``, e.g. a link
  origin on joint 1's axis) cannot be driven into the wall and is left out; a wall
  none of whose points moves along ``u`` has every figure infinite (None in
  ``to_dict``).

Per joint limit (eqs. 23-24), with ``m_i = 1 / (M^-1)_ii``:

- the field alone: ``E_field,i = integral from dq_min to qJ of min(tau_JLA(d), tau_max,i) dd``;
- with the brake (share rho): ``E_stop,i = max(E_field,i, rho tau_max,i (qJ - dq_min))``
  at the zone's edge (the brake starts earlier for faster joints, so this is
  what it stops from the zone's edge; from a distance s it stops
  ``rho tau_max,i (s - dq_min)``);
- ``v_stop,i = sqrt(2 E_stop,i / m_i)``.

And for the whole: ``E_stop = min`` over walls and joint limits, and the work
people may add, ``W_people = E_stop - E_max``.  ``config/model_checks.py`` refuses
a scenario whose E_max exceeds a wall's or limit's ``E_stop``, or whose wall field
reaches the drives' force in the outer half of its zone (a stiffness that jumps
to saturation as soon as a link enters); ``docs/user/envelope.md`` says how to
read the figures.  The figures are the start pose's: M, J and u change with q.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

#: Samples of the distance integrals (log-spaced from d_min to x; the field is 1/d-steep near d_min).
_SAMPLES = 4001


def wall_force(d, x: float, l: float, gamma: float, d_min: float):
    """The field's force magnitude ``sigma(d) l d`` (eqs. 19-20) at distances ``d`` (held at d_min below it), N."""
    d = np.maximum(np.asarray(d, dtype=float), d_min)
    sigma = np.where(d <= x, (1.0 / gamma) * np.maximum(1.0 / d - 1.0 / x, 0.0) ** gamma, 0.0)
    return sigma * l * d


def joint_field_torque(d, q_activation: float, omega: float, dq_min: float):
    """eq. 23's torque magnitude ``Omega / d^2 (1/d - 1/qJ)`` at distances ``d`` from a limit (held below dq_min)."""
    d = np.maximum(np.asarray(d, dtype=float), dq_min)
    return np.where(d <= q_activation, omega / d**2 * np.maximum(1.0 / d - 1.0 / q_activation, 0.0), 0.0)


def _grid(low: float, high: float) -> np.ndarray:
    return np.geomspace(low, high, _SAMPLES)


def _integral(y, s) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(s)))


def absorbed_energy(force, low: float, high: float, cap: float) -> tuple[float, float]:
    """(energy taken out between ``high`` and ``low`` by ``min(force(d), cap)``, J; where force first reaches cap)."""
    s = _grid(low, high)
    f = force(s)
    E = _integral(np.minimum(f, cap), s)
    over = f >= cap
    d_sat = float(s[np.flatnonzero(over)[-1]]) if over.any() else float(low)
    return E, d_sat


def _finite_or_none(value):
    """``value`` with every non-finite float replaced by None, through dicts and lists."""
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


@dataclass
class WallEnvelope:
    name: str
    link: str  # the link whose origin is the weakest for this wall at q0
    F_drive_N: float
    F_field_max_N: float  # the field's force at d_min
    d_sat_m: float
    E_stop_J: float
    v_stop_m_s: float
    m_eff_kg: float
    activation_m: float
    E_field_J: float = 0.0  # the field alone (E_stop_J: with the brake)


@dataclass
class JointEnvelope:
    joint: int  # 1-based
    effort_Nm: float
    d_sat_rad: float  # where the field alone reaches the effort limit
    E_field_J: float
    E_stop_J: float
    v_stop_rad_s: float
    m_eff_kg_m2: float


@dataclass
class Envelope:
    """The figures of the module docstring for one start pose; ``summary()`` prints them, ``to_dict()`` stores them."""

    E_max_J: float
    walls: list[WallEnvelope] = field(default_factory=list)
    joints: list[JointEnvelope] = field(default_factory=list)
    braking: float = 0.0  # the joint-limit brake's share
    wall_braking: float = 0.0  # the wall brake's share

    @property
    def E_stop_J(self) -> float:
        """The smallest energy a wall or joint limit stops, J (inf with neither)."""
        values = [w.E_stop_J for w in self.walls] + [j.E_stop_J for j in self.joints]
        return float(min(values)) if values else float("inf")

    @property
    def W_people_J(self) -> float:
        """The external work people may add on top of E_max before a field may be overrun, J."""
        return self.E_stop_J - self.E_max_J

    def weakest(self) -> str:
        """Which wall or joint limit ``E_stop_J`` is."""
        items = [(w.E_stop_J, f"wall {w.name!r} ({w.link})") for w in self.walls]
        items += [(j.E_stop_J, f"joint {j.joint} limit") for j in self.joints]
        return min(items)[1] if items else "none"

    def to_dict(self) -> dict:
        """The figures as JSON-ready values (a non-finite figure, e.g. a wall nothing can reach, is None)."""
        return _finite_or_none(
            {
                "E_max_J": self.E_max_J,
                "E_stop_J": self.E_stop_J,
                "W_people_J": self.W_people_J,
                "weakest": self.weakest(),
                "braking": self.braking,
                "wall_braking": self.wall_braking,
                "walls": [asdict(w) for w in self.walls],
                "joints": [asdict(j) for j in self.joints],
            }
        )

    def summary(self) -> list[str]:
        """Lines for a person: the envelope, then each wall and joint limit."""
        lines = [
            f"envelope: the fields stop {self.E_stop_J:.3g} J (weakest: {self.weakest()}); E_max {self.E_max_J:g} J, "
            f"so people may add {self.W_people_J:.3g} J of work"
        ]
        for w in self.walls:
            lines.append(
                f"  wall {w.name}: stops {w.E_stop_J:.3g} J, {w.v_stop_m_s:.2f} m/s at {w.link} "
                f"(drives {w.F_drive_N:.0f} N, reached at {1e3 * w.d_sat_m:.1f} mm of "
                f"{1e3 * w.activation_m:.0f}; field alone {w.E_field_J:.3g} J)"
            )
        for j in self.joints:
            lines.append(
                f"  joint {j.joint} limits: stop {j.E_stop_J:.3g} J, {j.v_stop_rad_s:.2f} rad/s "
                f"(field alone {j.E_field_J:.3g} J)"
            )
        return lines


def joint_envelope(limits, effort, M, braking: float) -> list[JointEnvelope]:
    """Per joint, the lower and upper limits' figures (the weaker side), from ``JointLimitParameters`` and M."""
    if limits.omega == 0.0:
        return []
    inv = np.diag(np.linalg.inv(M))
    out = []
    for i in range(limits.num_joints):
        best = None
        for qa in (float(limits.q_activation_lower[i]), float(limits.q_activation_upper[i])):
            E_field, d_sat = absorbed_energy(
                lambda d, qa=qa: joint_field_torque(d, qa, limits.omega, limits.dq_min),
                limits.dq_min,
                qa,
                float(effort[i]),
            )
            E_stop = max(E_field, braking * float(effort[i]) * (qa - limits.dq_min))
            if best is None or E_stop < best[0]:
                best = (E_stop, E_field, d_sat)
        E_stop, E_field, d_sat = best
        m = 1.0 / float(inv[i])
        out.append(JointEnvelope(i + 1, float(effort[i]), d_sat, E_field, E_stop, float(np.sqrt(2 * E_stop / m)), m))
    return out


def wall_envelope(
    wall, link_indices, kin, effort, x: float, l: float, gamma: float, d_min: float, link_names, braking: float = 0.0
) -> WallEnvelope:
    """One wall's figures at the pose of ``kin`` (``KinematicsData``) over the links (0-based) it acts on."""
    idx = np.asarray(link_indices, dtype=int)
    p = kin.p_WL[idx]
    _, u = wall.distance_and_direction(p)
    J = kin.translational_jacobians(idx, p)  # (N, 3, n)
    Minv = np.linalg.inv(kin.M)
    F_field = float(wall_force(d_min, x, l, gamma, d_min))
    best = None
    for k in range(len(idx)):
        Ju = J[k].T @ u[k]  # (n,): the joint torques per newton along u
        with np.errstate(divide="ignore"):
            F_drive = float(np.min(np.where(np.abs(Ju) > 1e-12, effort / np.abs(Ju), np.inf)))
        m = 1.0 / float(Ju @ Minv @ Ju) if float(Ju @ Minv @ Ju) > 0 else np.inf
        if not (np.linalg.norm(Ju) >= 1e-6 and np.isfinite(F_drive) and np.isfinite(m)):
            continue  # the joints cannot move this point along u at q0 (as the brake's kernel): not at risk
        E_field, d_sat = absorbed_energy(lambda d: wall_force(d, x, l, gamma, d_min), d_min, x, F_drive)
        E = max(E_field, braking * F_drive * (x - d_min))
        v = float(np.sqrt(2 * E / m))
        if best is None or E < best.E_stop_J or (E == best.E_stop_J and v < best.v_stop_m_s):
            best = WallEnvelope(wall.name, link_names[idx[k]], F_drive, F_field, d_sat, E, v, m, x, E_field)
    if best is None:  # no point of the wall's links moves along u: nothing can reach it from q0
        best = WallEnvelope(wall.name, "none", np.inf, F_field, d_min, np.inf, np.inf, np.inf, x, np.inf)
    return best
