"""Damping injection beta (eqs. 13-15).

With the scaled spring torque tau_motion and the initial damping B::

    P_motion = tau_motion^T v - v^T B v                              (eq. 13)
    beta = 1                                      if P_motion <= P_max
         = (tau_motion^T v - P_max) / (v^T B v)   otherwise (beta > 1)  (eq. 15)
    tau_damping = beta B v                                           (eq. 14)

so the power the spring injects, net of damping, never exceeds P_max.  The
term enters eq. (2) with a minus sign (``tau_control = tau_motion -
tau_damping``, eq. 3).  When ``v^T B v`` is below a tiny threshold the robot is
at rest and beta stays 1.

Two forms (``controller.damping_injection`` of a scenario):

- ``printed``: eq. (15) as the paper prints it.  With a large spring torque and a
  slow arm beta grows like ``|tau_motion| / |v|`` and ``beta B v`` is about
  ``(tau_motion . v_hat - P_max / |v|) v_hat``: a torque of the spring's size whose
  direction follows the velocity's, which a sampled loop turns into steps of
  several N m per tick near rest.  The paper's reproductions (``diagrams/paper/``)
  keep it.
- ``bounded`` (the shipped controller): the same beta capped so that the sampled
  damper stays well inside the zero-order-hold bound ``h lambda_max(M^-1 D) < 1``
  (``kernels/damping.py``)::

      beta_max(q) = kappa / (h lambda_max(M(q)^-1 B))            kappa = 0.5
      beta        = min(beta_printed, max(1, beta_max))

  with h the controller period.  Then ``beta B v`` is Lipschitz in v (constant
  ``beta_max ||B||``) and goes to zero with v.  Where the cap binds, the motion
  power exceeds P_max by ``P_excess`` (logged with ``beta_printed`` and
  ``beta_max``); ``power_excess_energy`` integrates it over a run.
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_energy_ctrl.kernels import damping as kernel
from drake_energy_ctrl.control.terms.base import Signal, Term, port_scale
from drake_energy_ctrl.common.validation import ConfigError, check_choice, check_positive, check_positive_definite

#: Below this v^T B v (W) the robot is considered at rest: beta stays 1.
MIN_DAMPING_POWER = kernel.MIN_DAMPING_POWER

#: The forms of the damping injection: eq. (15) as printed, or capped by the sampled-damper bound.
DAMPING_INJECTIONS = ("bounded", "printed")

#: kappa of the cap beta_max = kappa / (h lambda_max(M^-1 B)): a margin under the no-alternation bound 1.
DAMPING_KAPPA = 0.5


def damping_scale(tau_motion: np.ndarray, v: np.ndarray, B: np.ndarray, P_max: float, Bv: np.ndarray | None = None):
    """(beta, P_motion) of eqs. (13) and (15); ``Bv`` is ``B @ v`` if the caller has it."""
    P_spring = float(tau_motion @ v)
    P_damp = float(v @ (B @ v if Bv is None else Bv))
    P_motion = P_spring - P_damp
    if P_motion <= P_max or P_damp < MIN_DAMPING_POWER:
        return 1.0, P_motion
    return (P_spring - P_max) / P_damp, P_motion


def bounded_damping_scale(
    tau_motion: np.ndarray,
    v: np.ndarray,
    B: np.ndarray,
    M: np.ndarray,
    P_max: float,
    period: float,
    kappa: float = DAMPING_KAPPA,
):
    """``(beta, P_motion, beta_printed, beta_max, P_excess, B v)`` of the bounded form (module docstring), compiled."""
    return kernel.bounded_scale(
        np.ascontiguousarray(tau_motion, dtype=float),
        np.ascontiguousarray(v, dtype=float),
        np.ascontiguousarray(B, dtype=float),
        np.ascontiguousarray(M, dtype=float),
        float(P_max),
        float(period),
        float(kappa),
    )


class DampingInjector(LeafSystem):
    """The damping term beta B v of eq. (14), as printed or bounded (module docstring).

    .. pydrake_system::

        name: DampingInjector
        input_ports:
        - kinematics
        - tau_motion
        - P_max_scale (optional)
        output_ports:
        - torque
        - beta
        - P_motion
        - beta_printed
        - beta_max
        - P_excess

    ``tau_motion`` (n): the scaled spring torque, N m.  ``P_max_scale`` (1,
    optional): a factor on P_max clamped to [0, 1] (unconnected: P_max).  ``torque`` (n):
    tau_damping = beta B v, N m (subtracted in eq. 2); ``beta`` (1): the beta applied;
    ``P_motion`` (1): eq. (13), W; ``beta_printed`` (1): eq. (15)'s beta;
    ``beta_max`` (1): the cap kappa / (h lambda_max(M^-1 B)) (``printed``: reported, not applied; 0
    without a period);
    ``P_excess`` (1): the motion power above P_max left where the cap binds, W (``printed``: 0).

    Args:
        B: initial damping, n x n symmetric positive definite, N m s/rad.
        P_max: power threshold, W (> 0).
        mode: ``"printed"`` (eq. 15) or ``"bounded"`` (capped; needs ``period``).
        period: the controller period h, s (the tick of the loop that applies the command).
        kappa: the cap's margin, in (0, 1].
    """

    def __init__(
        self, B, P_max: float, mode: str = "printed", period: float | None = None, kappa: float = DAMPING_KAPPA
    ):
        super().__init__()
        B = np.asarray(B, dtype=float)
        n = B.shape[0] if B.ndim == 2 else 0
        self._B = check_positive_definite("controller.B", B, size=n)
        self._P_max = check_positive("controller.P_max", P_max)
        check_choice("controller.damping_injection", mode, DAMPING_INJECTIONS)
        self._mode = mode
        if mode == "bounded":
            if period is None:
                raise ConfigError("controller.damping_injection: bounded needs the controller period")
            self._period = check_positive("controller period", period)
            self._kappa = check_positive("damping kappa", kappa)
            if self._kappa > 1.0:
                raise ConfigError(f"damping kappa: must be at most 1 (the no-alternation bound), got {kappa!r}")
        else:  # the cap is only reported (beta_max), never applied
            self._period = None if period is None else check_positive("controller period", period)
            self._kappa = kappa
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self._tau = self.DeclareVectorInputPort("tau_motion", n)
        self._P_max_scale = self.DeclareVectorInputPort("P_max_scale", 1)
        inputs = {self._kin.ticket(), self._tau.ticket(), self._P_max_scale.ticket()}
        # torque (the control loop's output) is computed directly; beta and P_motion, read only by
        # loggers, share one cache entry, so a logged step computes the scale twice instead of three times.
        self._scalars = self.DeclareCacheEntry(
            "damping_scalars",
            ValueProducer(allocate=lambda: AbstractValue.Make((1.0, 0.0, 1.0, 0.0, 0.0)), calc=self._calc_scalars),
            prerequisites_of_calc=inputs,
        )
        scalars = {self._scalars.ticket()}
        self.DeclareVectorOutputPort("torque", n, self._calc_torque, prerequisites_of_calc=inputs)
        for k, name in enumerate(("beta", "P_motion", "beta_printed", "beta_max", "P_excess")):
            self.DeclareVectorOutputPort(
                name,
                1,
                lambda context, output, k=k: output.SetAtIndex(0, self._scalars.Eval(context)[k]),
                prerequisites_of_calc=scalars,
            )

    @property
    def mode(self) -> str:
        """``"printed"`` or ``"bounded"``."""
        return self._mode

    @property
    def period(self) -> float | None:
        """The controller period h the cap is computed for, s."""
        return self._period

    def beta_max(self, M: np.ndarray) -> float:
        """The cap kappa / (h lambda_max(M^-1 B)) at mass matrix ``M`` (0 without a period)."""
        if self._period is None:
            return 0.0
        return self._kappa / (self._period * kernel.lambda_max(np.ascontiguousarray(M, dtype=float), self._B))

    def full_scale(
        self,
        v: np.ndarray,
        tau_motion: np.ndarray,
        P_max_scale: float = 1.0,
        M: np.ndarray | None = None,
        report: bool = True,
    ):
        """``((beta, P_motion, beta_printed, beta_max, P_excess), B v)``; ``M`` (the mass matrix) for ``bounded``.

        ``report`` False: ``printed`` skips the cap it only reports (the torque path).
        """
        P_max = P_max_scale * self._P_max
        if self._mode == "printed":
            Bv = self._B @ v
            beta, P_motion = damping_scale(tau_motion, v, self._B, P_max, Bv)
            cap = self.beta_max(M) if M is not None and report else 0.0
            return (beta, P_motion, beta, cap, 0.0), Bv
        if M is None:
            raise ValueError("the bounded damping injection needs the mass matrix M")
        beta, P_motion, printed, cap, excess, Bv = bounded_damping_scale(
            tau_motion, v, self._B, M, P_max, self._period, self._kappa
        )
        return (beta, P_motion, printed, cap, excess), Bv

    def scale(self, v: np.ndarray, tau_motion: np.ndarray, P_max_scale: float = 1.0, M: np.ndarray | None = None):
        """((beta, P_motion), B v) at joint velocities ``v`` and spring torque ``tau_motion``."""
        scalars, Bv = self.full_scale(v, tau_motion, P_max_scale, M)
        return scalars[:2], Bv

    def _scale(self, context, report: bool = True):
        kin = self._kin.Eval(context)
        return self.full_scale(kin.v, self._tau.Eval(context), port_scale(self._P_max_scale, context), kin.M, report)

    def _calc_scalars(self, context, value):
        value.set_value(self._scale(context)[0])

    def _calc_torque(self, context, output):
        scalars, Bv = self._scale(context, report=False)
        output.SetFromVector(scalars[0] * Bv)


def power_excess_energy(time, P_excess) -> float:
    """The energy the motion power put above P_max where the bound held beta under eq. (15): the integral of
    ``P_excess`` over the run (samples held over their interval, as the controller holds its command), J."""
    t = np.asarray(time, dtype=float).ravel()
    p = np.asarray(P_excess, dtype=float).ravel()
    if len(t) < 2:
        return 0.0
    return float(np.sum(p[:-1] * np.diff(t)))


def damping_torque(damping: DampingInjector, kin, inputs) -> np.ndarray:
    """tau_damping = beta B v (eq. 14) without ports: ``inputs`` holds ``tau_motion``."""
    (beta, _), Bv = damping.scale(kin.v, inputs["tau_motion"], M=kin.M)
    return beta * Bv


TERM = Term(
    key="damping",
    system_name="damping_injector",
    make=lambda params, n: DampingInjector(params.B, params.P_max, params.damping_injection, params.controller_period),
    name="tau_damping",
    sign=-1.0,
    inputs={"tau_motion": "spring.torque"},
    signals=(
        Signal("beta", "beta"),
        Signal("P_motion", "P_motion"),
        Signal("beta_printed", "beta_printed"),
        Signal("beta_max", "beta_max"),
        Signal("P_excess", "P_excess"),
    ),
    kernel=damping_torque,
    optional_inputs=("P_max_scale",),
)
