"""FRI messages as plain Python dataclasses: the message layouts, enums and constants both sides share.

:class:`MonitoringMessage` (robot -> client, ``FRIMonitoringMessage``) and
:class:`CommandMessage` (client -> robot, ``FRICommandMessage``) hold the
fields of KUKA's FRI messages in SI units, as the project's schemas
``stations/fri/fri_messages.proto`` (FRI 1.x) and ``stations/fri/fri_messages_v2.proto``
(FRI 2.x) define them (docs/user/fri_station.md lists the fields and versions);
the enums are the schemas' enums (``FRISessionState``, ``FRIConnectionQuality``, ...).
Every decoding rejection is a :class:`FriDecodeError`.  No protobuf here: the
codecs (``stations/fri/protobuf_codec.py``, ``stations/fri/codec.py``) map these
to datagrams and back.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Optional

import numpy as np

#: Joint count of every LBR (``LBRState::NUMBER_OF_JOINTS``).
NUM_JOINTS = 7
#: ``messageIdentifier`` of an LBR monitoring message (robot -> client).
MONITORING_MESSAGE_ID = 0x245142
#: ``messageIdentifier`` of an LBR command message (client -> robot).
COMMAND_MESSAGE_ID = 0x34001
#: Largest FRI datagram either side sends or accepts, bytes (framing included).
MAX_DATAGRAM_SIZE = 1500


class SessionState(enum.IntEnum):
    """``FRISessionState``: who may command what."""

    IDLE = 0
    MONITORING_WAIT = 1
    MONITORING_READY = 2
    COMMANDING_WAIT = 3
    COMMANDING_ACTIVE = 4


class ConnectionQuality(enum.IntEnum):
    """``FRIConnectionQuality``; GOOD or better is needed to start commanding."""

    POOR = 0
    FAIR = 1
    GOOD = 2
    EXCELLENT = 3


class SafetyState(enum.IntEnum):
    NORMAL_OPERATION = 0
    SAFETY_STOP_LEVEL_0 = 1
    SAFETY_STOP_LEVEL_1 = 2
    SAFETY_STOP_LEVEL_2 = 3


class OperationMode(enum.IntEnum):
    TEST_MODE_1 = 0
    TEST_MODE_2 = 1
    AUTOMATIC_MODE = 2


class DriveState(enum.IntEnum):
    OFF = 0
    TRANSITIONING = 1
    ACTIVE = 2


class ControlMode(enum.IntEnum):
    POSITION_CONTROLMODE = 0
    CARTESIAN_IMPEDANCE_CONTROLMODE = 1
    JOINT_IMPEDANCE_CONTROLMODE = 2
    NO_CONTROLMODE = 3


class ClientCommandMode(enum.IntEnum):
    NO_COMMAND_MODE = 0
    POSITION = 1
    WRENCH = 2
    TORQUE = 3


class OverlayType(enum.IntEnum):
    NO_OVERLAY = 0
    JOINT = 1
    CARTESIAN = 2


class FriDecodeError(ValueError):
    """A datagram that is not a usable FRI message of the expected kind."""


@dataclasses.dataclass
class MonitoringMessage:
    """One robot -> client message (``FRIMonitoringMessage``), in SI units.

    Optional fields are ``None`` when absent on the wire.  Joint arrays are
    float arrays of shape (7,): positions in rad, torques in N m.
    """

    #: Robot's own counter (``header.sequenceCounter``).
    sequence_counter: int = 0
    #: The client's last command counter (``header.reflectedSequenceCounter``).
    reflected_sequence_counter: int = 0
    #: :class:`SessionState` value (``connectionInfo.sessionState``); ``None``
    #: on decode when ``connectionInfo`` is absent, and then not encoded.
    session_state: Optional[int] = SessionState.IDLE
    #: :class:`ConnectionQuality` value (``connectionInfo.quality``); ``None``
    #: as ``session_state``.
    quality: Optional[int] = ConnectionQuality.POOR
    #: ``connectionInfo.sendPeriod``, ms.
    send_period_ms: Optional[int] = None
    #: ``connectionInfo.receiveMultiplier``: the client answers every N-th message.
    receive_multiplier: Optional[int] = None
    #: ``robotInfo.numberOfJoints``.
    number_of_joints: Optional[int] = None
    #: :class:`SafetyState` value.
    safety_state: Optional[int] = None
    #: :class:`DriveState` value per joint (empty when absent).
    drive_states: tuple = ()
    #: :class:`OperationMode` value.
    operation_mode: Optional[int] = None
    #: :class:`ControlMode` value.
    control_mode: Optional[int] = None
    #: ``monitorData.measuredJointPosition``, rad.
    measured_joint_position: Optional[np.ndarray] = None
    #: ``monitorData.measuredTorque``, N m.
    measured_torque: Optional[np.ndarray] = None
    #: ``monitorData.commandedJointPosition`` (1.x only), rad.
    commanded_joint_position: Optional[np.ndarray] = None
    #: ``monitorData.commandedTorque``, N m.
    commanded_torque: Optional[np.ndarray] = None
    #: ``monitorData.externalTorque``, N m.
    external_torque: Optional[np.ndarray] = None
    #: ``monitorData.timestamp`` as (sec, nanosec) of Unix time.
    timestamp: Optional[tuple] = None
    #: ``ipoData.jointPosition``: the interpolator's joint positions, rad.
    ipo_joint_position: Optional[np.ndarray] = None
    #: :class:`ClientCommandMode` value (``ipoData.clientCommandMode``).
    client_command_mode: Optional[int] = None
    #: :class:`OverlayType` value (``ipoData.overlayType``).
    overlay_type: Optional[int] = None
    #: ``ipoData.trackingPerformance``, 0..1.
    tracking_performance: Optional[float] = None
    #: ``monitorData.externalForce`` (2.7 only): [F (N), tau (N m)], shape (6,).
    external_force: Optional[np.ndarray] = None
    #: ``header.messageIdentifier``; only a test ever changes it.
    message_identifier: int = MONITORING_MESSAGE_ID

    @property
    def time(self) -> Optional[float]:
        """The robot's timestamp as Unix time, s (``None`` when absent)."""
        if self.timestamp is None:
            return None
        return self.timestamp[0] + 1e-9 * self.timestamp[1]


@dataclasses.dataclass
class CommandMessage:
    """One client -> robot message (``FRICommandMessage``), in SI units."""

    #: Client's own counter: +1 per command actually sent, from 0.
    sequence_counter: int = 0
    #: ``sequenceCounter`` of the monitoring message this command answers.
    reflected_sequence_counter: int = 0
    #: ``commandData.jointPosition``, rad, shape (7,).
    joint_position: Optional[np.ndarray] = None
    #: ``commandData.jointTorque``, N m, shape (7,) (superposed, torque mode).
    joint_torque: Optional[np.ndarray] = None
    #: ``commandData.cartesianWrenchFeedForward``: [F (N), tau (N m)], shape (6,).
    wrench: Optional[np.ndarray] = None
    #: ``header.messageIdentifier``; only a test ever changes it.
    message_identifier: int = COMMAND_MESSAGE_ID

    @property
    def has_command_data(self) -> bool:
        return self.joint_position is not None or self.joint_torque is not None or self.wrench is not None
