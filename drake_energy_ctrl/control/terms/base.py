"""What a term of eq. (2) declares, so that the controller can be built from a list of them.

``EnergyAwareController`` (``controller.py``) loops over ``terms.TERMS`` once, at
build time: for each ``Term`` it makes the system (``make``), connects the
shared ``RobotKinematics`` output to the system's ``kinematics`` input (if it has
one), makes the declared couplings (``inputs``), feeds the torque (``torque``
port) to the sum's input named ``name`` with ``sign``, and exports ``signals``.
Nothing of this runs per tick: the diagram it builds is the same as one wired by
hand.  ``logs.SIGNALS`` and the overview's torque panel follow from the same
list.  docs/dev/terms.md shows a term end to end
(``terms/bias_torque.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

#: ``Signal.log`` default: logged under the exported name.
SAME = "same"


@dataclass(frozen=True)
class Signal:
    """An output the controller exports (and the run log records).

    ``port``: an output port of the term's own system, or ``"key.port"`` for a
    port of another system of the controller (``"kinematics.ee_position"``).
    ``name``: the exported port name of ``EnergyAwareController``.  ``log``: the
    signal's name in the run log; ``SAME`` is ``name``, None: exported, not logged.
    """

    port: str
    name: str
    log: str | None = SAME

    @property
    def log_name(self) -> str | None:
        return self.name if self.log == SAME else self.log


@dataclass(frozen=True)
class Term:
    """One system of eq. (2): its torque's name and sign, its factory, couplings and logged signals.

    Attributes:
        key: the system's role, its key in ``EnergyAwareController.systems``
            and in ``"key.port"`` references (``"walls"``).
        system_name: the Drake system name in the diagram (``"wall_fields"``).
        make: ``make(params, num_joints) -> LeafSystem`` from the controller's
            ``ControllerParameters``.
        name: the torque's name (``"tau_walls"``): the sum's input, the exported
            output and the log signal; None for a system that adds no torque
            (the energy scaler).
        sign: +1 or -1, the torque's sign in eq. (2).
        torque: the system's output port carrying the torque.
        inputs: input port -> source: ``"key.port"`` of another system of the
            controller, or ``"X_WD"`` (the controller's desired-pose input, which
            follows the robot in manual guidance).  The ``kinematics`` input is
            connected without being listed.
        signals: the outputs exported for logging, in order (after every
            term's torque).
        enabled: ``enabled(params)``; a term that is off is not built and
            exports zero torque (so the log has the signal either way); only
            its torque may be logged.
        kernel: ``kernel(system, kin, inputs) -> torque``: the torque without
            ports, from the same numerical functions as the system's calc;
            ``inputs`` by input-port name (``tests/reference_controller.py``
            sums these).
        optional_inputs: input ports the controller exports under the same
            name and leaves unconnected (``viz.interactive`` drives them); an
            unconnected one gives the scenario's value exactly.
    """

    key: str
    system_name: str
    make: Callable[[Any, int], Any]
    name: str | None = None
    sign: float = 1.0
    torque: str = "torque"
    inputs: Mapping[str, str] | None = None
    signals: tuple[Signal, ...] = ()
    enabled: Callable[[Any], bool] | None = None
    kernel: Callable[[Any, Any, Mapping[str, Any]], np.ndarray] | None = None
    optional_inputs: tuple[str, ...] = ()  # input ports exported unconnected: unconnected = the scenario's value

    def __post_init__(self):
        if self.sign not in (1.0, -1.0):
            raise ValueError(f"term {self.key}: sign must be +1 or -1, got {self.sign!r}")
        if self.name is None and self.kernel is not None:
            raise ValueError(f"term {self.key}: a kernel gives a torque, so the term needs a name")
        object.__setattr__(self, "inputs", dict(self.inputs or {}))

    def is_enabled(self, params) -> bool:
        return True if self.enabled is None else bool(self.enabled(params))


def port_scale(port, context, low: float = 0.0, high: float = 1.0) -> float:
    """The value on an optional scale input, clamped to [low, high]; 1 when unconnected.

    A non-finite value gives ``low``: a broken source can only lower a gain or bound, never raise it.
    """
    if not port.HasValue(context):
        return 1.0
    s = float(port.Eval(context)[0])
    return min(high, max(low, s)) if np.isfinite(s) else low
