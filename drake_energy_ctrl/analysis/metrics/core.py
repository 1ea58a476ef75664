"""What every claim is made of: the ``Claim`` record, reading a run log, and small signal tools.

A claim answers one question of the paper for one run and returns a
:class:`Claim`.  A problem with the *log* (a missing key, NaN or inf in a
signal, no samples) raises :class:`LogProblem` inside the metric, which turns
it into a failed claim whose ``detail`` says what is wrong: a run that took
minutes still gets its ``metrics.json``.  A run that never got to test a
claim (no approach to a wall, cut before the release, never behind a wall)
raises :class:`NotExercised`, or its metric returns ``exercised=False``: the
claim is then neither passed nor failed but *not exercised* (``Claim.verdict``).  A problem with the *specification*
(an unknown parameter, a bound out of range) raises ``ValueError`` at once.

Joints are numbered 1-7 as in the paper (``joints: [2, 4, 6]``).  Lengths are
in m, angles in rad, times in s, energies in J.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Mapping

import numpy as np

#: Hysteresis of the reversal count for walls (m) and joint limits (rad).
WALL_HYSTERESIS = 1e-3
JOINT_HYSTERESIS = 1e-2

# The number of the first joint (the paper counts from 1) and the joint-number check live with the claim specs
# (re-exported here for metrics.robot).
from drake_energy_ctrl.config.claims import FIRST_JOINT  # noqa: E402, F401
from drake_energy_ctrl.config.claims import joint_indices as _joint_indices  # noqa: E402, F401


class LogProblem(Exception):
    """The log cannot support a claim (missing key, NaN, unknown name...).

    Metric functions turn it into a failed :class:`Claim`; it never escapes them.
    """


class NotExercised(LogProblem):
    """The run never tested the claim (nothing approached, the run ended too soon).

    Metric functions turn it into a :class:`Claim` that is not exercised (neither passed nor failed).
    """


#: The three verdicts of a claim, as ``metrics.json``, ``report.md`` and the console write them.
PASSED, FAILED, NOT_EXERCISED = "passed", "failed", "not exercised"
VERDICTS = (PASSED, FAILED, NOT_EXERCISED)


@dataclasses.dataclass
class Claim:
    """One claim of the paper, measured on one run.

    Attributes:
        name: short identifier, unique within a scenario (``"min_wall_distance"``).
        statement: the paper's claim in words, with the pass condition.
        value: the measured number (NaN when it could not be measured).
        bound: the number ``value`` is compared with.
        unit: unit of ``value`` and ``bound`` (``"m"``, ``"J/J"``, ``"s"``...).
        passed: whether the claim held (False when it was not exercised).
        detail: one or two sentences: where, when, why it failed.
        relation: how ``value`` is compared with ``bound`` (``">"``, ``">="``,
            ``"<="``); for summaries, not written to ``metrics.json``.
        data: machine-readable extras (intervals, per-approach counts) for plots
            and tests; not written to ``metrics.json``.
        exercised: whether the run tested the claim at all; False: the claim is
            neither passed nor failed (``verdict`` "not exercised").
    """

    name: str
    statement: str
    value: float
    bound: float
    unit: str
    passed: bool
    detail: str
    relation: str = "<="
    data: dict = dataclasses.field(default_factory=dict, repr=False)
    exercised: bool = True

    @property
    def verdict(self) -> str:
        """``"passed"``, ``"failed"`` or ``"not exercised"`` (the run never tested it)."""
        if not self.exercised:
            return NOT_EXERCISED
        return PASSED if self.passed else FAILED

    def to_dict(self) -> dict:
        """The claim as ``metrics.json`` stores it (non-finite numbers become null)."""
        return {
            "name": self.name,
            "statement": self.statement,
            "value": _json_number(self.value),
            "bound": _json_number(self.bound),
            "unit": self.unit,
            "passed": bool(self.passed and self.exercised),
            "verdict": self.verdict,
            "detail": self.detail,
        }


def _json_number(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


# ----------------------------------------------------------------------------
# Reading the log


def _signal(log: Mapping, key: str, ndim: int | None = None, *, finite: bool = True) -> np.ndarray:
    """``log[key]`` as a float array, or LogProblem saying what is wrong with it."""
    if key not in log:
        raise LogProblem(f"the log has no signal {key!r}")
    try:
        x = np.asarray(log[key], dtype=float)
    except (TypeError, ValueError) as exc:
        raise LogProblem(f"signal {key!r} is not numeric ({exc})") from None
    if ndim is not None and x.ndim != ndim:
        raise LogProblem(f"signal {key!r} has shape {x.shape}, expected {ndim} dimensions")
    if x.shape[0] == 0:
        raise LogProblem(f"signal {key!r} has no samples")
    if "time" in log and key != "time" and len(log["time"]) != x.shape[0]:
        raise LogProblem(f"signal {key!r} has {x.shape[0]} samples but time has {len(log['time'])}")
    if finite:
        _check_finite(log, key, x)
    return x


def _check_finite(log: Mapping, key: str, x: np.ndarray) -> np.ndarray:
    """LogProblem naming the first sample of ``x`` (a signal or a part of it) with NaN or inf."""
    bad = ~np.isfinite(x)
    if bad.any():
        rows = np.nonzero(bad.reshape(x.shape[0], -1).any(axis=1))[0]
        raise LogProblem(
            f"signal {key!r} has {rows.size} sample(s) with NaN or inf, the first at {_time_of(log, rows[0])}"
        )
    return x


def _time_of(log: Mapping, i: int) -> str:
    try:
        return f"t = {float(np.asarray(log['time'])[i]):.2f} s"
    except Exception:  # noqa: BLE001 - only used to word a message
        return f"sample {i}"


def _time(log: Mapping) -> np.ndarray:
    t = _signal(log, "time", 1)
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise LogProblem("time is not strictly increasing")
    return t


# ----------------------------------------------------------------------------
# Small tools on signals


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous runs of True in a 1-D mask as (start, stop) index pairs, stop exclusive."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    if m.size == 0:
        return []
    edges = np.diff(np.concatenate([[0], m, [0]]))
    return list(zip(np.nonzero(edges == 1)[0].tolist(), np.nonzero(edges == -1)[0].tolist()))


def reversal_indices(x: np.ndarray, h: float) -> list[int]:
    """Indices of the extrema where ``x`` reverses direction, with hysteresis h.

    A reversal is counted when the signal, having moved at least h in one
    direction, moves back by at least h from its extremum; the index returned is
    the extremum's.  Moves smaller than h (noise, slow creep) are not reversals.
    """
    if not h > 0:
        raise ValueError(f"the hysteresis h must be positive, got {h}")
    x = np.asarray(x, dtype=float)
    out: list[int] = []
    if x.size == 0:
        return out
    direction = 0  # 0 until the signal has first moved h away from its range so far
    lo = hi = x[0]
    ext, ext_i = x[0], 0
    for i in range(1, x.size):
        xi = x[i]
        if direction == 0:
            if xi - lo >= h:
                direction, ext, ext_i = 1, xi, i
            elif hi - xi >= h:
                direction, ext, ext_i = -1, xi, i
            else:
                lo, hi = min(lo, xi), max(hi, xi)
        elif direction > 0:
            if xi >= ext:
                ext, ext_i = xi, i
            elif ext - xi >= h:
                out.append(ext_i)
                direction, ext, ext_i = -1, xi, i
        else:
            if xi <= ext:
                ext, ext_i = xi, i
            elif xi - ext >= h:
                out.append(ext_i)
                direction, ext, ext_i = 1, xi, i
    return out


def desired_still_mask(log: Mapping, h: float, window: float = 0.5) -> np.ndarray:
    """True where the desired end-effector point moves less than h.

    A sample is still when the desired positions within ``window`` seconds
    centred on it span less than h (the diagonal of their bounding box).
    """
    if not h > 0 or not window >= 0:
        raise ValueError(f"h must be positive and window non-negative, got h={h}, window={window}")
    t = _time(log)
    pd = _signal(log, "ee_desired_position", 2)
    still = np.empty(t.size, dtype=bool)
    lo_idx = np.searchsorted(t, t - window / 2, side="left")
    hi_idx = np.searchsorted(t, t + window / 2, side="right")
    for i in range(t.size):
        seg = pd[lo_idx[i] : hi_idx[i]]
        still[i] = np.linalg.norm(seg.max(axis=0) - seg.min(axis=0)) < h
    return still


def _fmt_t(t: float) -> str:
    return f"{t:.2f} s"


def _guard(head: dict, body: Callable[[], dict]) -> Claim:
    """Run a metric body; a LogProblem becomes a failed claim with its message, NotExercised one not exercised."""
    try:
        result = body()
    except NotExercised as exc:
        return Claim(**head, value=math.nan, passed=False, detail=f"not exercised: {exc}", exercised=False)
    except LogProblem as exc:
        return Claim(**head, value=math.nan, passed=False, detail=f"not measured: {exc}")
    claim = Claim(**{**head, **result})
    if not claim.exercised:
        claim.passed = False
    return claim
