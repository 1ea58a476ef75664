"""FRI 1.x codec, field by field against KUKA's FRI message definitions.

Expected bytes are built with a tiny hand-written protobuf writer below, not
with the generated module, so the tests check the schema's field numbers,
wire types and packing against the FRI field tables rather than against itself.
"""

import os
import random
import struct
import zlib

import numpy as np
import pytest

from drake_energy_ctrl.stations.fri import codec as fc
from drake_energy_ctrl.stations.fri.codec import (
    COMMAND_MESSAGE_ID,
    MONITORING_MESSAGE_ID,
    CommandMessage,
    ConnectionQuality,
    FriDecodeError,
    FriV1Codec,
    MonitoringMessage,
    SessionState,
)


# ------------------------------------------------------------------ a minimal writer

def varint(n):
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def key(field, wire_type):
    return varint((field << 3) | wire_type)


def f_varint(field, n):
    return key(field, 0) + varint(n)


def f_double(field, x):
    return key(field, 1) + struct.pack("<d", x)


def f_bytes(field, payload):
    return key(field, 2) + varint(len(payload)) + payload


def joints_unpacked(values):
    return b"".join(f_double(1, v) for v in values)


def joints_packed(values):
    return f_bytes(1, b"".join(struct.pack("<d", v) for v in values))


Q = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7]
TAU = [1.5, -2.5, 3.5, -4.5, 5.5, -6.5, 7.5]


@pytest.fixture
def codec():
    return FriV1Codec()


# ------------------------------------------------------------------ constants

def test_message_ids_match_fact_sheet():
    assert MONITORING_MESSAGE_ID == 0x245142 == 2380098
    assert COMMAND_MESSAGE_ID == 0x34001 == 212993
    assert fc.MAX_DATAGRAM_SIZE == 1500
    assert fc.make_codec("fri1").name == "fri1"
    with pytest.raises(ValueError, match="unknown FRI protocol"):
        fc.make_codec("fri9")


def test_enum_values_match_fact_sheet():
    assert [s.value for s in SessionState] == [0, 1, 2, 3, 4]
    assert SessionState.COMMANDING_ACTIVE == 4 and SessionState.MONITORING_READY == 2
    assert [q.name for q in ConnectionQuality] == ["POOR", "FAIR", "GOOD", "EXCELLENT"]
    assert fc.ClientCommandMode.TORQUE == 3 and fc.ClientCommandMode.POSITION == 1
    assert fc.ControlMode.JOINT_IMPEDANCE_CONTROLMODE == 2
    assert fc.SafetyState.SAFETY_STOP_LEVEL_2 == 3
    assert fc.DriveState.ACTIVE == 2 and fc.OperationMode.AUTOMATIC_MODE == 2
    assert fc.OverlayType.JOINT == 1
    # The generated schema agrees with the Python enums, value by value.
    pb = fc._pb_v1
    for py_enum, pb_enum in ((SessionState, pb.FRISessionState),
                             (ConnectionQuality, pb.FRIConnectionQuality),
                             (fc.ClientCommandMode, pb.ClientCommandMode),
                             (fc.ControlMode, pb.ControlMode),
                             (fc.SafetyState, pb.SafetyState),
                             (fc.DriveState, pb.DriveState),
                             (fc.OperationMode, pb.OperationMode),
                             (fc.OverlayType, pb.OverlayType)):
        assert {m.name: m.value for m in py_enum} == dict(pb_enum.items())


# ------------------------------------------------------------------ test vectors (section 6)

def test_monitoring_header_vector(codec):
    datagram = codec.encode_monitoring(MonitoringMessage(sequence_counter=0))
    # header (field 1) is the sheet's vector; connectionInfo (4) follows, always present.
    assert datagram[:11] == bytes.fromhex("0a 09 08 c2 a2 91 01 10 00 18 00")
    assert datagram[11:] == f_bytes(4, f_varint(1, 0) + f_varint(2, 0))


def test_command_header_only_vector(codec):
    datagram = codec.encode_command(CommandMessage(sequence_counter=0, reflected_sequence_counter=6))
    assert datagram == bytes.fromhex("0a 08 08 81 80 0d 10 00 18 06")
    decoded = codec.decode_command(datagram)
    assert (decoded.sequence_counter, decoded.reflected_sequence_counter) == (0, 6)
    assert decoded.joint_position is None and decoded.joint_torque is None


