"""fri-sim's side of the UDP link: the socket, the client's replies received and checked, the datagrams sent.

:class:`RobotLink` is a mixin of ``fri_sim/robot.py``'s ``FriRobotSimulator``.
It binds the robot's socket and reads every datagram waiting on it with the
kernel's receive time stamp (``stations/fri/udp.py``); datagrams from another
host than the client (or, with ``strict_client``, another port) are counted
and dropped, and the rest go through the fault injector of
``fri_sim/faults.py`` (in lockstep on robot time, noting the newest message a
reply reflects).  A reply that comes out of the injector is decoded and
checked (``_handle_datagram``): while commanding, the client
command mode's consistency check of ``fri_sim/joint_control.py`` (torque mode
wants jointPosition and jointTorque, position mode jointPosition only, within
the axis step limit); a valid one is entered in the reply book of
``fri_sim/replies.py``.  The messages to the client leave by
``_send_raw``.  Its log lines are the simulator's
(``drake_energy_ctrl.fri_sim.robot``).
"""

import logging
import socket

import numpy as np

from drake_energy_ctrl.stations.fri.codec import FriDecodeError, SessionState
from drake_energy_ctrl.stations.fri.udp import DatagramReader
from drake_energy_ctrl.fri_sim.joint_control import reply_problem

_log = logging.getLogger("drake_energy_ctrl.fri_sim.robot")


class RobotLink:
    """The socket side of the simulator (needs ``config``, ``stats``, ``_codec``, ``_faults``, ``_book``,
    ``_sent_states``)."""

    def _open_link(self) -> None:
        """Bind the robot's socket (non-blocking) and resolve the client's address."""
        c = self.config
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((c.bind_host, c.port))
        self._sock.setblocking(False)
        self._reader = DatagramReader(self._sock, 4096)
        self._client = (socket.gethostbyname(c.client_host), int(c.client_port))
        self._peer = None  # (host, port) the replies come from, once one has

    _q_cmd_applied = None  # position mode: the joint position the controller follows (None: not commanding)

    def _handle_datagram(self, data: bytes, arrival: float, state: SessionState):
        """Check one reply that reached the robot; return it if valid.

        The reply is judged by the session state of the message it answers (its reflected sequence
        counter), not the robot's state when it arrives: a reply to a MONITORING_READY message that
        comes after the robot moved to COMMANDING_WAIT rightly carries no torque.  A reply to a
        message the robot never sent (or one older than it keeps) is judged by the current ``state``.
        """
        try:
            command = self._codec.decode_command(data)
        except FriDecodeError as error:
            self.stats.invalid_replies += 1
            _log.warning("fri-sim: invalid reply (%s)", error)
            return None
        state = self._sent_states.get(command.reflected_sequence_counter, state)
        if state in (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE):
            # The client command mode's consistency check, every time: torque
            # mode wants position and torque, position mode position only.
            problem = reply_problem(self.config.client_command_mode, command.joint_position, command.joint_torque)
            if problem is None and self._position_mode and self._q_cmd_applied is not None:
                problem = self._joint_control.axis_delta_problem(command.joint_position, self._q_cmd_applied)
            if problem is not None:
                self.stats.invalid_replies += 1
                _log.warning("fri-sim: reply %d %s in %s", command.sequence_counter, problem, state.name)
                return None
            if self._position_mode:
                self._q_cmd_applied = np.asarray(command.joint_position, dtype=float)
        self._book.replied(command.reflected_sequence_counter, arrival)
        self.stats.replies += 1
        return command

    def _drain_socket(self, session_time):
        while True:
            try:
                view, addr, arrival = self._reader.read()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as error:  # e.g. ICMP port unreachable surfaced on Linux
                _log.debug("fri-sim: recvfrom: %s", error)
                continue
            data = bytes(view)  # it may wait in the link's queue (faults)
            if addr[0] != self._client[0] or (self.config.strict_client and addr[1] != self._client[1]):
                self.stats.foreign_datagrams += 1
                if self.stats.foreign_datagrams == 1:
                    self._warn_foreign(addr)
                continue
            self._note_peer(addr)
            if self.config.lockstep:
                # Lockstep: the link's delays are robot time, and the tick
                # waits until the reply it expects has come off the socket.
                try:
                    reflected = self._codec.decode_command(data).reflected_sequence_counter
                    self._arrived_upto = max(self._arrived_upto, reflected)
                except FriDecodeError:
                    pass
                self._faults.receive(data, session_time, session_time)
            else:
                self._faults.receive(data, arrival, session_time)

    def _warn_foreign(self, addr) -> None:
        """Say (once a session) that datagrams from ``addr`` are ignored."""
        _log.warning("fri-sim: ignoring datagrams from %s:%d, not the client %s:%d", addr[0], addr[1], *self._client)

    def _note_peer(self, addr) -> None:
        """A reply came from ``addr``: say whom the robot commands, the first time and whenever that changes."""
        if addr[:2] != self._peer:
            self._peer = tuple(addr[:2])
            _log.info("fri-sim: replies come from %s:%d; that peer is the client it commands", *self._peer)

    def _send_raw(self, data: bytes):
        try:
            self._sock.sendto(data, self._client)
        except OSError as error:  # client not there yet: ICMP refused
            _log.debug("fri-sim: sendto: %s", error)
