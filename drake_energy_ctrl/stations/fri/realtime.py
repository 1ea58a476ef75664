"""Real-time scheduling for an FRI loop: SCHED_FIFO priority and CPU affinity of this process.

A 1 kHz robot expects each reply within its send period.  Under normal
scheduling a shared machine can hold the client back for milliseconds; under
``SCHED_FIFO`` (as drake-iiwa-driver's ``--sched_fifo``) it runs as soon as
its message comes, ahead of every normal process.  Setting it needs root or
``CAP_SYS_NICE`` (or an ``rtprio`` limit); without it :func:`use_realtime`
raises :class:`RealtimeError` with one line saying so, and the caller decides
(``scripts/bench_fri.py`` exits 2).
"""

from __future__ import annotations

import os
from typing import Iterable, Optional


class RealtimeError(RuntimeError):
    """Real-time scheduling or CPU affinity was asked for and is not available."""


def use_realtime(priority: int = 0, cpus: Optional[Iterable[int]] = None) -> None:
    """Put this process under SCHED_FIFO at ``priority`` (1-99; 0: leave it) and on ``cpus`` (None: leave it)."""
    if cpus is not None:
        cpus = sorted({int(cpu) for cpu in cpus})
        try:
            os.sched_setaffinity(0, cpus)
        except (AttributeError, OSError, ValueError) as error:
            raise RealtimeError(f"cannot pin the process to CPUs {cpus}: {error}") from None
    if priority:
        if not 1 <= int(priority) <= 99:
            raise RealtimeError(f"SCHED_FIFO priority must be 1 to 99, got {priority}")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        except AttributeError:
            raise RealtimeError("SCHED_FIFO is not available on this platform") from None
        except PermissionError:
            raise RealtimeError(
                f"not permitted to use SCHED_FIFO priority {priority} (needs root, CAP_SYS_NICE or an rtprio limit)"
            ) from None
        except OSError as error:
            raise RealtimeError(f"cannot use SCHED_FIFO priority {priority}: {error}") from None