def test_command_sizes_match_sdk(codec):
    position_only = codec.encode_command(CommandMessage(joint_position=Q))
    both = codec.encode_command(CommandMessage(joint_position=Q, joint_torque=TAU))
    assert len(position_only) == 77
    assert len(both) == 143


# ------------------------------------------------------------------ command, field by field

def test_command_fields(codec):
    msg = CommandMessage(sequence_counter=41, reflected_sequence_counter=1234567,
                         joint_position=Q, joint_torque=TAU)
    datagram = codec.encode_command(msg)
    header = f_varint(1, 0x34001) + f_varint(2, 41) + f_varint(3, 1234567)
    # JointValues body is unpacked: 7 x (0x09 + 8 bytes) = 63 = 0x3f bytes.
    body = f_bytes(1, joints_unpacked(Q)) + f_bytes(3, joints_unpacked(TAU))
    assert len(joints_unpacked(Q)) == 0x3F
    assert datagram == f_bytes(1, header) + f_bytes(2, body)

    decoded = codec.decode_command(datagram)
    assert decoded.sequence_counter == 41
    assert decoded.reflected_sequence_counter == 1234567
    np.testing.assert_array_equal(decoded.joint_position, Q)
    np.testing.assert_array_equal(decoded.joint_torque, TAU)
    assert decoded.wrench is None


def test_command_wrench_is_packed_field_2(codec):
    wrench = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]
    datagram = codec.encode_command(CommandMessage(joint_position=Q, wrench=wrench))
    packed = f_bytes(2, f_bytes(1, b"".join(struct.pack("<d", w) for w in wrench)))
    assert packed[2:4] == b"\x0a\x30"  # element: tag 0x0a, 48 bytes, as the SDK
    assert packed in datagram
    np.testing.assert_array_equal(codec.decode_command(datagram).wrench, wrench)


def test_command_decode_accepts_packed_joint_values(codec):
    header = f_varint(1, 0x34001) + f_varint(2, 3) + f_varint(3, 2)
    body = f_bytes(1, joints_packed(Q)) + f_bytes(3, joints_packed(TAU))
    decoded = codec.decode_command(f_bytes(1, header) + f_bytes(2, body))
    np.testing.assert_array_equal(decoded.joint_position, Q)
    np.testing.assert_array_equal(decoded.joint_torque, TAU)


def test_sequence_counters_wrap_as_uint32(codec):
    datagram = codec.encode_command(CommandMessage(sequence_counter=2**32 + 5))
    assert codec.decode_command(datagram).sequence_counter == 5


# ------------------------------------------------------------------ monitoring, field by field

def full_monitoring(packed):
    joints = joints_packed if packed else joints_unpacked
    header = f_varint(1, 0x245142) + f_varint(2, 77) + f_varint(3, 76)
    robot_info = (f_varint(1, 7) + f_varint(2, 0) + b"".join(f_varint(5, 2) for _ in range(7))
                  + f_varint(6, 2) + f_varint(7, 2))
    q_meas = [v + 0.01 for v in Q]
    q_cmd = [v + 0.02 for v in Q]
    monitor = (f_bytes(1, joints(q_meas)) + f_bytes(2, joints(TAU))
               + f_bytes(3, joints(q_cmd)) + f_bytes(4, joints([t / 2 for t in TAU]))
               + f_bytes(5, joints([t / 4 for t in TAU]))
               + f_bytes(15, f_varint(1, 1_700_000_000) + f_varint(2, 250_000_000)))
    connection = f_varint(1, 4) + f_varint(2, 3) + f_varint(3, 1) + f_varint(4, 1)
    ipo = f_bytes(1, joints(Q)) + f_varint(10, 3) + f_varint(11, 1) + f_double(12, 0.75)
    datagram = (f_bytes(1, header) + f_bytes(2, robot_info) + f_bytes(3, monitor)
                + f_bytes(4, connection) + f_bytes(5, ipo))
    return datagram, q_meas, q_cmd


