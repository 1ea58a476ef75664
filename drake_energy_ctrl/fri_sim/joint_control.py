"""fri-sim's client command modes: what a reply must hold, and the joint-position mode's stiff joint controller.

KUKA's controller in joint-position mode (``ClientCommandMode.POSITION``, the
motion in ``PositionControlMode``) makes the joints follow the client's
``jointPosition`` through its own stiff position control; the client sends no
torque (SDK 2.7 refuses a torque outside TORQUE mode).
Here that control is

    tau = M(q) (wn^2 (q_cmd - q) - 2 zeta wn v) + C(q, v) v

on the simulated plant (gravity is compensated by the simulated drives, and
the total clamped to the effort limits, as in torque mode): a critically
damped (zeta = 1) second-order follower of bandwidth ``wn`` on every joint.
KUKA's own loop is faster and stiffer than a 1 kHz simulation can be; a
bandwidth of 10 Hz keeps ``wn h`` small enough at the plant step h (up to
5 ms) for the explicit torque to be stable.

A commanded position that moves farther in one period than the joint's
velocity limit allows (times ``axis_delta_factor``) is refused, as the real
controller stops with "Illegal axis delta".
"""

import math

import numpy as np

#: Client command modes fri-sim plays (FriRobotSimulator's ``client_command_mode``).
COMMAND_MODES = ("torque", "position")


def reply_problem(mode: str, joint_position, joint_torque) -> str | None:
    """Why a reply in COMMANDING_WAIT/ACTIVE is invalid in this client command mode, or None."""
    if joint_position is None:
        return "lacks jointPosition"
    if mode == "torque" and joint_torque is None:
        return "lacks jointTorque (torque mode: position and torque every time)"
    if mode == "position" and joint_torque is not None:
        return "carries jointTorque, which only TORQUE mode accepts"
    return None


class JointPositionControl:
    """The stiff joint-position controller of position mode, on fri-sim's plant (see the module docstring)."""

    def __init__(self, plant, plant_context, period: float, bandwidth_hz: float = 10.0, axis_delta_factor: float = 1.5):
        self._plant, self._context = plant, plant_context
        self._wn = 2.0 * math.pi * float(bandwidth_hz)
        if not 0.0 < self._wn * period <= 0.5:
            raise ValueError(
                f"position_bandwidth: 2 pi f h must be in (0, 0.5] for a stable follower, "
                f"got f = {bandwidth_hz} Hz at h = {period} s"
            )
        self._max_step = axis_delta_factor * plant.GetVelocityUpperLimits() * period

    def torque(self, q_cmd) -> np.ndarray:
        """The joint torque (without gravity) that makes the arm follow ``q_cmd``, N m."""
        plant, context = self._plant, self._context
        q, v = plant.GetPositions(context), plant.GetVelocities(context)
        M = plant.CalcMassMatrix(context)
        Cv = plant.CalcBiasTerm(context)
        acceleration = self._wn**2 * (np.asarray(q_cmd, dtype=float) - q) - 2.0 * self._wn * v
        return M @ acceleration + Cv

    def axis_delta_problem(self, q_cmd, q_previous) -> str | None:
        """ "Illegal axis delta": a commanded step beyond what the joint's speed limit allows in one period."""
        step = np.abs(np.asarray(q_cmd, dtype=float) - np.asarray(q_previous, dtype=float))
        if np.any(step > self._max_step):
            j = int(np.argmax(step - self._max_step))
            return (
                f"illegal axis delta: joint {j + 1} commanded {step[j]:.4f} rad in one period "
                f"(at most {self._max_step[j]:.4f} rad)"
            )
        return None
