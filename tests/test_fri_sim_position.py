"""fri-sim in joint-position mode, driven by a real FRI client over UDP on 127.0.0.1.

The client below does what KUKA's ``LBRJointSineOverlay`` example does: it
mirrors the commanded position while monitoring, sends the interpolator's
position in COMMANDING_WAIT, and in COMMANDING_ACTIVE adds a sine offset to
one joint.  fri-sim runs in lockstep (each tick waits for the reply), so the
result does not depend on the machine's speed.  Checked: the session
commands, the joints follow the commanded positions as the documented joint
controller (critically damped, bandwidth f) predicts, and the robot refuses
what the real one refuses (a torque in position mode, an illegal axis delta).
"""

import math
import socket
import threading

import numpy as np
import pytest

from drake_energy_ctrl.stations.fri.codec import CommandMessage, FriV1Codec, SessionState
from drake_energy_ctrl.fri_sim.robot import FriRobotSimulator, RobotSimConfig

S = SessionState
CODEC = FriV1Codec()
H = 0.005
BANDWIDTH = 10.0
Q0 = [0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0]
JOINT, AMPLITUDE, FREQUENCY = 3, 0.1, 1.0  # rad, Hz: joint 4's sine overlay


def sine_client(sock, *, with_torque=False, jump=0.0):
    """Answer fri-sim until IDLE; return the commanded position of every ACTIVE message by sequence counter."""
    commanded, t_active = {}, 0.0
    sock.settimeout(10.0)
    while True:
        data, address = sock.recvfrom(4096)
        message = CODEC.decode_monitoring(data)
        state = message.session_state
        if state == S.IDLE:
            return commanded
        if state in (S.COMMANDING_WAIT, S.COMMANDING_ACTIVE):
            position = np.array(message.ipo_joint_position, dtype=float)
            if state == S.COMMANDING_ACTIVE:
                t_active += H
                position[JOINT] += AMPLITUDE * math.sin(2 * math.pi * FREQUENCY * t_active) + jump
                commanded[message.sequence_counter] = position.copy()
        else:
            position = message.commanded_joint_position
        reply = CommandMessage(sequence_counter=message.sequence_counter,
                               reflected_sequence_counter=message.sequence_counter, joint_position=position,
                               joint_torque=np.zeros(7) if with_torque else None)
        sock.sendto(CODEC.encode_command(reply), address)


def run_position_session(duration=1.5, **client):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    config = RobotSimConfig(client_port=sock.getsockname()[1], send_period=H, q0=Q0, lockstep=True,
                            lockstep_timeout=0.02, duration=duration, quality_window=40, command_delay=0.02,
                            wait_duration=0.02, command_timeout=0.05, client_command_mode="position",
                            position_bandwidth=BANDWIDTH)
    with FriRobotSimulator(config) as robot:
        thread = threading.Thread(target=robot.run, daemon=True)
        thread.start()
        try:
            commanded = sine_client(sock, **client)
        finally:
            robot.stop()
            thread.join(timeout=30)
            sock.close()
        t, q, state, torque = robot.recorded()
        return robot.stats, commanded, q, state


def follower(u, h=H, f=BANDWIDTH):
    """The documented joint controller on an ideal joint: x'' = wn^2 (u - x) - 2 wn x', the plant's step."""
    wn = 2 * math.pi * f
    x, v, out = u[0], 0.0, []
    for target in u:
        out.append(x)
        v += h * (wn * wn * (target - x) - 2 * wn * v)
        x += h * v
    return np.array(out)


def test_the_joints_follow_the_commanded_positions():
    stats, commanded, q, state = run_position_session()
    entered = [s for _, s in stats.transitions]
    assert S.COMMANDING_ACTIVE in entered and stats.aborts == 0 and stats.invalid_replies == 0
    active = np.flatnonzero(state == S.COMMANDING_ACTIVE)
    assert len(active) > 150 and len(commanded) >= len(active) - 1
    # Message k carries q after the plant step driven by the reply to k - 1.
    ticks = [k for k in active[1:] if k - 1 in commanded]
    q_cmd = np.array([commanded[k - 1] for k in ticks])
    q_meas = q[ticks]
    hold = q[active[0]]
    # The other joints hold the interpolator's position.
    others = [j for j in range(7) if j != JOINT]
    assert np.abs(q_meas[:, others] - hold[others]).max() < 2e-3
    # Joint 4 swings through the commanded sine ...
    swing = q_meas[:, JOINT] - hold[JOINT]
    assert swing.max() > 0.8 * AMPLITUDE and swing.min() < -0.8 * AMPLITUDE
    # ... as the critically damped follower predicts (joint friction and the
    # discrete plant make the rest), and far closer than not following would be.
    predicted = follower(np.concatenate([[hold[JOINT]], q_cmd[:, JOINT]]))[1:]
    error = np.abs(q_meas[:, JOINT] - predicted).max()
    assert error < 0.1 * AMPLITUDE, error
    assert np.abs(q_meas[:, JOINT] - q_cmd[:, JOINT]).max() < 0.4 * AMPLITUDE


def test_a_torque_in_position_mode_is_refused():
    stats, commanded, q, state = run_position_session(duration=0.8, with_torque=True)
    entered = [s for _, s in stats.transitions]
    assert S.COMMANDING_WAIT in entered and S.COMMANDING_ACTIVE not in entered
    assert stats.invalid_replies > 0 and not commanded
    assert np.abs(q - q[0]).max() < 1e-9  # held still: nothing was applied


def test_an_illegal_axis_delta_is_refused_and_the_robot_stops():
    stats, commanded, q, state = run_position_session(duration=0.8, jump=0.3)
    entered = [s for _, s in stats.transitions]
    assert S.COMMANDING_ACTIVE in entered and stats.aborts >= 1 and stats.invalid_replies > 0
    # No 0.3 rad step was ever followed.
    assert np.abs(q[:, JOINT] - q[0, JOINT]).max() < 0.02


def test_position_mode_settings_are_checked():
    with pytest.raises(ValueError, match="client_command_mode must be one of torque, position"):
        FriRobotSimulator(RobotSimConfig(client_command_mode="wrench"))
    with pytest.raises(ValueError, match="position_bandwidth"):
        FriRobotSimulator(RobotSimConfig(client_command_mode="position", send_period=0.005, position_bandwidth=50.0))
