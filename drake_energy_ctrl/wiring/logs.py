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

The loggers and the arrays they become (``SIGNALS``, ``add_loggers``,
``RunLog``, ``collect_log``, ``shape_log``) are in ``wiring/log_signals.py``,
the log written while a run runs (``LogStream``, ``merge_parts``, the FRI
receive record) in ``wiring/log_parts.py``; this module saves and loads a log
(``save_log``, ``load_log``) and every name of the two is importable from here.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from drake_energy_ctrl.wiring.log_parts import (
    RECEIVED_PREFIX,
    LogStream as LogStream,
    _merge as _merge,
    add_received as add_received,
    merge_parts,
    received_gaps as received_gaps,
)
from drake_energy_ctrl.wiring.log_signals import (
    _SCALARS as _SCALARS,
    HOLD_SIGNALS as HOLD_SIGNALS,
    LINK_SIGNALS as LINK_SIGNALS,
    SIGNALS as SIGNALS,
    RunLog,
    SignalLog as SignalLog,
    _present as _present,
    _read_loggers as _read_loggers,
    _SignalSamples as _SignalSamples,
    add_loggers as add_loggers,
    collect_log as collect_log,
    shape_log as shape_log,
)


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
