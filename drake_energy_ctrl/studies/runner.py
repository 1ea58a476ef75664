"""One runner for many independent runs: serial, an embedded Dask cluster, or an existing one.

``sweep``, ``tune``, ``trials`` and ``reproduce`` all hand their work here as a
list of *tasks*: plain mappings (strings, numbers, lists; a scenario travels as
its YAML text) with a unique ``key``, and the dotted name of a module-level
function ``"package.module:function"`` that turns one task into one *row* (a
mapping of metrics).  A worker imports the package and rebuilds everything
from the task, so nothing is pickled that a worker on another machine could
not rebuild.

Engines (:class:`Engine`):

- ``workers=0``: serial, in this process (debugging, and the reference the
  equality tests compare with);
- ``workers=None`` (default) or ``N``: an embedded ``distributed.LocalCluster``
  on this machine, N worker processes with one thread each (default: the
  machine's cores), started and stopped by the runner, on 127.0.0.1;
- ``scheduler="tcp://HOST:8786"``: the same job on an existing Dask cluster
  (``dask scheduler`` and ``dask worker tcp://HOST:8786`` started by hand; the
  workers must be able to import ``drake_energy_ctrl``).

Rows stream to disk as they finish: each one is appended (and flushed) to
``DIR/rows.jsonl``, an append-only journal that an interruption cannot
corrupt; at the end, and on an interruption, the journal is written as the
table ``DIR/table.parquet`` (with pyarrow) or ``DIR/table.csv`` (without).
``resume=True`` reads the journal and skips the tasks that have a row there (the
same key and the same task data: a changed spec runs again).
A task that raises becomes a row with ``error`` set to ``"Type: message"``
(so does a task whose worker died); the job goes on.  Every row has ``key``,
``error``, ``wall_time_s``, ``worker`` and ``task_hash``, plus the task's ``columns``.
"""

from __future__ import annotations

import csv
import hashlib
import importlib
import json
import logging
import math
import os
import socket
import sys
import time
import traceback
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

#: File names inside the output folder.
JOURNAL = "rows.jsonl"
TABLE_PARQUET = "table.parquet"
TABLE_CSV = "table.csv"

#: Columns every row has, first in the table.
BASE_COLUMNS = ("key", "error", "wall_time_s", "worker", "task_hash")


@dataclass(frozen=True)
class Engine:
    """Where the tasks run.

    Attributes:
        workers: 0 = serial in this process; None = a LocalCluster with one
            worker per core; N > 0 = a LocalCluster with N worker processes.
        scheduler: address of an existing Dask scheduler (``tcp://HOST:8786``);
            overrides ``workers``.
    """

    workers: int | None = None
    scheduler: str | None = None

    def __post_init__(self):
        if self.workers is not None and (int(self.workers) != self.workers or self.workers < 0):
            raise ValueError(f"workers: must be an integer >= 0 (0: serial), got {self.workers!r}")
        if self.scheduler is not None and "://" not in self.scheduler:
            raise ValueError(f"scheduler: must be an address like tcp://HOST:8786, got {self.scheduler!r}")

    @property
    def serial(self) -> bool:
        return self.scheduler is None and self.workers == 0

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"Dask cluster at {self.scheduler}"
        if self.serial:
            return "serial (this process)"
        return f"local Dask cluster, {self.workers or os.cpu_count()} worker process(es)"


def resolve(function: str) -> Callable[[Mapping], Mapping]:
    """The function named ``"package.module:function"``."""
    module, _, name = function.partition(":")
    if not module or not name:
        raise ValueError(f"function: must be 'package.module:function', got {function!r}")
    return getattr(importlib.import_module(module), name)


def execute(function: str, task: Mapping) -> dict:
    """Run one task where it lands (a worker or this process): its row, or its error as a row.

    Never raises for an error of the task itself.
    """
    start = time.perf_counter()
    try:
        row = dict(resolve(function)(task))
        error = None
    except Exception as e:  # a failing task is a result, never fatal to the job
        row = {}
        error = f"{type(e).__name__}: {e}".strip()
        tb = traceback.format_exc(limit=-3).strip().splitlines()
        row["traceback"] = " | ".join(line.strip() for line in tb[-4:])
    return _row(task, row, error, time.perf_counter() - start, f"{socket.gethostname()}:{os.getpid()}")


