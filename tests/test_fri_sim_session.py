"""fri-sim's session rules over real UDP on 127.0.0.1: a refused start of commanding is not retried.

A client answers every message, but in COMMANDING_WAIT without the torque torque mode needs, so
the robot refuses to start the overlay (as the KUKA controller does, the application's motion
ends with an error).  With ``restart_after`` negative (the default) fri-sim does not try again:
one refusal, COMMANDING_WAIT entered once, the run ends on time.  With ``restart_after`` set it
tries again after that delay.  fri-sim runs in lockstep, so the result does not depend on the
machine's speed.
"""

import socket
import threading

import numpy as np

from drake_energy_ctrl.stations.fri.codec import CommandMessage, FriV1Codec, SessionState
from drake_energy_ctrl.fri_sim.robot import FriRobotSimulator, RobotSimConfig

S = SessionState
CODEC = FriV1Codec()
H = 0.005
Q0 = [0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0]


def positions_only_client(sock):
    """Answer every message until IDLE with the commanded position and no torque."""
    sock.settimeout(10.0)
    while True:
        data, address = sock.recvfrom(4096)
        message = CODEC.decode_monitoring(data)
        if message.session_state == S.IDLE:
            return
        reply = CommandMessage(sequence_counter=message.sequence_counter,
                               reflected_sequence_counter=message.sequence_counter,
                               joint_position=np.asarray(message.commanded_joint_position, dtype=float))
        sock.sendto(CODEC.encode_command(reply), address)


def _session(**config):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    settings = dict(client_port=sock.getsockname()[1], send_period=H, q0=Q0, lockstep=True, lockstep_timeout=0.02,
                    duration=1.0, quality_window=40, command_delay=0.02, wait_duration=0.02, command_timeout=0.05)
    settings.update(config)
    with FriRobotSimulator(RobotSimConfig(**settings)) as robot:
        thread = threading.Thread(target=robot.run, daemon=True)
        thread.start()
        try:
            positions_only_client(sock)
        finally:
            robot.stop()
            thread.join(timeout=30)
            sock.close()
        assert not thread.is_alive()
        return robot.stats


def test_a_refused_start_is_not_retried_by_default():
    stats = _session()
    entered = [s for _, s in stats.transitions]
    assert entered.count(S.COMMANDING_WAIT) == 1 and S.COMMANDING_ACTIVE not in entered
    assert stats.aborts == 1 and stats.invalid_replies > 0


def test_with_restart_after_it_tries_again():
    stats = _session(restart_after=0.1)
    entered = [s for _, s in stats.transitions]
    assert entered.count(S.COMMANDING_WAIT) >= 2 and stats.aborts >= 2
