"""Logs that survive: a run's samples written to disk while it runs, merged after a stop or a kill.

:class:`LogStream` moves the loggers' new samples (``wiring/log_signals.py``)
into ``<out>/log.parts/NNNNNN.npz`` after every chunk of simulated time, each
part written to a temporary name and renamed, so a part is complete or absent
and an interrupted or killed run keeps what it logged (memory stays bounded
too); :func:`merge_parts` merges the parts of a run that could not
(``load_log`` of ``wiring/logs.py`` calls it when no ``log.npz`` was written).
A hardware station's receive record (FRI) joins the log as ``fri_rx_*``
arrays, one row per received message (:func:`add_received`), with
:func:`received_gaps`, the robot messages never seen before each one.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from drake_energy_ctrl.wiring.log_signals import RunLog, _present, _read_loggers, shape_log


#: Prefix of the per-message arrays of a hardware station's receive record.
RECEIVED_PREFIX = "fri_rx_"


class LogStream:
    """Writes a run's log to disk while it runs, so that an interrupted run keeps what it logged.

    After every chunk of simulated time, :meth:`flush` moves the loggers' new
    samples (and the new rows of the station's receive record, if it has
    one) into ``<out>/<stem>.parts/NNNNNN.npz`` (written to a temporary name,
    then renamed: a part is complete or absent) and clears the loggers, so
    memory stays bounded too.  :meth:`collect` merges everything into a
    ``RunLog``; ``save_log`` then writes ``<stem>.npz`` and :meth:`remove`
    deletes the parts.  A run killed before that (SIGKILL, power) leaves the
    parts and ``scenario.yaml``; :func:`load_log` merges them.
    """

    def __init__(self, built, out_dir, stem: str = "log"):
        self._built = built
        self._dir = Path(out_dir) / f"{stem}.parts"
        if self._dir.exists():
            shutil.rmtree(self._dir)
        self._dir.mkdir(parents=True)
        (self._dir / "scenario.yaml").write_text(built.model.scenario_yaml or "")
        self._count = 0
        self._received_rows = 0
        self._chunks = []
        self._carry = {}  # signal -> (times, rows) logged after the last sample every signal has

    @property
    def folder(self) -> Path:
        return self._dir

    def flush(self, root_context, final: bool = False) -> None:
        """Write the samples logged since the last flush as one part; clear the loggers."""
        raw, times = _read_loggers(self._built.loggers, root_context)
        for name in raw:
            carry_t, carry_x = self._carry.pop(name, (np.zeros(0), None))
            if carry_x is not None:
                raw[name] = np.concatenate([carry_x, raw[name]])
            times[name] = np.concatenate([carry_t, times[name]])
        for sink in {id(s): s for s in (getattr(g, "sink", g) for g in self._built.loggers.values())}.values():
            sink.FindMutableLog(root_context).Clear()
        # A run stopped inside a step (Ctrl-C) may have published some loggers of
        # that step but not all: write the samples every signal has, keep the rest.
        n = min((len(t) for t in times.values()), default=0)
        time = next(iter(times.values()))[:n] if times else np.zeros(0)
        for name in raw:
            if len(times[name]) > n:
                self._carry[name] = (times[name][n:], raw[name][n:])
            raw[name] = raw[name][:n]
        arrays = {f"log_{name}": x for name, x in raw.items()}
        arrays["time"] = time if time is not None else np.zeros(0)
        arrays.update(self._received(final))
        if not len(arrays["time"]) and not any(k.startswith(RECEIVED_PREFIX) and len(v) for k, v in arrays.items()):
            return
        self._chunks.append(arrays)
        tmp = self._dir / f".{self._count:06d}.tmp"
        with tmp.open("wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, self._dir / f"{self._count:06d}.npz")
        self._count += 1

    def _received(self, final: bool) -> dict:
        """The station's receive-record rows not yet written (all but the newest, whose reply may be pending)."""
        received_log = getattr(self._built.station, "received_log", None)
        if received_log is None:
            return {}
        rows = received_log(since=self._received_rows)
        n = len(next(iter(rows.values()))) if rows else 0
        keep = n if final else max(0, n - 1)
        self._received_rows += keep
        return {RECEIVED_PREFIX + k: v[:keep] for k, v in rows.items()}

    def collect(self) -> RunLog:
        """Every part written so far, merged into one ``RunLog``."""
        return _merge(self._built.model, self._chunks, present=_present(self._built))

    def remove(self) -> None:
        shutil.rmtree(self._dir, ignore_errors=True)


def merge_parts(folder) -> RunLog:
    """The ``RunLog`` of the parts in ``folder`` (a run's ``log.parts/``), in order; a torn last part is skipped."""
    from drake_energy_ctrl.wiring.run_model import RunModel

    folder = Path(folder)
    text = (folder / "scenario.yaml").read_text() if (folder / "scenario.yaml").exists() else ""
    model = RunModel.from_yaml(text) if text else None
    chunks = []
    for part in sorted(folder.glob("[0-9]*.npz")):
        try:
            with np.load(part, allow_pickle=False) as data:
                chunks.append({k: data[k] for k in data.files})
        except (OSError, ValueError, EOFError):  # cannot happen with the rename, but a disk may fail
            break
    if model is None:
        raise ValueError(f"{folder}: no scenario.yaml, cannot name the log's axes")
    return _merge(model, chunks)


def _merge(model, chunks: list, present=None) -> RunLog:
    names = [k for k in (chunks[0] if chunks else {}) if k.startswith("log_")]
    raw = {k[len("log_") :]: np.concatenate([c[k] for c in chunks]) for k in names}
    time = np.concatenate([c["time"] for c in chunks]) if chunks else np.zeros(0)
    log = shape_log(model, raw, time, present=present)
    received = sorted({k for c in chunks for k in c if k.startswith(RECEIVED_PREFIX)})
    for key in received:
        log[key] = np.concatenate([c[key] for c in chunks if key in c])
    if received and f"{RECEIVED_PREFIX}sequence_counter" in log:
        log[f"{RECEIVED_PREFIX}gap"] = received_gaps(log[f"{RECEIVED_PREFIX}sequence_counter"])
    return log


def add_received(log: RunLog, station) -> RunLog:
    """Add the station's receive record (``fri_rx_*``, with ``fri_rx_gap``) to ``log``, if it keeps one."""
    received_log = getattr(station, "received_log", None)
    if received_log is not None:
        for key, value in received_log().items():
            log[RECEIVED_PREFIX + key] = value
        log[f"{RECEIVED_PREFIX}gap"] = received_gaps(log[f"{RECEIVED_PREFIX}sequence_counter"])
    return log


def received_gaps(sequence_counter) -> np.ndarray:
    """Robot messages never seen just before each received one: counter step from the newest earlier one, minus 1.

    0 for the first message, for duplicates and for reordered ones (counted
    where the gap opened); the sum is the number of messages lost on the way.
    """
    seq = np.asarray(sequence_counter, dtype=float)
    gaps = np.zeros(len(seq))
    newest = None
    for i, s in enumerate(seq):
        if not np.isfinite(s):
            continue
        if newest is not None:
            step = (int(s) - int(newest)) & 0xFFFFFFFF
            if 1 < step < (1 << 31):
                gaps[i] = step - 1
            if step >= (1 << 31) and step > (1 << 32) - 1000:  # an older one
                continue
        newest = s
    return gaps
