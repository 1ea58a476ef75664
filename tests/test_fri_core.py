"""The compiled FRI core's codec against the Python codec (the reference), for every FRI version.

The command bytes must be equal byte for byte; a decoded monitoring message
must carry the same fields; and on mutated datagrams (bit flips, truncation,
inserted, deleted and spliced bytes, seeded so a failure replays) both must
accept and reject the same ones, and agree on what they accept.
"""

import random

import numpy as np
import pytest

from drake_energy_ctrl.stations.fri import fri_messages_pb2, fri_messages_v2_pb2
from drake_energy_ctrl.stations.fri.codec import (
    CommandMessage,
    FriDecodeError,
    MonitoringMessage,
    SessionState,
    length_crc_frame,
    make_codec,
)
from drake_energy_ctrl.stations.fri.core import decode_monitoring, encode_command

PROTOCOLS = ("fri1", "fri2.5", "fri2.7")
Q = np.array([0.1, -0.5, 0.3, -1.2, 0.05, 0.9, -0.2])


def monitoring_messages(protocol):
    """One message per session state, with and without each optional group of fields."""
    out = []
    for state in SessionState:
        for quality in range(4):
            m = MonitoringMessage(sequence_counter=1000 + 7 * state + quality, reflected_sequence_counter=17,
                                  session_state=state, quality=quality, send_period_ms=1,
                                  measured_joint_position=Q + 0.01 * state, measured_torque=-2 * Q,
                                  external_torque=0.1 * Q, commanded_torque=Q * 3,
                                  timestamp=(1_700_000_000 + state, 123_456 * quality))
            if state >= SessionState.COMMANDING_WAIT:
                m.ipo_joint_position = Q - 0.02
                m.client_command_mode = 3
                m.overlay_type = 1
                m.tracking_performance = 0.75
            out.append(m)
    out.append(MonitoringMessage(sequence_counter=0xFFFFFFFF, reflected_sequence_counter=0xFFFFFFFE,
                                 session_state=4, quality=3, receive_multiplier=5, send_period_ms=2,
                                 number_of_joints=7, safety_state=0, drive_states=(2,) * 7, operation_mode=2,
                                 control_mode=2, measured_joint_position=Q))
    out.append(MonitoringMessage(sequence_counter=3, session_state=None, quality=None))  # header only
    out.append(MonitoringMessage(sequence_counter=4, session_state=2, quality=2))  # no monitorData
    if protocol == "fri1":
        out.append(MonitoringMessage(sequence_counter=5, session_state=2, quality=2,
                                     measured_joint_position=Q, commanded_joint_position=Q + 0.5))
    if protocol == "fri2.7":
        out.append(MonitoringMessage(sequence_counter=6, session_state=4, quality=3,
                                     measured_joint_position=Q, external_force=np.arange(6.0) - 2.5))
    return [make_codec(protocol).encode_monitoring(m) for m in out]


def extra_datagrams(protocol):
    """Messages with the fields the Python codec never writes: IO values, transformations, end-of-message."""
    pb = fri_messages_pb2 if protocol == "fri1" else fri_messages_v2_pb2
    out = []
    m = pb.FRIMonitoringMessage()
    m.header.messageIdentifier, m.header.sequenceCounter, m.header.reflectedSequenceCounter = 0x245142, 9, 2
    m.connectionInfo.sessionState, m.connectionInfo.quality = 4, 3
    m.monitorData.measuredJointPosition.value.extend(Q.tolist())
    io = m.monitorData.readIORequest.add()
    io.name, io.type, io.direction, io.digitalValue = "Group.Out", 1, 1, 5
    t = m.requestedTransformations.add()
    t.name = "tool"
    (t.matrix if protocol == "fri1" else t.element).extend([0.5] * (12 if protocol == "fri1" else 7))
    t.timestamp.sec, t.timestamp.nanosec = 1, 2
    if protocol == "fri1":
        m.endOfMessageData.messageLength = 99
        m.endOfMessageData.messageChecksum.crc32 = -5
    else:
        m.monitorData.measuredCartesianPose.name = ""
        m.monitorData.measuredCartesianPose.element.extend([1.0] * 7)
        m.monitorData.measuredRedundancyInformation.strategy = 4
        m.monitorData.measuredRedundancyInformation.value = 0.25
    payload = m.SerializeToString()
    out.append(payload)
    # packed JointValues (the robot's encoder may pack them): both decoders accept it
    plain = pb.FRIMonitoringMessage()
    plain.CopyFrom(m)
    plain.ClearField("monitorData")
    packed_jv = bytes([0x0a, 56]) + np.asarray(Q, "<f8").tobytes()  # JointValues.value, packed
    monitor = bytes([0x0a, len(packed_jv)]) + packed_jv               # measuredJointPosition
    out.append(plain.SerializeToString() + bytes([0x1a, len(monitor)]) + monitor)
    # an IO value without its required direction
    bad = pb.FRIMonitoringMessage()
    bad.CopyFrom(m)
    bad.monitorData.readIORequest[0].ClearField("direction")
    out.append(bad.SerializePartialToString())
    # a transformation without its required name
    bad = pb.FRIMonitoringMessage()
    bad.CopyFrom(m)
    bad.requestedTransformations[0].ClearField("name")
    out.append(bad.SerializePartialToString())
    if protocol == "fri2.7":
        out = [length_crc_frame(p) for p in out]
    return out


