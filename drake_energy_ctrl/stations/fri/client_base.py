"""What the two FRI clients share: their ports, discrete state, events and session bookkeeping.

The station runs one of two clients of the same contract:
``stations/fri/client.py``'s ``FriClient`` (the exchange in Python, one per
tick) and ``stations/fri/core_client.py``'s ``FriCoreClient`` (on the compiled
core, ``stations/fri/core.py``).  :class:`FriClientBase` is the LeafSystem both
derive from: it declares the input, the discrete state (the layout of
``stations/fri/records.py``), the initialization event, the periodic update
and the periodic publish event (the reply) at the send period, and the
outputs read from that state; it keeps the garbage-collector freeze of a
session and reports a robot that never reached COMMANDING_ACTIVE.  A client
provides ``_config``, ``_h`` (the send period), ``_initialize``, ``_update``
and ``_answer``.
"""

from __future__ import annotations

import gc

import numpy as np

from pydrake.systems.framework import BasicVector, LeafSystem

from drake_energy_ctrl.stations.fri.codec import SessionState
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.records import (
    _GATE,
    _HAVE,
    _Q,
    _QUALITY,
    _SESSION,
    _STATE_SIZE,
    _STATUS0,
    _TAU,
    _TAU_EXT,
    _TAU_SENT,
    _V,
    CONNECTION_QUALITY,
    FRI_STATUS,
    FRI_STATUS_FIELDS,
    SESSION_STATE,
    TORQUE_SCALE,
    TORQUE_SENT,
    _J,
    _log,
)
from drake_energy_ctrl.stations.interface import (
    POSITION_MEASURED,
    TORQUE_COMMANDED,
    TORQUE_EXTERNAL,
    TORQUE_MEASURED,
    VELOCITY_ESTIMATED,
)


class FriClientBase(LeafSystem):
    """The ports, state and events of an FRI client (see the module docstring).

    .. pydrake_system::

        name: FriClientBase
        input_ports:
        - torque_commanded
        output_ports:
        - position_measured
        - velocity_estimated
        - torque_measured
        - torque_external
        - session_state
        - connection_quality
        - torque_scale
        - torque_sent
        - fri_status

    - ``torque_commanded`` (7): superposed joint torque (no gravity), N m.
      Unconnected = zero.
    - ``position_measured`` (7, rad), ``torque_measured`` (7, N m, the robot's
      measured joint torque times ``measured_torque_sign``), ``torque_external``
      (7, N m, the robot's external torque estimate): the last used monitoring
      message.  (The received log keeps the wire values.)
    - ``velocity_estimated`` (7, rad/s): filtered finite difference.
    - ``session_state`` (1): the robot's FRISessionState value (0..4).
    - ``connection_quality`` (1): FRIConnectionQuality value (0..3).
    - ``torque_scale`` (1): the torque gate, 0..1.
    - ``torque_sent`` (7, N m): jointTorque of the last command sent.
    - ``fri_status`` (len(FRI_STATUS_FIELDS)): counters, see
      :data:`~drake_energy_ctrl.stations.fri.records.FRI_STATUS_FIELDS`.

    All outputs depend only on the discrete state (no direct feedthrough).
    """

    _was_active = False  # a COMMANDING_ACTIVE message was answered once
    _frozen = False  # gc.freeze() called at initialization (undone by close)

    def _declare_ports(self) -> None:
        """Declare the input, the discrete state, the events at the send period ``_h`` and the outputs."""
        self._input = self.DeclareVectorInputPort(TORQUE_COMMANDED, _J)
        self._state_index = self.DeclareDiscreteState(_STATE_SIZE)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        # The reply: a publish event at the same instants, so it leaves as
        # soon as the controller has run on the message (see stations/fri/station.py).
        self.DeclarePeriodicPublishEvent(self._h, 0.0, self._answer)

        xd = {self.xd_ticket()}
        for name, part in (
            (POSITION_MEASURED, _Q),
            (VELOCITY_ESTIMATED, _V),
            (TORQUE_MEASURED, _TAU),
            (TORQUE_EXTERNAL, _TAU_EXT),
            (TORQUE_SENT, _TAU_SENT),
        ):
            self.DeclareVectorOutputPort(name, _J, self._make_calc(part), prerequisites_of_calc=xd)
        for name, index in ((SESSION_STATE, _SESSION), (CONNECTION_QUALITY, _QUALITY), (TORQUE_SCALE, _GATE)):
            self.DeclareVectorOutputPort(name, 1, self._make_calc(slice(index, index + 1)), prerequisites_of_calc=xd)
        self.DeclareVectorOutputPort(
            FRI_STATUS, len(FRI_STATUS_FIELDS), self._make_calc(slice(_STATUS0, _STATE_SIZE)), prerequisites_of_calc=xd
        )

    # ------------------------------------------------------------------ public
    @property
    def config(self) -> FriConfig:
        return self._config

    @property
    def answering(self) -> bool:
        """Whether the client answers the robot's messages now (the core: from the initialization event on)."""
        return True

    @property
    def was_active(self) -> bool:
        """Whether a COMMANDING_ACTIVE message was answered (the robot applied the station's torque)."""
        return self._was_active

    # ------------------------------------------------------------------ state
    def _make_calc(self, part):
        def calc(context, output: BasicVector):
            output.SetFromVector(context.get_discrete_state(self._state_index).value()[part])

        return calc

    def _context_state(self, context) -> np.ndarray:
        """A copy of the discrete state in ``context``."""
        return np.array(context.get_discrete_state(self._state_index).value(), copy=True)

    def _write_state(self, x: np.ndarray, discrete_state) -> None:
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)

    # ------------------------------------------------------------------ session
    def _freeze_gc(self) -> None:
        """Keep the cyclic garbage collector from walking what was built before the session.

        A full collection of a Drake diagram's objects takes milliseconds, too
        long inside the 1 kHz loop.  No collection first: it would take as long,
        and the robot is waiting.
        """
        if not self._frozen:
            gc.freeze()
            self._frozen = True

    def _unfreeze_gc(self) -> None:
        if self._frozen:
            gc.unfreeze()
            self._frozen = False

    def _report_no_commanding(self, x: np.ndarray) -> None:
        """The startup wait ran out before COMMANDING_ACTIVE (``x``: the state it left)."""
        _log.error(
            "FRI: the robot did not reach COMMANDING_ACTIVE within %.1f s (last state %s); "
            "the station keeps listening, torque gate closed",
            self._config.startup_timeout,
            SessionState(int(x[_SESSION])).name if x[_HAVE] else "no message",
        )
