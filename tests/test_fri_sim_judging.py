"""fri-sim judges a reply by the session state of the message it answers (fri_sim/link.py ``_handle_datagram``).

A client that answers a MONITORING_READY message (position only, no torque: nothing is commanded
yet) is right even when its reply reaches the robot after the robot moved to COMMANDING_WAIT,
where a torque-mode reply must carry a torque.  The real simulator object, its codec and its
reply book; the socket is bound on a free port of 127.0.0.1 and nothing is sent.
"""

import numpy as np
import pytest

from drake_energy_ctrl.stations.fri.codec import CommandMessage, SessionState
from drake_energy_ctrl.fri_sim.robot import FriRobotSimulator, RobotSimConfig

S = SessionState
Q0 = [0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0]


@pytest.fixture(scope="module")
def sim():
    robot = FriRobotSimulator(RobotSimConfig(port=0, bind_host="127.0.0.1", client_port=9, q0=Q0))
    yield robot
    robot.close()


def _reply(sim, answers: int, torque):
    command = CommandMessage(sequence_counter=answers, reflected_sequence_counter=answers,
                             joint_position=np.array(Q0), joint_torque=torque)
    return sim._codec.encode_command(command)


def test_a_late_reply_to_a_monitoring_message_is_judged_as_one(sim):
    sim._sent_states = {10: S.MONITORING_READY, 11: S.COMMANDING_WAIT}
    before = sim.stats.invalid_replies
    # The reply to message 10 (sent in MONITORING_READY) arrives with the robot in COMMANDING_WAIT.
    assert sim._handle_datagram(_reply(sim, 10, None), 0.0, S.COMMANDING_WAIT) is not None
    assert sim.stats.invalid_replies == before
    # The same reply to message 11, sent in COMMANDING_WAIT, lacks the torque torque mode needs.
    assert sim._handle_datagram(_reply(sim, 11, None), 0.0, S.COMMANDING_WAIT) is None
    assert sim.stats.invalid_replies == before + 1


def test_a_reply_to_a_message_never_sent_is_judged_by_the_current_state(sim):
    sim._sent_states = {}
    before = sim.stats.invalid_replies
    assert sim._handle_datagram(_reply(sim, 99, None), 0.0, S.COMMANDING_ACTIVE) is None
    assert sim._handle_datagram(_reply(sim, 99, np.zeros(7)), 0.0, S.COMMANDING_ACTIVE) is not None
    assert sim.stats.invalid_replies == before + 1
