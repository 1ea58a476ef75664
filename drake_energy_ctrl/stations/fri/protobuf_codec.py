"""The FRI codec interface and its protobuf implementation: encoding and decoding the messages field by field.

:class:`FriCodec` is what the station and the robot-side simulator use: it
turns :class:`~drake_energy_ctrl.stations.fri.messages.MonitoringMessage` and
:class:`~drake_energy_ctrl.stations.fri.messages.CommandMessage` into UDP
payloads and back.  :class:`ProtobufFriCodec` implements it on a generated
protobuf schema (``stations/fri/fri_messages_pb2.py`` or
``stations/fri/fri_messages_v2_pb2.py``) and a framing (identity here;
``stations/fri/framing.py`` for FRI 2.7); the FRI generations themselves
(``FriV1Codec``, ``FriV25Codec``, ``FriV27Codec``) are in ``stations/fri/codec.py``.

Decoding is strict where KUKA's client SDK is strict (see ``stations/fri/codec.py``
for the list of rejections); every rejection raises
:class:`~drake_energy_ctrl.stations.fri.messages.FriDecodeError`.  Encoding emits
``JointValues`` unpacked and Cartesian vectors packed, byte-identical to the SDK.
"""

from __future__ import annotations

import abc
import math
from typing import Optional

import numpy as np
from google.protobuf.message import DecodeError, EncodeError

from drake_energy_ctrl.stations.fri.messages import (
    COMMAND_MESSAGE_ID,
    MAX_DATAGRAM_SIZE,
    MONITORING_MESSAGE_ID,
    NUM_JOINTS,
    CommandMessage,
    ConnectionQuality,
    FriDecodeError,
    MonitoringMessage,
    SessionState,
)


class FriCodec(abc.ABC):
    """Converts FRI dataclasses to UDP payloads and back, for one wire generation."""

    #: Short name used in configuration (``FriConfig.protocol``).
    name: str = ""
    #: Whether the client answers monitoring messages with the robot's
    #: ``commandedJointPosition`` (SDK 1.x) or with a header only (SDK 2.x).
    mirrors_commanded_position: bool = False

    @abc.abstractmethod
    def encode_monitoring(self, message: MonitoringMessage) -> bytes:
        """Robot side: one monitoring message to one datagram."""

    @abc.abstractmethod
    def decode_monitoring(self, datagram: bytes) -> MonitoringMessage:
        """Client side: one datagram to a monitoring message, or :class:`FriDecodeError`."""

    @abc.abstractmethod
    def encode_command(self, message: CommandMessage) -> bytes:
        """Client side: one command message to one datagram."""

    @abc.abstractmethod
    def decode_command(self, datagram: bytes) -> CommandMessage:
        """Robot side: one datagram to a command message, or :class:`FriDecodeError`."""


def _set_joints(joint_values, values) -> None:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.shape != (NUM_JOINTS,):
        raise ValueError(f"joint vector must have {NUM_JOINTS} values, got {array.shape}")
    joint_values.value.extend(array.tolist())


def _get_joints(container, field: str) -> Optional[np.ndarray]:
    if not container.HasField(field):
        return None
    values = list(getattr(container, field).value)
    if len(values) != NUM_JOINTS:
        raise FriDecodeError(f"{field} has {len(values)} values, expected {NUM_JOINTS}")
    if not math.isfinite(sum(values)):  # a nan or inf anywhere (or an absurd 1e308)
        raise FriDecodeError(f"{field} has a non-finite value")
    return np.array(values, dtype=float)


def _optional(container, field: str):
    return getattr(container, field) if container.HasField(field) else None


