"""The terms of eq. (2), each a LeafSystem with its own module, and their registry.

``TERMS`` lists them in the order of eq. (2); ``EnergyAwareController`` is built
from it (``terms/base.py`` says what a ``Term`` declares), and the exported
outputs, ``logs.SIGNALS`` and the overview's torque panel follow from it.
Adding a term is its own module plus one line here (docs/dev/terms.md).
"""

from importlib import import_module

from drake_energy_ctrl.control.terms.base import SAME, Signal, Term


def _term(module: str) -> Term:
    """The ``TERM`` that ``drake_energy_ctrl.control.terms.<module>`` declares."""
    return import_module(f"{__name__}.{module}").TERM


#: The systems of eq. (2), in order: the sum adds their torques in this order, with their signs.
TERMS: tuple[Term, ...] = (
    _term("motion_spring"),  # + tau_motion (eqs. 4-9, 11), reads lambda
    _term("energy_scaler"),  # lambda, T, E_total (eqs. 10-12); no torque
    _term("damping_injector"),  # - tau_damping (eqs. 13-15), reads tau_motion
    _term("wall_fields"),  # + tau_walls (eqs. 16-22)
    _term("joint_limit_field"),  # + tau_jla (eqs. 23-24)
    _term("compensation"),  # + tau_coriolis (gravity is added by the controller when asked)
    _term("bias_torque"),  # + tau_bias, a constant (off by default)
)

#: The torque terms alone, in the order of the sum.
TORQUE_TERMS: tuple[Term, ...] = tuple(t for t in TERMS if t.name is not None)

__all__ = ["SAME", "Signal", "TERMS", "TORQUE_TERMS", "Term"]
