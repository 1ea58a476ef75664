"""The controller as a zero-order hold: a command computed every k plant steps, held in between.

A robot over FRI may send at 2, 5 or 10 ms instead of 1 ms, and a loaded PC
may fall back to a slower cycle.  ``robot: !Sim {controller_period: h}``
(``config/robot.py``) simulates that: the plant still steps at its own
``time_step`` dt, and ``CommandHold`` sits between the controller's
``torque_commanded`` and the station::

    controller --torque_commanded--> CommandHold --torque_held--> station (drives: + gravity, clamp)

At a controller tick (time k h, the plant step n = k h / dt) the hold passes
the controller's command through, computed from the state measured at that
instant, and keeps it; at the k - 1 plant steps after it the station receives
the kept value.  So the command from the state at t_k acts over
[t_k, t_k + h), the sampled-data loop of a controller with no computation
delay, which for h = dt is exactly the loop without a hold (the one a 1 kHz
run of this project has always simulated).  The drives' gravity compensation
and clamp stay at the plant's rate, as on the robot, whose own loop adds
gravity to the FRI command.

Why not Drake's ``ZeroOrderHold``: it latches its input in a discrete update,
and a discrete plant updating at the same instant reads the value held before
it, so each command would reach the plant one plant step late; at h = dt that
is a 1 ms delay that the run without a hold does not have, and the rows of a
period study would mix a delay into the hold.  Here the tick is a
plant step counted from time 0 (``ControllerTicks``), never a second periodic
event whose times could drift from the plant's by a rounding error.

``ControllerTicks`` also tells the controller's own discrete state (the side
of the wall each point is on, ``terms/wall_fields.py``) when to update
(``precedes_tick``): a controller that runs at h only sees the state at its
ticks, so its memory follows the state it measures there, not the plant steps
in between.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pydrake.systems.framework import BasicVector, LeafSystem

#: The hold's ports.
COMMAND, HELD = "torque_commanded", "torque_held"


@dataclass(frozen=True)
class ControllerTicks:
    """Which plant steps are controller ticks: every ``steps``-th step of length ``time_step`` from t = 0."""

    time_step: float  # s, the plant's
    steps: int  # plant steps per controller tick (>= 1)

    def __post_init__(self):
        if not self.time_step > 0 or int(self.steps) != self.steps or self.steps < 1:
            raise ValueError(f"ControllerTicks: time_step > 0 and steps >= 1 whole, got {self.time_step}, {self.steps}")

    @property
    def period(self) -> float:
        """The controller period, s."""
        return self.steps * self.time_step

    def is_tick(self, time: float) -> bool:
        """Does a controller tick start at ``time``?  (A time between plant steps is no tick.)"""
        n = time / self.time_step
        k = round(n)
        return abs(n - k) <= 1e-6 and k % self.steps == 0

    def precedes_tick(self, time: float) -> bool:
        """Is the plant step that starts at ``time`` the last one before a controller tick?

        The controller's own discrete state (the wall sides) updates then: Drake applies
        the discrete updates of an instant after the unrestricted ones, the
        MultibodyPlant's step among them, so a discrete update at ``time`` already sees
        the state the next step starts from, the state the controller measures at
        that tick.  (Every step precedes a tick when ``steps`` is 1.)
        """
        return self.is_tick(time + self.time_step)


class CommandHold(LeafSystem):
    """Hold a vector for ``ticks.steps`` plant steps: pass it through at a tick, keep it until the next.

    .. pydrake_system::

        name: CommandHold
        input_ports:
        - torque_commanded
        output_ports:
        - torque_held

    ``torque_held`` (n) is ``torque_commanded`` at a tick (direct feedthrough:
    the plant's step that starts there gets the fresh command) and the value
    kept at the last tick otherwise.  The kept value is discrete state, updated
    by a periodic event of the plant's own period (so at exactly the plant's
    event times) that copies the input at ticks only; it starts at zero and
    t = 0 is a tick, so it is never read unset.
    """

    def __init__(self, size: int, ticks: ControllerTicks):
        super().__init__()
        self._ticks = ticks
        self._input = self.DeclareVectorInputPort(COMMAND, size)
        self._kept = self.DeclareDiscreteState(np.zeros(size))
        self.DeclareVectorOutputPort(
            HELD,
            size,
            self._calc_held,
            prerequisites_of_calc={self._input.ticket(), self.discrete_state_ticket(self._kept), self.time_ticket()},
        )
        # Unrestricted, like the MultibodyPlant's own step: Drake computes all unrestricted updates of one
        # instant from the same state, so the value kept at a tick is the command that step received.
        self.DeclarePeriodicUnrestrictedUpdateEvent(ticks.time_step, 0.0, self._update)

    @property
    def ticks(self) -> ControllerTicks:
        return self._ticks

    def _calc_held(self, context, output: BasicVector):
        if self._ticks.is_tick(context.get_time()):
            output.SetFromVector(self._input.Eval(context))
        else:
            output.SetFromVector(context.get_discrete_state(self._kept).get_value())

    def _update(self, context, state):
        if self._ticks.is_tick(context.get_time()):
            state.get_mutable_discrete_state(self._kept).SetFromVector(self._input.Eval(context))


def controller_ticks(robot) -> ControllerTicks | None:
    """The ticks of a scenario's ``robot`` section: None unless it is ``!Sim`` with a ``controller_period``."""
    if getattr(robot, "controller_period", None) is None:
        return None
    return ControllerTicks(float(robot.time_step), robot.controller_steps)
