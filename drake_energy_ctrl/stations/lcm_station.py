"""The LCM station: an iiwa behind Drake's LCM driver (``robot: !Lcm``), torque only.

For Drake users who run RobotLocomotion's drake-iiwa-driver (``kuka_driver
--torque_only``, Sunrise app ``DrakeFRITorqueOnlyDriver``): the driver talks
FRI to the robot and LCM to us.  The station wires Drake's own systems:

- ``LcmSubscriberSystem`` (``lcmt_iiwa_status`` on ``LcmConfig.status_channel``)
  -> ``IiwaStatusReceiver`` -> the station's measured ports;
- ``torque_commanded`` -> ``IiwaCommandSender`` (``IiwaControlMode.kTorqueOnly``)
  -> ``LcmPublisherSystem`` (``lcmt_iiwa_command`` on ``command_channel``,
  every ``LcmConfig.period``).

As with the KUKA itself, the driver side adds gravity compensation (the real
robot in torque mode, or Drake's ``SimIiwaDriver`` in ``torque_only`` mode),
so ``compensates_gravity = True`` and the controller must not add it.

Pacing.  With its own LCM (``lcm=None``: the URL of ``LcmConfig``, another
process publishes the status), the station is paced by the driver's status
messages, as the FRI station is by the robot's: a :class:`LcmStatusPacer`
blocks each period until a new status message has arrived (at most
``receive_timeout``; then it logs and goes on with the last one), and the
first update waits up to ``startup_timeout`` for the first message, so the
outputs never start at zero.  Run the simulator with target realtime rate 0.
With a shared ``lcm`` (a robot simulated in the same diagram, e.g. over
``memq://``), it is not paced: the diagram's ``LcmInterfaceSystem`` pumps the
messages and the simulator must keep time itself.

Latency: the command published at time t is computed from the status held at
t (Drake's publish events run before the updates at t), i.e. one period after
that status arrived.
"""

from __future__ import annotations

import logging
import time
from typing import Optional

from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.manipulation import IiwaCommandSender, IiwaControlMode, IiwaStatusReceiver
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import Gain

from drake.lcmt_iiwa_command import lcmt_iiwa_command
from drake.lcmt_iiwa_status import lcmt_iiwa_status

from drake_energy_ctrl.robot.model import NUM_JOINTS
from drake_energy_ctrl.stations.interface import (
    POSITION_MEASURED,
    TORQUE_COMMANDED,
    TORQUE_EXTERNAL,
    TORQUE_MEASURED,
    VELOCITY_ESTIMATED,
)
from drake_energy_ctrl.stations.lcm_config import LcmConfig

_log = logging.getLogger(__name__)

#: Sign of the iiwa's torques in lcmt_iiwa_status relative to Drake's convention
#: (positive torque = positive acceleration): the KUKA reports the measured
#: (and commanded) joint torque negated, the external torque not (Drake's
#: manipulation README, "Conventions"; SimIiwaDriver reproduces it).
IIWA_STATUS_TORQUE_SIGN = -1.0

#: Extra status ports exported besides the interface ones.
EXTRA_OUTPUTS = ("position_commanded", "torque_commanded_measured", "time_measured")


class LcmStatusPacer(LeafSystem):
    """Blocks each period until a new ``lcmt_iiwa_status`` message has arrived.

    It handles the LCM subscriptions itself (so the status subscriber sees the
    message in the same update), counting messages on the status channel.

    .. pydrake_system::

        name: LcmStatusPacer
        output_ports:
        - status_count

    - ``status_count`` (1): status messages received so far.
    """

    def __init__(
        self, lcm: DrakeLcmInterface, channel: str, period: float, receive_timeout: float, startup_timeout: float
    ):
        super().__init__()
        self._lcm = lcm
        self._count = 0
        self._used = 0
        self._receive_timeout = float(receive_timeout)
        self._startup_timeout = float(startup_timeout)
        self._missed = 0
        self._last_report = -1e9
        lcm.Subscribe(channel=channel, handler=self._on_message)
        self._state = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        # Unrestricted, so it runs before the subscriber's own (discrete or
        # unrestricted) initialization copies the received message in.
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclareVectorOutputPort(
            "status_count",
            1,
            lambda context, output: output.SetFromVector(context.get_discrete_state(self._state).value()),
            prerequisites_of_calc={self.xd_ticket()},
        )

    def _on_message(self, data: bytes) -> None:
        self._count += 1

    def _wait(self, timeout: float) -> bool:
        deadline = time.perf_counter() + timeout
        while self._count == self._used:
            remaining = deadline - time.perf_counter()
            if remaining <= 0.0:
                return False
            # Poll, sleeping in between: pydrake's HandleSubscriptions holds
            # the GIL while it blocks.
            if self._lcm.HandleSubscriptions(0) == 0:
                time.sleep(min(remaining, 5e-5))
        self._used = self._count
        return True

    def _initialize(self, context, state):
        if not self._wait(self._startup_timeout):
            _log.error(
                "LCM: no status message within %.1f s; the station outputs zeros until one arrives",
                self._startup_timeout,
            )
        state.get_mutable_discrete_state(self._state).SetFromVector([self._count])

    def _update(self, context, discrete_state):
        if not self._wait(self._receive_timeout):
            self._missed += 1
            now = time.monotonic()
            if now - self._last_report > 1.0:
                self._last_report = now
                _log.warning(
                    "LCM: no status message within %.0f ms (%d missed so far); holding the last one",
                    1e3 * self._receive_timeout,
                    self._missed,
                )
        discrete_state.get_mutable_vector(self._state).SetFromVector([self._count])


