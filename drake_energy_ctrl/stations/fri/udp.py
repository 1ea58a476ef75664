"""Reading FRI datagrams: one preallocated buffer, and the kernel's arrival time of each datagram.

Both ends of the FRI link (``stations/fri/client.py`` and ``fri_sim/link.py``)
read through :class:`DatagramReader`.  It receives into one buffer allocated
once (``recvmsg_into``), so the 1 kHz loop does not allocate a new bytes
object per message, and on Linux it asks the kernel for each datagram's
receive time stamp (``SO_TIMESTAMPNS``).  The arrival time it returns is
therefore when the datagram reached the socket, not when a busy loop got
round to reading it: the client's watchdog and the robot's reply deadlines
measure the real latency.  Elsewhere the arrival is the time of the read.
"""

from __future__ import annotations

import math
import select
import socket
import struct
import sys
import time

#: Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS); Python's socket module does not name it.
SO_TIMESTAMPNS = 35
_TIMESPEC = struct.Struct("@qq")
_ANCILLARY = 64


class DatagramReader:
    """Reads one datagram at a time from ``sock`` into a reused buffer of ``size`` bytes.

    The socket is put in non-blocking mode for good (no mode switch, and its
    system calls, per message): :meth:`wait` blocks until a datagram is
    queued (``poll``), :meth:`read` returns ``(data, address, arrival)`` of
    one: ``data`` a memoryview of the buffer, valid until the next read (copy
    it to keep it), ``arrival`` on the ``time.perf_counter()`` clock.
    :meth:`read` raises what ``recvmsg_into`` raises (``BlockingIOError``
    when nothing is queued, ``OSError``).
    """

    def __init__(self, sock: socket.socket, size: int = 2048):
        self._sock = sock
        self._buffer = bytearray(size)
        self._view = memoryview(self._buffer)
        sock.setblocking(False)
        self._poll = select.poll()
        self._poll.register(sock.fileno(), select.POLLIN | select.POLLERR)
        self.kernel_stamps = False
        if sys.platform.startswith("linux"):
            try:
                sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
                self.kernel_stamps = True
            except OSError:
                pass

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` s until a datagram (or an error) is queued; False on timeout."""
        try:
            return bool(self._poll.poll(max(0, math.ceil(1e3 * timeout))))
        except InterruptedError:
            return False

    def read(self):
        if not self.kernel_stamps:
            size, address = self._sock.recvfrom_into(self._buffer)
            return self._view[:size], address, time.perf_counter()
        size, ancillary, _, address = self._sock.recvmsg_into([self._buffer], _ANCILLARY)
        now = time.perf_counter()
        for level, kind, payload in ancillary:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) >= _TIMESPEC.size:
                sec, nsec = _TIMESPEC.unpack_from(payload)
                queued = time.time() - (sec + 1e-9 * nsec)  # the kernel's clock is CLOCK_REALTIME
                return self._view[:size], address, now - min(max(queued, 0.0), 1.0)
        return self._view[:size], address, now
