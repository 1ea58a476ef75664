"""Run logs: Drake loggers on every signal, collected into named arrays.

Each signal of ``SIGNALS`` is logged by a Drake ``VectorLogSink`` at the
scenario's logging period: the signals of one part of the diagram (the
station, the controller, ...) go through one ``Multiplexer`` into one sink,
since every sink costs a publish event per step whatever it logs, and each
signal is a ``SignalLog``, its rows of that sink.  After a run, ``collect_log``
turns the sinks into a ``RunLog``: a mapping of numpy arrays with the first axis over samples,
plus ``model``, the run's ``RunModel`` (names, limits, walls: everything metrics
and plots need).  A saved log keeps the scenario's YAML text, and ``load_log``
re-reads it into the same model.

Signals (N samples; n = 7 joints, P constrained points, W walls, H pushes, G hands):

=====================  ============  ==============================================
name                   shape         meaning
=====================  ============  ==============================================
time                   (N,)          s
q, v                   (N, n)        measured joint positions (rad), velocities (rad/s)
tau_commanded          (N, n)        controller command, eq. (2), N m
tau_held               (N, n)        the command the station received: with robot: !Sim {controller_period}
                                     only, tau_commanded at the last controller tick (``command_hold``), N m
tau_measured           (N, n)        torque the drives apply (incl. gravity comp.), N m
tau_external           (N, n)        station's external torque estimate, N m
tau_motion             (N, n)        spring term (scaled by lambda), N m
tau_damping            (N, n)        damping term beta B v (subtracted), N m
tau_walls              (N, n)        wall fields, N m
tau_jla                (N, n)        joint-limit field, N m
tau_coriolis           (N, n)        C(q, v) v, N m
ee_position            (N, 3)        p_WE, m
ee_desired_position    (N, 3)        p_WD, m
T, U, lambda           (N,)          kinetic energy (J), unscaled spring energy (J), energy scale
E_total                (N,)          T + lambda U, J
V_walls, V_jla         (N,)          energy stored in the wall fields, the joint-limit field, J
E_fields               (N,)          T + lambda U + V_walls + V_jla, J
beta, P_motion         (N,)          damping scale, spring power net of damping (W)
beta_printed           (N,)          eq. (15)'s beta as printed (terms/damping_injector.py)
beta_max               (N,)          the bounded form's cap on beta (terms/damping_injector.py)
P_excess               (N,)          motion power above P_max where the cap binds, W
wall_distance          (N, P, W)     signed distance of each row (a point, or a link's body) to each wall, m
body_distance          (N, B, W)     signed distance of each body's collision geometry to each wall, m
                                     (``metrics.body``, from q; NaN where a wall does not act)
sigma                  (N, P, W)     potential scale of eq. 19 (0 where the wall does not act)
link_positions         (N, P, 3)     world positions of the constrained points (a body: its link's origin), m
wall_force             (N, P, 3)     repelling force on each row, N
witness_points         (N, P, W, 3)  where each (row, wall) pair's force acts (body contact: on the capsule), m
joint_limit_distance   (N, n)        distance to the nearer controller limit, rad
saturated, fault       (N,)          1 when the command was clipped / a term was not finite
torque_clipped         (N,)          1 when the simulated drives clipped (sim only)
push_force             (N, H, 3)     scripted push forces, N (when pushes exist)
push_torque            (N, H)        scripted joint push torques, N m
hand_force             (N, G, 3)     each hand's force on its link in W, N (0 for joint hands)
hand_torque            (N, G)        each joint hand's torque, N m (0 for Cartesian hands)
hand_target            (N, G, 3)     each hand's target in W, m (joint hands: angle, rad, first)
interactive_target     (N, 10)       --interactive: clamped slider and pose requests (viz.interactive.CHANNELS)
interactive_value      (N, 10)       --interactive: the ramped values the controller received (N x 0 without)
session_state          (N,)          FRI only: the robot's FRISessionState (4 = COMMANDING_ACTIVE)
connection_quality     (N,)          FRI only: FRIConnectionQuality (0 POOR .. 3 EXCELLENT)
torque_gate            (N,)          FRI only: the station's torque gate, 0..1
torque_sent            (N, n)        FRI only: jointTorque of the last command sent, N m
fri_status             (N, 15)       FRI only: the station's counters (``fri_status_names``)
fri_rx_*               (M, ...)      FRI only: one row per received monitoring message
                                     (``FriClient.received_log`` columns; ``fri_rx_gap``:
                                     robot messages never seen just before this one)
=====================  ============  ==============================================

``LogStream`` writes a run's samples to disk while it runs (``log.parts/``),
so an interrupted or killed run keeps what it logged; ``load_log`` merges the
parts when no ``log.npz`` was written.

``link_names`` (P point names), ``wall_names`` (W), ``push_names`` (H) and
``hand_names`` (G) are stored in the log beside the arrays, and
``scenario_yaml`` (the scenario, ``yaml_dump_typed``) in the ``.npz``.
"""