class LcmStation(Diagram):
    """An iiwa behind Drake's LCM iiwa driver in torque-only mode, with the station ports.

    .. pydrake_system::

        name: LcmStation
        input_ports:
        - torque_commanded
        output_ports:
        - position_measured
        - velocity_estimated
        - torque_measured
        - torque_external
        - position_commanded
        - torque_commanded_measured
        - time_measured

    - ``torque_commanded`` (7): superposed joint torque without gravity, N m,
      sent as ``lcmt_iiwa_command.joint_torque`` (no joint positions: torque only).
    - ``position_measured`` (7, rad), ``velocity_estimated`` (7, rad/s, the
      driver's filtered estimate), ``torque_measured`` (7, N m),
      ``torque_external`` (7, N m): the last ``lcmt_iiwa_status``; all zero
      until the first message.  ``torque_measured`` is the status value times
      :data:`IIWA_STATUS_TORQUE_SIGN` (the iiwa reports it negated), so it is in
      Drake's convention like the simulated station's.
    - ``position_commanded`` (7, rad), ``torque_commanded_measured`` (7, N m,
      the status' ``joint_torque_commanded``, sign-corrected likewise: the
      command plus the driver's gravity compensation), ``time_measured``
      (1, s): the rest of the status.
    """

    #: The driver side (KUKA or SimIiwaDriver) adds gravity compensation.
    compensates_gravity = True

    def __init__(
        self,
        config: LcmConfig,
        *,
        lcm: Optional[DrakeLcmInterface] = None,
        paced: Optional[bool] = None,
        receive_timeout: float = 0.1,
        startup_timeout: float = 10.0,
    ):
        """Args:
        config: URL, channels and command period (s).
        lcm: an existing ``DrakeLcm`` to share (e.g. with a simulated driver
            in the same diagram, where an ``LcmInterfaceSystem`` around it
            pumps the messages); None: the station makes
            ``DrakeLcm(config.url)``.
        paced: block on the status messages each period (see the module
            docstring); default: True with its own LCM, False with a shared one.
        receive_timeout: longest wait for one status message when paced, s.
        startup_timeout: longest wait for the first status message when paced, s.
        """
        super().__init__()
        config.validate()
        own = lcm is None
        self._lcm = DrakeLcm(config.url) if own else lcm
        paced = own if paced is None else paced
        builder = DiagramBuilder()
        lcm_for_systems = self._lcm
        if own and not paced:
            # Someone has to pump the subscriptions during the simulation.
            builder.AddNamedSystem("lcm", LcmInterfaceSystem(self._lcm))
        if paced:
            builder.AddNamedSystem(
                "pacer",
                LcmStatusPacer(self._lcm, config.status_channel, config.period, receive_timeout, startup_timeout),
            )

        subscriber = builder.AddNamedSystem(
            "status_subscriber",
            LcmSubscriberSystem.Make(
                channel=config.status_channel, lcm_type=lcmt_iiwa_status, lcm=lcm_for_systems, use_cpp_serializer=True
            ),
        )
        receiver = builder.AddNamedSystem("status_receiver", IiwaStatusReceiver(NUM_JOINTS))
        sender = builder.AddNamedSystem("command_sender", IiwaCommandSender(NUM_JOINTS, IiwaControlMode.kTorqueOnly))
        publisher = builder.AddNamedSystem(
            "command_publisher",
            LcmPublisherSystem.Make(
                channel=config.command_channel,
                lcm_type=lcmt_iiwa_command,
                lcm=lcm_for_systems,
                publish_period=config.period,
                use_cpp_serializer=True,
            ),
        )
        builder.Connect(subscriber.get_output_port(), receiver.GetInputPort("lcmt_iiwa_status"))
        builder.Connect(sender.GetOutputPort("lcmt_iiwa_command"), publisher.get_input_port())

        builder.ExportInput(sender.GetInputPort("torque"), TORQUE_COMMANDED)
        for name in (POSITION_MEASURED, VELOCITY_ESTIMATED, TORQUE_EXTERNAL, "position_commanded", "time_measured"):
            builder.ExportOutput(receiver.GetOutputPort(name), name)
        for source, name in ((TORQUE_MEASURED, TORQUE_MEASURED), ("torque_commanded", "torque_commanded_measured")):
            flip = builder.AddNamedSystem(f"{name}_sign", Gain(IIWA_STATUS_TORQUE_SIGN, NUM_JOINTS))
            builder.Connect(receiver.GetOutputPort(source), flip.get_input_port())
            builder.ExportOutput(flip.get_output_port(), name)
        builder.BuildInto(self)
        self._config = config
        self._paced = paced

    @property
    def lcm(self) -> DrakeLcmInterface:
        """The LCM interface the station publishes and subscribes on."""
        return self._lcm

    @property
    def paced(self) -> bool:
        return self._paced

    @property
    def config(self) -> LcmConfig:
        return self._config


def add_lcm_station(
    builder: DiagramBuilder,
    config: LcmConfig,
    *,
    name: str = "station",
    lcm: Optional[DrakeLcmInterface] = None,
    paced: Optional[bool] = None,
) -> LcmStation:
    """Build an :class:`LcmStation`, add it to ``builder`` as ``name`` and return it."""
    station = LcmStation(config, lcm=lcm, paced=paced)
    station.set_name(name)
    builder.AddSystem(station)
    return station


__all__ = ["IIWA_STATUS_TORQUE_SIGN", "LcmConfig", "LcmStation", "LcmStatusPacer", "add_lcm_station"]