@pytest.mark.parametrize("packed", [False, True], ids=["unpacked", "packed"])
def test_monitoring_decode_every_field(codec, packed):
    datagram, q_meas, q_cmd = full_monitoring(packed)
    m = codec.decode_monitoring(datagram)
    assert (m.sequence_counter, m.reflected_sequence_counter) == (77, 76)
    assert m.message_identifier == 0x245142
    assert m.number_of_joints == 7 and m.safety_state == fc.SafetyState.NORMAL_OPERATION
    assert m.drive_states == (2,) * 7
    assert m.operation_mode == fc.OperationMode.AUTOMATIC_MODE
    assert m.control_mode == fc.ControlMode.JOINT_IMPEDANCE_CONTROLMODE
    np.testing.assert_array_equal(m.measured_joint_position, q_meas)
    np.testing.assert_array_equal(m.measured_torque, TAU)
    np.testing.assert_array_equal(m.commanded_joint_position, q_cmd)
    np.testing.assert_array_equal(m.commanded_torque, np.array(TAU) / 2)
    np.testing.assert_array_equal(m.external_torque, np.array(TAU) / 4)
    assert m.timestamp == (1_700_000_000, 250_000_000)
    assert m.time == pytest.approx(1_700_000_000.25)
    assert m.session_state == SessionState.COMMANDING_ACTIVE
    assert m.quality == ConnectionQuality.EXCELLENT
    assert (m.send_period_ms, m.receive_multiplier) == (1, 1)
    np.testing.assert_array_equal(m.ipo_joint_position, Q)
    assert m.client_command_mode == fc.ClientCommandMode.TORQUE
    assert m.overlay_type == fc.OverlayType.JOINT
    assert m.tracking_performance == 0.75


def test_monitoring_encode_is_the_hand_built_message(codec):
    datagram, q_meas, q_cmd = full_monitoring(packed=False)
    m = MonitoringMessage(
        sequence_counter=77, reflected_sequence_counter=76,
        session_state=SessionState.COMMANDING_ACTIVE, quality=ConnectionQuality.EXCELLENT,
        send_period_ms=1, receive_multiplier=1, number_of_joints=7,
        safety_state=0, drive_states=(2,) * 7, operation_mode=2, control_mode=2,
        measured_joint_position=q_meas, measured_torque=TAU, commanded_joint_position=q_cmd,
        commanded_torque=np.array(TAU) / 2, external_torque=np.array(TAU) / 4,
        timestamp=(1_700_000_000, 250_000_000), ipo_joint_position=Q,
        client_command_mode=3, overlay_type=1, tracking_performance=0.75)
    assert codec.encode_monitoring(m) == datagram


def test_monitoring_optional_parts_absent(codec):
    m = codec.decode_monitoring(codec.encode_monitoring(
        MonitoringMessage(sequence_counter=3, session_state=SessionState.MONITORING_WAIT)))
    assert m.session_state == SessionState.MONITORING_WAIT
    assert m.measured_joint_position is None and m.ipo_joint_position is None
    assert m.timestamp is None and m.time is None and m.send_period_ms is None
    assert m.drive_states == ()
    bare = codec.encode_monitoring(MonitoringMessage(session_state=None, quality=None))
    assert bare == bytes.fromhex("0a 09 08 c2 a2 91 01 10 00 18 00")  # header only


def test_unknown_fields_are_skipped(codec):
    datagram, _, _ = full_monitoring(packed=False)
    extra = f_bytes(9, b"\x01\x02\x03") + f_varint(12, 5)
    m = codec.decode_monitoring(datagram + extra)
    assert m.sequence_counter == 77


def test_io_and_transformations_are_skipped(codec):
    header = f_varint(1, 0x245142) + f_varint(2, 1) + f_varint(3, 0)
    io = f_bytes(1, b"Group.Out1") + f_varint(2, 0) + f_varint(3, 1) + f_varint(4, 1)
    trafo = f_bytes(1, b"frame") + f_bytes(2, b"".join(struct.pack("<d", 0.0) for _ in range(12)))
    datagram = (f_bytes(1, header) + f_bytes(3, f_bytes(8, io))
                + f_bytes(4, f_varint(1, 1) + f_varint(2, 1)) + f_bytes(6, trafo))
    m = codec.decode_monitoring(datagram)
    assert m.session_state == SessionState.MONITORING_WAIT