from __future__ import annotations

import csv
import os
import shutil
from pathlib import Path

import numpy as np

from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from drake_energy_ctrl.control.controller import LOGGED_OUTPUTS

#: signal name -> (part of builder.EnergyControllerParts, output port name)
SIGNALS = {
    "q": ("station", "position_measured"),
    "v": ("station", "velocity_estimated"),
    "tau_measured": ("station", "torque_measured"),
    "tau_external": ("station", "torque_external"),
    "torque_clipped": ("station", "torque_clipped"),
    # robot: !Sim {controller_period} only: the zero-order hold's output (command_hold.CommandHold).
    "tau_held": ("hold", "torque_held"),
    # The controller's signals follow the term registry (controller.LOGGED_OUTPUTS, from terms.TERMS).
    **{name: ("controller", port) for name, port in LOGGED_OUTPUTS.items()},
    "push_force": ("pushes", "push_force"),
    "push_torque": ("pushes", "push_torque"),
    "hand_force": ("hands", "hand_force"),
    "hand_torque": ("hands", "hand_torque"),
    "hand_target": ("hands", "hand_target"),
    # --interactive only (viz.interactive): the clamped slider and pose requests, and the ramped values.
    "interactive_target": ("interactive", "target"),
    "interactive_value": ("interactive", "value"),
    # A hardware station's link (FRI: stations.fri_client); absent on the simulated station.
    "session_state": ("station", "session_state"),
    "connection_quality": ("station", "connection_quality"),
    "torque_gate": ("station", "torque_scale"),
    "torque_sent": ("station", "torque_sent"),
    "fri_status": ("station", "fri_status"),
}

#: The signals only a hardware station's link has (FRI); a simulated run's log has every other one.
LINK_SIGNALS = frozenset({"session_state", "connection_quality", "torque_gate", "torque_sent", "fri_status"})

#: The signal only a run with a zero-order hold on the command has (``robot: !Sim {controller_period}``).
HOLD_SIGNALS = frozenset({"tau_held"})

_SCALARS = {
    "T",
    "U",
    "lambda",
    "E_total",
    "beta",
    "P_motion",
    "beta_printed",
    "beta_max",
    "P_excess",
    "saturated",
    "fault",
    "torque_clipped",
    "V_walls",
    "V_jla",
    "E_fields",
    "session_state",
    "connection_quality",
    "torque_gate",
}


class SignalLog:
    """One signal of a shared ``VectorLogSink``: rows ``start`` to ``start + size`` of its log.

    Reads like a sink of its own: ``FindLog(context)`` gives the signal's
    samples (``data()`` (size, N), ``sample_times()``).  ``sink`` is the shared
    sink (clearing its log clears every signal in it, see ``LogStream.flush``).
    """

    def __init__(self, sink, start: int, size: int):
        self.sink, self.start, self.size = sink, start, size

    def FindLog(self, context) -> "_SignalSamples":
        return _SignalSamples(self.sink.FindLog(context), self.start, self.size)


class _SignalSamples:
    """The rows of one signal in a shared ``VectorLog``."""

    def __init__(self, log, start: int, size: int):
        self._log, self._rows = log, slice(start, start + size)

    def data(self) -> np.ndarray:
        return self._log.data()[self._rows]

    def sample_times(self) -> np.ndarray:
        return self._log.sample_times()

    def num_samples(self) -> int:
        return self._log.num_samples()