def assert_same_decode(protocol, datagram):
    """Both decoders accept (with equal fields) or both reject; returns whether accepted."""
    try:
        expected = make_codec(protocol).decode_monitoring(datagram)
    except FriDecodeError:
        expected = None
    try:
        got = decode_monitoring(protocol, datagram)
    except FriDecodeError as error:
        assert expected is None, f"the core rejects ({error}) what the Python codec accepts: {datagram.hex()}"
        return False
    assert expected is not None, f"the core accepts what the Python codec rejects: {datagram.hex()}"
    for field in MonitoringMessage.__dataclass_fields__:
        a, b = getattr(expected, field), getattr(got, field)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            assert a is not None and b is not None, (field, a, b)
            np.testing.assert_array_equal(a, b, err_msg=field)
        else:
            assert (a is None) == (b is None) and (a is None or a == b), (field, a, b, datagram.hex())
    return True


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_decode_equals_python_codec_for_every_message_kind(protocol):
    datagrams = monitoring_messages(protocol) + extra_datagrams(protocol)
    accepted = [assert_same_decode(protocol, d) for d in datagrams]
    assert sum(accepted) == len(accepted) - 2  # the two with a required field missing are rejected


def command_messages():
    yield CommandMessage(sequence_counter=0, reflected_sequence_counter=6)  # header only
    yield CommandMessage(sequence_counter=1, reflected_sequence_counter=7, joint_position=Q)
    yield CommandMessage(sequence_counter=2**32 - 1, reflected_sequence_counter=2**31, joint_position=Q,
                         joint_torque=-Q)
    yield CommandMessage(sequence_counter=300, reflected_sequence_counter=70000, joint_torque=Q * 100)
    yield CommandMessage(sequence_counter=5, reflected_sequence_counter=5, wrench=np.arange(6.0))
    yield CommandMessage(sequence_counter=5, reflected_sequence_counter=5, joint_position=Q,
                         joint_torque=np.array([0.0, -0.0, 1e-300, 176.0, -176.0, 3.5, 1e9]),
                         wrench=-np.arange(6.0))


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_command_bytes_equal_python_codec(protocol):
    codec = make_codec(protocol)
    for message in command_messages():
        assert encode_command(protocol, message) == codec.encode_command(message), message


def test_known_vectors():
    """Known vectors (KUKA's SDK output): the header-only command, raw and 2.7-framed."""
    header_only = CommandMessage(sequence_counter=0, reflected_sequence_counter=6)
    assert encode_command("fri1", header_only).hex() == "0a080881800d10001806"
    zero = CommandMessage(sequence_counter=0, reflected_sequence_counter=0)
    assert encode_command("fri2.7", zero).hex() == "0a000000" + "0a080881800d10001800" + "fbbfd686"


def mutate(rng: random.Random, data: bytes, pool) -> bytes:
    b = bytearray(data)
    for _ in range(rng.choice((1, 1, 2, 3, 8))):
        kind = rng.randrange(7)
        if kind == 0 and b:  # flip a bit
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        elif kind == 1 and b:  # set a byte
            b[rng.randrange(len(b))] = rng.choice((0, 0x7f, 0x80, 0xff, rng.randrange(256)))
        elif kind == 2 and b:  # truncate
            del b[rng.randrange(len(b)):]
        elif kind == 3:  # insert
            i = rng.randrange(len(b) + 1)
            b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 5)))
        elif kind == 4 and b:  # delete a run
            i = rng.randrange(len(b))
            del b[i:i + rng.randrange(1, 9)]
        elif kind == 5:  # splice with another datagram
            other = rng.choice(pool)
            i, j = rng.randrange(len(b) + 1), rng.randrange(len(other) + 1)
            b = b[:i] + other[j:]
        elif kind == 6 and len(b) >= 8:  # overwrite a double with a special value
            i = rng.randrange(len(b) - 7)
            b[i:i + 8] = np.array([rng.choice((np.nan, np.inf, -np.inf, 1e308, 5e-324))], "<f8").tobytes()
    return bytes(b)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_mutated_datagrams_accepted_and_rejected_alike(protocol):
    pool = monitoring_messages(protocol) + extra_datagrams(protocol)
    rng = random.Random(1234 + PROTOCOLS.index(protocol))
    accepted = 0
    for _ in range(4000):
        datagram = mutate(rng, rng.choice(pool), pool)
        if protocol == "fri2.7" and rng.random() < 0.7:
            # mutate inside the frame and re-frame, or the CRC rejects nearly all
            inner = mutate(rng, rng.choice(pool)[4:-4], [p[4:-4] for p in pool])
            datagram = length_crc_frame(inner)
        accepted += assert_same_decode(protocol, datagram)
    assert 200 < accepted < 3900  # the mutations reach both outcomes