# ------------------------------------------------------------------ rejections

def test_wrong_message_id_rejected(codec):
    cmd = codec.encode_command(CommandMessage())
    with pytest.raises(FriDecodeError, match="monitoring"):
        codec.decode_monitoring(cmd)
    mon = codec.encode_monitoring(MonitoringMessage())
    with pytest.raises(FriDecodeError, match="command"):
        codec.decode_command(mon)


def test_missing_required_fields_rejected(codec):
    header_without_refl = f_bytes(1, f_varint(1, 0x245142) + f_varint(2, 1))
    with pytest.raises(FriDecodeError, match="required"):
        codec.decode_monitoring(header_without_refl)
    header = f_bytes(1, f_varint(1, 0x245142) + f_varint(2, 1) + f_varint(3, 0))
    with pytest.raises(FriDecodeError, match="required"):  # no header at all
        codec.decode_monitoring(f_bytes(4, f_varint(1, 1) + f_varint(2, 1)))
    with pytest.raises(FriDecodeError, match="required"):  # quality missing
        codec.decode_monitoring(header + f_bytes(4, f_varint(1, 1)))
    with pytest.raises(FriDecodeError, match="required"):  # session state 9 unknown
        codec.decode_monitoring(header + f_bytes(4, f_varint(1, 9) + f_varint(2, 1)))
    with pytest.raises(FriDecodeError, match="required"):  # timestamp without nanosec
        codec.decode_monitoring(header + f_bytes(3, f_bytes(15, f_varint(1, 5))))


def test_wrong_joint_count_and_nan_rejected(codec):
    header = f_bytes(1, f_varint(1, 0x245142) + f_varint(2, 1) + f_varint(3, 0))
    six = header + f_bytes(3, f_bytes(1, joints_unpacked(Q[:6])))
    with pytest.raises(FriDecodeError, match="6 values"):
        codec.decode_monitoring(six)
    nan = header + f_bytes(3, f_bytes(1, joints_unpacked(Q[:6] + [float("nan")])))
    with pytest.raises(FriDecodeError, match="non-finite"):
        codec.decode_monitoring(nan)
    with pytest.raises(ValueError):
        codec.encode_command(CommandMessage(joint_torque=[0.0] * 6))


def test_truncated_and_oversize_rejected(codec):
    datagram, _, _ = full_monitoring(packed=False)
    for cut in (1, 5, 12, len(datagram) // 2, len(datagram) - 1):
        with pytest.raises(FriDecodeError):
            codec.decode_monitoring(datagram[:cut])
    # A cut exactly at a field boundary is a valid, shorter message (protobuf has
    # no end marker); the station rejects it as incomplete (no connectionInfo).
    header_only = codec.decode_monitoring(datagram[:11])
    assert header_only.sequence_counter == 77 and header_only.measured_joint_position is None
    assert header_only.session_state is None and header_only.quality is None
    with pytest.raises(FriDecodeError, match="empty"):
        codec.decode_monitoring(b"")
    with pytest.raises(FriDecodeError, match="exceeds"):
        codec.decode_monitoring(datagram + f_bytes(9, b"\0" * 1500))


def test_random_bytes_only_raise_decode_error(codec):
    rng = random.Random(4)
    datagram, _, _ = full_monitoring(packed=False)
    for _ in range(2000):
        kind = rng.randrange(3)
        if kind == 0:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200)))
        else:
            data = bytearray(datagram)
            for _ in range(rng.randrange(1, 6)):
                data[rng.randrange(len(data))] = rng.randrange(256)
            data = bytes(data)
        for decode in (codec.decode_monitoring, codec.decode_command):
            try:
                decode(data)
            except FriDecodeError:
                pass


# ------------------------------------------------------------------ variant C framing helpers

def test_length_crc_framing_vector():
    payload = bytes.fromhex("0a080881800d10001800")
    frame = fc.length_crc_frame(payload)
    assert frame == bytes.fromhex("0a000000") + payload + bytes.fromhex("fbbfd686")
    assert fc.length_crc_unframe(frame) == payload
    assert zlib.crc32(payload) == 0x86D6BFFB
    with pytest.raises(FriDecodeError, match="CRC"):
        fc.length_crc_unframe(frame[:-1] + b"\x00")
    with pytest.raises(FriDecodeError, match="length"):
        fc.length_crc_unframe(frame + b"\x00")
    with pytest.raises(FriDecodeError):
        fc.length_crc_unframe(os.urandom(5))