def add_loggers(builder, built, period: float) -> dict:
    """Log every signal the built diagram has, one sink per part; return the ``SignalLog`` of each by name."""
    parts = {}  # part -> [(name, output port)], in the order of SIGNALS
    for name, (part, port) in SIGNALS.items():
        system = getattr(built, part, None)  # a part the run does not have (interactive): not logged
        if system is None or not system.HasOutputPort(port):
            continue
        output = system.GetOutputPort(port)
        if output.size() == 0:
            continue
        parts.setdefault(part, []).append((name, output))
    loggers = {}
    for part, signals in parts.items():
        sizes = [output.size() for _, output in signals]
        mux = builder.AddNamedSystem(f"log_{part}_signals", Multiplexer(sizes))
        for i, (_, output) in enumerate(signals):
            builder.Connect(output, mux.get_input_port(i))
        sink = LogVectorOutput(mux.get_output_port(), builder, period)
        sink.set_name(f"log_{part}")
        start = 0
        for (name, _), size in zip(signals, sizes):
            loggers[name] = SignalLog(sink, start, size)
            start += size
    return loggers


def _read_loggers(loggers: dict, root_context) -> tuple[dict, dict]:
    """({name: (N, size) samples}, {name: (N,) times}) of every logger, each shared sink read once."""
    logs = {}
    raw, times = {}, {}
    for name, logger in loggers.items():
        sink = getattr(logger, "sink", logger)
        if id(sink) not in logs:
            found = sink.FindLog(root_context)
            logs[id(sink)] = (found.data(), found.sample_times().copy())
        data, t = logs[id(sink)]
        rows = slice(logger.start, logger.start + logger.size) if sink is not logger else slice(None)
        raw[name] = data[rows].T.copy()
        times[name] = t
    return raw, times