class ProtobufFriCodec(FriCodec):
    """A codec for the protobuf-based FRI generations.

    Subclasses set :attr:`schema` (a generated ``*_pb2`` module with
    ``FRIMonitoringMessage`` and ``FRICommandMessage``) and may override
    :meth:`frame` / :meth:`unframe` and the ``_fill_*`` / ``_read_*`` hooks for
    fields that differ between generations.
    """

    schema = None

    # -- framing: identity for raw-protobuf generations.
    def frame(self, payload: bytes) -> bytes:
        return payload

    def unframe(self, datagram: bytes) -> bytes:
        return bytes(datagram)

    # -- parsing helpers
    def _parse(self, message_class, datagram: bytes):
        if len(datagram) == 0:
            raise FriDecodeError("empty datagram")
        if len(datagram) > MAX_DATAGRAM_SIZE:
            raise FriDecodeError(f"datagram of {len(datagram)} bytes exceeds {MAX_DATAGRAM_SIZE}")
        payload = self.unframe(datagram)
        try:
            message = message_class.FromString(payload)
        except DecodeError as error:
            raise FriDecodeError(f"invalid protobuf: {error}") from None
        if not message.IsInitialized():
            missing = ", ".join(message.FindInitializationErrors())
            raise FriDecodeError(f"missing required field(s): {missing}")
        return message

    def _serialize(self, message) -> bytes:
        try:
            payload = message.SerializeToString()
        except EncodeError as error:  # a required field left unset
            raise ValueError(f"cannot encode FRI message: {error}") from None
        datagram = self.frame(payload)
        if len(datagram) > MAX_DATAGRAM_SIZE:
            raise ValueError(f"encoded FRI message of {len(datagram)} bytes exceeds {MAX_DATAGRAM_SIZE}")
        return datagram

    # -- monitoring
    def encode_monitoring(self, message: MonitoringMessage) -> bytes:
        pb = self.schema.FRIMonitoringMessage()
        pb.header.messageIdentifier = message.message_identifier
        pb.header.sequenceCounter = message.sequence_counter & 0xFFFFFFFF
        pb.header.reflectedSequenceCounter = message.reflected_sequence_counter & 0xFFFFFFFF

        info = pb.robotInfo
        if message.number_of_joints is not None:
            info.numberOfJoints = message.number_of_joints
        if message.safety_state is not None:
            info.safetyState = message.safety_state
        info.driveState.extend(int(s) for s in message.drive_states)
        if message.operation_mode is not None:
            info.operationMode = message.operation_mode
        if message.control_mode is not None:
            info.controlMode = message.control_mode
        if not info.ListFields():
            pb.ClearField("robotInfo")

        data = pb.monitorData
        for attribute, field in (
            ("measured_joint_position", "measuredJointPosition"),
            ("measured_torque", "measuredTorque"),
            ("commanded_torque", "commandedTorque"),
            ("external_torque", "externalTorque"),
        ):
            values = getattr(message, attribute)
            if values is not None:
                _set_joints(getattr(data, field), values)
        self._fill_monitor_data(data, message)
        if message.timestamp is not None:
            data.timestamp.sec = int(message.timestamp[0])
            data.timestamp.nanosec = int(message.timestamp[1])
        if not data.ListFields():
            pb.ClearField("monitorData")

        if message.session_state is not None or message.quality is not None:
            pb.connectionInfo.sessionState = int(message.session_state or 0)
            pb.connectionInfo.quality = int(message.quality or 0)
            if message.send_period_ms is not None:
                pb.connectionInfo.sendPeriod = message.send_period_ms
            if message.receive_multiplier is not None:
                pb.connectionInfo.receiveMultiplier = message.receive_multiplier

        ipo = pb.ipoData
        if message.ipo_joint_position is not None:
            _set_joints(ipo.jointPosition, message.ipo_joint_position)
        if message.client_command_mode is not None:
            ipo.clientCommandMode = message.client_command_mode
        if message.overlay_type is not None:
            ipo.overlayType = message.overlay_type
        if message.tracking_performance is not None:
            ipo.trackingPerformance = message.tracking_performance
        if not ipo.ListFields():
            pb.ClearField("ipoData")
        return self._serialize(pb)

    def decode_monitoring(self, datagram: bytes) -> MonitoringMessage:
        pb = self._parse(self.schema.FRIMonitoringMessage, datagram)
        if pb.header.messageIdentifier != MONITORING_MESSAGE_ID:
            raise FriDecodeError(
                f"message identifier 0x{pb.header.messageIdentifier:x} is not the LBR "
                f"monitoring message 0x{MONITORING_MESSAGE_ID:x}"
            )
        message = MonitoringMessage(
            sequence_counter=pb.header.sequenceCounter,
            reflected_sequence_counter=pb.header.reflectedSequenceCounter,
            session_state=None,
            quality=None,
            message_identifier=pb.header.messageIdentifier,
        )
        if pb.HasField("connectionInfo"):
            connection = pb.connectionInfo
            message.session_state = SessionState(connection.sessionState)
            message.quality = ConnectionQuality(connection.quality)
            message.send_period_ms = _optional(connection, "sendPeriod")
            message.receive_multiplier = _optional(connection, "receiveMultiplier")
        if pb.HasField("robotInfo"):
            info = pb.robotInfo
            message.number_of_joints = _optional(info, "numberOfJoints")
            message.safety_state = _optional(info, "safetyState")
            message.drive_states = tuple(info.driveState)
            message.operation_mode = _optional(info, "operationMode")
            message.control_mode = _optional(info, "controlMode")
        if pb.HasField("monitorData"):
            data = pb.monitorData
            message.measured_joint_position = _get_joints(data, "measuredJointPosition")
            message.measured_torque = _get_joints(data, "measuredTorque")
            message.commanded_torque = _get_joints(data, "commandedTorque")
            message.external_torque = _get_joints(data, "externalTorque")
            self._read_monitor_data(data, message)
            if data.HasField("timestamp"):
                message.timestamp = (data.timestamp.sec, data.timestamp.nanosec)
        if pb.HasField("ipoData"):
            ipo = pb.ipoData
            message.ipo_joint_position = _get_joints(ipo, "jointPosition")
            message.client_command_mode = _optional(ipo, "clientCommandMode")
            message.overlay_type = _optional(ipo, "overlayType")
            message.tracking_performance = _optional(ipo, "trackingPerformance")
            if message.tracking_performance is not None and not math.isfinite(message.tracking_performance):
                raise FriDecodeError("trackingPerformance is not finite")
        return message

    def _fill_monitor_data(self, data, message: MonitoringMessage) -> None:
        """Generation-specific monitorData fields (encode)."""

    def _read_monitor_data(self, data, message: MonitoringMessage) -> None:
        """Generation-specific monitorData fields (decode)."""

    # -- command
    def encode_command(self, message: CommandMessage) -> bytes:
        pb = self.schema.FRICommandMessage()
        pb.header.messageIdentifier = message.message_identifier
        pb.header.sequenceCounter = message.sequence_counter & 0xFFFFFFFF
        pb.header.reflectedSequenceCounter = message.reflected_sequence_counter & 0xFFFFFFFF
        if message.has_command_data:
            data = pb.commandData
            if message.joint_position is not None:
                _set_joints(data.jointPosition, message.joint_position)
            if message.wrench is not None:
                wrench = np.asarray(message.wrench, dtype=float).reshape(-1)
                if wrench.shape != (6,):
                    raise ValueError(f"wrench must have 6 values, got {wrench.shape}")
                data.cartesianWrenchFeedForward.element.extend(wrench.tolist())
            if message.joint_torque is not None:
                _set_joints(data.jointTorque, message.joint_torque)
        return self._serialize(pb)

    def decode_command(self, datagram: bytes) -> CommandMessage:
        pb = self._parse(self.schema.FRICommandMessage, datagram)
        if pb.header.messageIdentifier != COMMAND_MESSAGE_ID:
            raise FriDecodeError(
                f"message identifier 0x{pb.header.messageIdentifier:x} is not the LBR "
                f"command message 0x{COMMAND_MESSAGE_ID:x}"
            )
        message = CommandMessage(
            sequence_counter=pb.header.sequenceCounter,
            reflected_sequence_counter=pb.header.reflectedSequenceCounter,
            message_identifier=pb.header.messageIdentifier,
        )
        if pb.HasField("commandData"):
            data = pb.commandData
            message.joint_position = _get_joints(data, "jointPosition")
            message.joint_torque = _get_joints(data, "jointTorque")
            if data.HasField("cartesianWrenchFeedForward"):
                wrench = np.array(data.cartesianWrenchFeedForward.element, dtype=float)
                if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
                    raise FriDecodeError("cartesianWrenchFeedForward must be 6 finite values")
                message.wrench = wrench
        return message


def _set_vector(container, field: str, values, size: int) -> None:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.shape != (size,):
        raise ValueError(f"{field} must have {size} values, got {array.shape}")
    getattr(container, field).element.extend(array.tolist())


def _get_vector(container, field: str, size: int) -> Optional[np.ndarray]:
    if not container.HasField(field):
        return None
    values = list(getattr(container, field).element)
    if len(values) != size or not math.isfinite(sum(values)):
        raise FriDecodeError(f"{field} must be {size} finite values, got {len(values)}")
    return np.array(values, dtype=float)