def task_hash(task: Mapping) -> str:
    """A fingerprint of the task's data: ``--resume`` keeps a row only for the very task that made it."""
    return hashlib.sha256(json.dumps(task, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _row(task: Mapping, row: Mapping, error: str | None, wall: float, worker: str) -> dict:
    out = {
        "key": str(task["key"]),
        "error": error,
        "wall_time_s": float(wall),
        "worker": worker,
        "task_hash": task_hash(task),
    }
    out.update(task.get("columns") or {})
    out.update({k: v for k, v in row.items() if k not in BASE_COLUMNS})
    return out


@dataclass
class RunSummary:
    """What a job did: its rows in task order and how many ran now (the rest were resumed)."""

    rows: list[dict]
    executed: int
    resumed: int
    failed: int
    wall_time_s: float
    table: Path | None
    engine: str

    @property
    def rate(self) -> float:
        """Tasks executed per second of wall time."""
        return self.executed / self.wall_time_s if self.wall_time_s > 0 else float("nan")


def run_tasks(
    function: str,
    tasks: Sequence[Mapping],
    out_dir=None,
    *,
    engine: Engine = Engine(),
    resume: bool = False,
    progress: bool = True,
    label: str = "runs",
) -> RunSummary:
    """Run every task with ``function`` on ``engine``; stream the rows into ``out_dir``.

    Args:
        function: ``"package.module:function"`` taking a task, returning a row.
        tasks: mappings with a unique ``key`` (and optional ``columns`` copied
            into the row); plain data only.
        out_dir: folder for ``rows.jsonl`` and the table (None: keep nothing).
        engine: where to run (:class:`Engine`).
        resume: skip the tasks whose key already has a row in ``out_dir``.
        progress: a progress bar on stderr (done/total, rate).
        label: what the bar counts.
    """
    keys = [str(t["key"]) for t in tasks]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ValueError(f"tasks: key {dup!r} appears more than once")
    resolve(function)  # fail now, not on every worker, when the name is wrong
    out = Path(out_dir) if out_dir is not None else None
    done: dict[str, dict] = {}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        journal = out / JOURNAL
        if resume:
            wanted = {str(t["key"]): task_hash(t) for t in tasks}
            done = {k: r for k, r in read_journal(journal).items() if wanted.get(k) == r.get("task_hash")}
            # Rewrite it with the whole rows only: a line cut by the interruption must not swallow the next one.
            tmp = journal.with_suffix(".tmp")
            tmp.write_text("".join(json.dumps(_plain(r)) + "\n" for r in done.values()), encoding="utf-8")
            tmp.replace(journal)
        elif journal.exists():
            journal.unlink()
    todo = [t for t in tasks if str(t["key"]) not in done]
    bar = _Progress(len(tasks), len(done), label) if progress else None
    start = time.perf_counter()
    fresh: dict[str, dict] = {}
    sink = open(out / JOURNAL, "a", encoding="utf-8") if out is not None else None
    try:
        for row in _results(function, todo, engine):
            fresh[row["key"]] = row
            if sink is not None:
                sink.write(json.dumps(_plain(row)) + "\n")
                sink.flush()
                os.fsync(sink.fileno())
            if bar:
                bar.update(row["error"] is not None)
    finally:
        if sink is not None:
            sink.close()
        if bar:
            bar.close()
        rows = [fresh.get(k) or done.get(k) for k in keys]
        rows = [r for r in rows if r is not None]
        table = write_table(rows, out) if out is not None else None
    wall = time.perf_counter() - start
    return RunSummary(
        rows=rows,
        executed=len(fresh),
        resumed=len(done),
        failed=sum(r["error"] is not None for r in rows),
        wall_time_s=wall,
        table=table,
        engine=engine.describe(),
    )


def _results(function: str, tasks: Sequence[Mapping], engine: Engine) -> Iterable[dict]:
    """Rows as they finish, on the engine."""
    if not tasks:
        return
    if engine.serial:
        for task in tasks:
            yield execute(function, task)
        return
    from distributed import Client, LocalCluster, as_completed

    # Dask's own INFO lines (and its noise while a cluster shuts down) would bury the progress bar.
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    cluster = None
    try:
        if engine.scheduler is None:  # its HTTP endpoint on a free port: 8787 may be another cluster's
            n = engine.workers or os.cpu_count() or 1
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=":0",
                silence_logs=logging.CRITICAL,
            )
        client = Client(cluster if cluster is not None else engine.scheduler)
    except BaseException:
        if cluster is not None:
            cluster.close()
        quiet.setLevel(level)
        raise
    try:
        # Keys unique per job: a shared scheduler may hold the same task keys for another job.
        job = uuid.uuid4().hex[:8]
        futures = {
            client.submit(execute, function, dict(task), key=f"{task['key']}-{job}", pure=False): task for task in tasks
        }
        for future in as_completed(futures):
            try:
                yield future.result()
            except Exception as e:  # the worker died or the result could not travel back
                yield _row(futures[future], {}, f"{type(e).__name__}: {e}".strip(), float("nan"), "lost")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        quiet.setLevel(level)


def read_journal(path) -> dict[str, dict]:
    """The rows of a journal by key; a last line cut by an interruption is dropped."""
    rows = {}
    path = Path(path)
    if not path.exists():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        rows[str(row["key"])] = row
    return rows


def _plain(row: Mapping) -> dict:
    """Numpy scalars as Python numbers (non-finite floats stay NaN/Infinity, which ``json`` reads back)."""
    return {k: (v.item() if hasattr(v, "item") and not isinstance(v, (list, dict, str)) else v) for k, v in row.items()}


def columns_of(rows: Sequence[Mapping]) -> list[str]:
    """Every column, the base ones first, the rest in order of appearance."""
    cols = list(BASE_COLUMNS)
    for r in rows:
        cols.extend(k for k in r if k not in cols)
    return cols


def write_table(rows: Sequence[Mapping], out_dir) -> Path:
    """The rows as ``table.parquet`` (pyarrow installed) or ``table.csv``; lists and mappings as JSON text."""
    out = Path(out_dir)
    cols = columns_of(rows)
    data = {c: [_cell(r.get(c)) for r in rows] for c in cols}
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        path = out / TABLE_CSV
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for i in range(len(rows)):
                w.writerow(["" if data[c][i] is None else data[c][i] for c in cols])
        return path
    arrays = {}
    for c in cols:
        values = data[c]
        kinds = {type(v) for v in values if v is not None}
        if kinds and kinds <= {int, float} and kinds != {int}:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        arrays[c] = pa.array(values) if kinds else pa.array(values, type=pa.null())
    path = out / TABLE_PARQUET
    pq.write_table(pa.table(arrays), path)
    return path


def _cell(v):
    if isinstance(v, (list, dict, tuple)):
        return json.dumps(v)
    if hasattr(v, "item") and not isinstance(v, str):
        return v.item()
    return v


def read_table(out_dir) -> list[dict]:
    """The table a job wrote into ``out_dir`` (Parquet or CSV) as a list of rows."""
    out = Path(out_dir)
    if (out / TABLE_PARQUET).exists():
        import pyarrow.parquet as pq

        return pq.read_table(out / TABLE_PARQUET).to_pylist()
    with open(out / TABLE_CSV, newline="", encoding="utf-8") as f:
        return [{k: _parse_csv(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _parse_csv(v: str):
    if v == "":
        return None
    for kind in (int, float):
        try:
            return kind(v)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(v, v)


class _Progress:
    """done/total, failures and the rate, on stderr: a bar on a terminal, a line per 10 % elsewhere."""

    def __init__(self, total: int, already: int, label: str, stream=None, width: int = 30):
        self._total, self._done, self._failed = total, already, 0
        self._already, self._label, self._width = already, label, width
        self._stream = stream or sys.stderr
        self._tty = self._stream.isatty()
        self._start = time.perf_counter()
        self._next = 0.0
        self._show()

    def update(self, failed: bool) -> None:
        self._done += 1
        self._failed += int(failed)
        self._show()

    def _show(self) -> None:
        frac = self._done / self._total if self._total else 1.0
        elapsed = time.perf_counter() - self._start
        rate = (self._done - self._already) / elapsed if elapsed > 0 else 0.0
        text = f"{self._done}/{self._total} {self._label}, {self._failed} failed, {rate:.2f}/s ({elapsed:.0f} s)"
        if self._tty:
            filled = int(round(frac * self._width))
            self._stream.write(f"\r[{'#' * filled}{'-' * (self._width - filled)}] {text}")
            self._stream.flush()
        elif frac >= self._next:
            self._stream.write(f"  {text}\n")
            self._next = math.floor(frac * 10 + 1) / 10

    def close(self) -> None:
        if self._tty:
            self._stream.write("\n")