class RunLog(dict):
    """Named arrays of one run (see the module table) plus ``model``, its ``RunModel``."""

    def __init__(self, *args, model=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.model = model


def collect_log(parts, root_context) -> RunLog:
    """Read every logger of a finished (or stopped) run into a ``RunLog``.

    ``parts``: what ``builder.add_energy_controller`` returned (or a
    ``BuiltDiagram``); ``root_context``: the context of the root diagram the
    parts were built into (a user's own diagram too), e.g. ``simulator.get_context()``.
    The log's ``model`` is the parts' ``RunModel``, which metrics and plots read.
    """
    built = parts
    raw, times = _read_loggers(built.loggers, root_context)  # (N, size) each
    time = next(iter(times.values())) if times else None
    return shape_log(built.model, raw, time, present=_present(built))


def _present(built) -> set:
    """The parts of SIGNALS that the built diagram has (a run without pushes has no pushes system)."""
    return {part for part, _ in SIGNALS.values() if getattr(built, part, None) is not None}


def shape_log(model, raw: dict, time, present=None) -> RunLog:
    """A ``RunLog`` from raw logger rows: ``raw[name]`` is (N, size), reshaped by the module table.

    ``present``: the diagram parts that exist (None: every part); a signal of a
    part that is absent gets its empty shape (N x 0 x 3 for pushes and hands).
    """
    P, W = len(model.point_names), len(model.walls)
    H, G = len(model.push_names), len(model.hands)
    log = RunLog(model=model)
    for name, x in raw.items():
        N = x.shape[0]
        if name in _SCALARS:
            x = x[:, 0]
        elif name in ("wall_distance", "sigma"):
            x = x.reshape(N, P, W)
        elif name in ("link_positions", "wall_force"):
            x = x.reshape(N, P, 3)
        elif name == "witness_points":
            x = x.reshape(N, P, W, 3)
        elif name == "push_force":
            x = x.reshape(N, H, 3)
        elif name in ("hand_force", "hand_target"):
            x = x.reshape(N, G, 3)
        log[name] = x
    log["time"] = np.asarray(time) if time is not None else np.zeros(0)
    # A run without pushes or hands still has their signals, with no entries
    # (N x 0 x 3, N x 0), so every log has every signal of SIGNALS.
    N = len(log["time"])
    for name, shape in (
        ("push_force", (N, 0, 3)),
        ("push_torque", (N, 0)),
        ("hand_force", (N, 0, 3)),
        ("hand_torque", (N, 0)),
        ("hand_target", (N, 0, 3)),
        ("interactive_target", (N, 0)),
        ("interactive_value", (N, 0)),
    ):
        if name not in log and (present is None or SIGNALS[name][0] not in present):
            log[name] = np.zeros(shape)
    log["link_names"] = np.array(model.point_names, dtype=str)
    log["wall_names"] = np.array(model.wall_names, dtype=str)
    log["push_names"] = np.array(model.push_names, dtype=str)
    log["hand_names"] = np.array(model.hand_names, dtype=str)
    if "fri_status" in log:
        from drake_energy_ctrl.stations.fri.client import FRI_STATUS_FIELDS

        log["fri_status_names"] = np.array(FRI_STATUS_FIELDS, dtype=str)
    return log


def save_log(log: RunLog, out_dir, stem: str = "log") -> tuple[Path, Path]:
    """Write ``<stem>.npz`` (all arrays, names, and the scenario as YAML) and ``<stem>.csv``.

    The CSV has one row per sample and one column per scalar component, named
    ``q[0]`` ... ``wall_distance[iiwa_link_7,C1]`` ..., so that spreadsheets and
    pandas read it directly.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    npz = out / f"{stem}.npz"
    arrays = {k: np.asarray(v) for k, v in log.items()}
    scenario_yaml = log.model.scenario_yaml if log.model is not None else ""
    np.savez_compressed(npz, scenario_yaml=np.array(scenario_yaml), **arrays)
    path_csv = out / f"{stem}.csv"
    columns, headers = [], []
    names = {
        "link_names": list(log.get("link_names", [])),
        "wall_names": list(log.get("wall_names", [])),
        "push_names": list(log.get("push_names", [])),
        "hand_names": list(log.get("hand_names", [])),
        "body_names": list(log.get("body_names", [])),
        "fri_status_names": list(log.get("fri_status_names", [])),
    }
    N = len(log["time"])
    for key, value in log.items():
        a = np.asarray(value)
        if key.endswith("_names") or key.startswith(RECEIVED_PREFIX) or a.ndim == 0 or a.shape[0] != N:
            continue
        if a.ndim == 1:
            columns.append(a)
            headers.append(key)
            continue
        flat = a.reshape(N, -1)
        for idx in np.ndindex(*a.shape[1:]):
            headers.append(f"{key}[{_label(key, idx, names)}]")
        columns.extend(flat.T)
    with path_csv.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(headers)
        for row in np.column_stack(columns) if columns else []:
            writer.writerow([f"{x:.9g}" for x in row])
    return npz, path_csv


def _label(key: str, idx: tuple, names: dict) -> str:
    if key in ("wall_distance", "sigma"):
        return f"{names['link_names'][idx[0]]},{names['wall_names'][idx[1]]}"
    if key == "body_distance":
        return f"{names['body_names'][idx[0]]},{names['wall_names'][idx[1]]}"
    if key in ("link_positions", "wall_force"):
        return f"{names['link_names'][idx[0]]},{'xyz'[idx[1]]}"
    if key == "witness_points":
        return f"{names['link_names'][idx[0]]},{names['wall_names'][idx[1]]},{'xyz'[idx[2]]}"
    if key == "push_force":
        return f"{names['push_names'][idx[0]]},{'xyz'[idx[1]]}"
    if key in ("hand_force", "hand_target"):
        return f"{names['hand_names'][idx[0]]},{'xyz'[idx[1]]}"
    if key == "fri_status" and names.get("fri_status_names"):
        return names["fri_status_names"][idx[0]]
    if key in ("push_torque", "hand_torque"):
        return names["push_names" if key == "push_torque" else "hand_names"][idx[0]]
    if key in ("ee_position", "ee_desired_position"):
        return "xyz"[idx[0]]
    return ",".join(str(i) for i in idx)


def load_log(path) -> RunLog:
    """Read a log written by ``save_log`` (or left by an interrupted run) back into a ``RunLog``.

    ``path`` is a ``.npz`` file or the run's folder.  When the ``.npz`` is
    missing but its ``<stem>.parts/`` folder exists (the run was killed before
    it could merge them, see :class:`LogStream`), the parts are merged.  The
    model is re-read from the scenario kept beside the arrays.
    """
    from drake_energy_ctrl.wiring.run_model import RunModel

    path = Path(path)
    if path.is_dir():
        path = path / "log.npz"
    if not path.exists():
        parts = path.with_suffix(".parts")
        if parts.is_dir():
            return merge_parts(parts)
        raise FileNotFoundError(f"no log at {path} (and no {parts.name}/ of an interrupted run)")
    with np.load(path, allow_pickle=False) as data:
        text = str(data["scenario_yaml"]) if "scenario_yaml" in data.files else ""
        arrays = {k: data[k] for k in data.files if k != "scenario_yaml"}
    return RunLog(arrays, model=RunModel.from_yaml(text) if text else None)


# ---------------------------------------------------------------------------- logs that survive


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