# ------------------------------------------------------------------ FRI 2.x (variants B and C)


def test_v27_header_only_frame_vector():
    codec = fc.FriV27Codec()
    frame = codec.encode_command(CommandMessage(sequence_counter=0, reflected_sequence_counter=0))
    assert frame == bytes.fromhex("0a000000" "0a080881800d10001800" "fbbfd686")
    decoded = codec.decode_command(frame)
    assert (decoded.sequence_counter, decoded.reflected_sequence_counter) == (0, 0)
    assert not decoded.has_command_data


def test_v2_command_sizes_and_raw_v25():
    q, tau = Q, TAU
    assert len(fc.FriV27Codec().encode_command(CommandMessage(joint_position=q, joint_torque=tau))) == 151
    assert len(fc.FriV27Codec().encode_command(CommandMessage())) == 18
    # 2.5 sends the same message bytes as 1.x, unframed.
    v1 = FriV1Codec().encode_command(CommandMessage(sequence_counter=3, joint_position=q, joint_torque=tau))
    v25 = fc.FriV25Codec().encode_command(CommandMessage(sequence_counter=3, joint_position=q, joint_torque=tau))
    assert v1 == v25 and len(v25) == 143


def test_generations_reject_each_other():
    message = MonitoringMessage(sequence_counter=9, session_state=SessionState.MONITORING_WAIT,
                                quality=ConnectionQuality.GOOD, measured_joint_position=Q)
    raw = FriV1Codec().encode_monitoring(message)
    framed = fc.FriV27Codec().encode_monitoring(message)
    assert framed[4:-4] == fc.FriV25Codec().encode_monitoring(message)
    with pytest.raises(FriDecodeError):
        fc.FriV27Codec().decode_monitoring(raw)
    with pytest.raises(FriDecodeError):
        FriV1Codec().decode_monitoring(framed)
    corrupted = bytearray(framed)
    corrupted[10] ^= 0x01
    with pytest.raises(FriDecodeError, match="CRC"):
        fc.FriV27Codec().decode_monitoring(bytes(corrupted))


def test_v27_monitoring_fields():
    codec = fc.FriV27Codec()
    force = [1.0, -2.0, 3.0, 0.1, -0.2, 0.3]
    m = MonitoringMessage(sequence_counter=5, reflected_sequence_counter=4,
                          session_state=SessionState.COMMANDING_ACTIVE, quality=ConnectionQuality.EXCELLENT,
                          measured_joint_position=Q, measured_torque=TAU, external_torque=TAU,
                          commanded_joint_position=Q, external_force=force, ipo_joint_position=Q,
                          client_command_mode=fc.ClientCommandMode.TORQUE, timestamp=(10, 20))
    frame = codec.encode_monitoring(m)
    payload = fc.length_crc_unframe(frame)
    # externalForce: monitorData (3) field 6, packed doubles.
    packed = f_bytes(6, f_bytes(1, b"".join(struct.pack("<d", v) for v in force)))
    assert packed in payload
    # commandedJointPosition does not exist in 2.x: never encoded.
    assert f_bytes(3, joints_unpacked(Q)) not in payload
    d = codec.decode_monitoring(frame)
    np.testing.assert_array_equal(d.external_force, force)
    assert d.commanded_joint_position is None
    np.testing.assert_array_equal(d.measured_joint_position, Q)
    assert d.timestamp == (10, 20) and d.client_command_mode == 3
    assert fc.FriV1Codec.mirrors_commanded_position and not fc.FriV27Codec.mirrors_commanded_position
    assert fc._pb_v2.ClientCommandMode.Value("CARTESIAN_POSE") == 4
    assert fc._pb_v2.ClientCommandMode.Value("JOINT_POSITION") == 1
    assert fc._pb_v2.RedundancyStrategy.Value("NONE") == 4
    assert sorted(fc.CODECS) == ["fri1", "fri2.5", "fri2.7"]
