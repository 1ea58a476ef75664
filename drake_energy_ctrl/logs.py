"""Run logs: Drake loggers on every signal, collected into named arrays.

Each signal of ``SIGNALS`` gets a ``VectorLogSink`` (``LogVectorOutput``) at
the scenario's logging period.  After a run, ``collect_log`` turns the sinks
into a ``RunLog``: a mapping of numpy arrays with the first axis over samples,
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
=====================  ============  ==============================================

``link_names`` (P point names), ``wall_names`` (W), ``push_names`` (H) and
``hand_names`` (G) are stored in the log beside the arrays, and
``scenario_yaml`` (the scenario, ``yaml_dump_typed``) in the ``.npz``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from pydrake.systems.primitives import LogVectorOutput

from drake_energy_ctrl.controller import LOGGED_OUTPUTS

#: signal name -> (part of BuiltDiagram, output port name)
SIGNALS = {
    "q": ("station", "position_measured"),
    "v": ("station", "velocity_estimated"),
    "tau_measured": ("station", "torque_measured"),
    "tau_external": ("station", "torque_external"),
    "torque_clipped": ("station", "torque_clipped"),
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
}

_SCALARS = {"T", "U", "lambda", "E_total", "beta", "P_motion", "saturated", "fault", "torque_clipped",
            "V_walls", "V_jla", "E_fields"}


def add_loggers(builder, built, period: float) -> dict:
    """Add a VectorLogSink for every signal the built diagram has; return them by name."""
    loggers = {}
    for name, (part, port) in SIGNALS.items():
        system = getattr(built, part, None)  # a part the run does not have (interactive): not logged
        if system is None or not system.HasOutputPort(port):
            continue
        output = system.GetOutputPort(port)
        if output.size() == 0:
            continue
        sink = LogVectorOutput(output, builder, period)
        sink.set_name(f"log_{name}")
        loggers[name] = sink
    return loggers


class RunLog(dict):
    """Named arrays of one run (see the module table) plus ``model``, its ``RunModel``."""

    def __init__(self, *args, model=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.model = model


def collect_log(built, root_context) -> RunLog:
    """Read every logger of a finished (or stopped) run into a ``RunLog``."""
    model = built.model
    P, W = len(model.point_names), len(model.walls)
    H, G = len(model.push_names), len(model.hands)
    log = RunLog(model=model)
    time = None
    for name, sink in built.loggers.items():
        data = sink.FindLog(root_context).data()  # (size, N)
        if time is None:
            time = sink.FindLog(root_context).sample_times().copy()
        N = data.shape[1]
        x = data.T.copy()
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
    log["time"] = time if time is not None else np.zeros(0)
    # A run without pushes or hands still has their signals, with no entries
    # (N x 0 x 3, N x 0), so every log has every signal of SIGNALS.
    N = len(log["time"])
    for name, shape in (("push_force", (N, 0, 3)), ("push_torque", (N, 0)), ("hand_force", (N, 0, 3)),
                        ("hand_torque", (N, 0)), ("hand_target", (N, 0, 3)),
                        ("interactive_target", (N, 0)), ("interactive_value", (N, 0))):
        if name not in log and getattr(built, SIGNALS[name][0], None) is None:
            log[name] = np.zeros(shape)
    log["link_names"] = np.array(model.point_names, dtype=str)
    log["wall_names"] = np.array(model.wall_names, dtype=str)
    log["push_names"] = np.array(model.push_names, dtype=str)
    log["hand_names"] = np.array(model.hand_names, dtype=str)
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
    names = {"link_names": list(log.get("link_names", [])), "wall_names": list(log.get("wall_names", [])),
             "push_names": list(log.get("push_names", [])), "hand_names": list(log.get("hand_names", [])),
             "body_names": list(log.get("body_names", []))}
    N = len(log["time"])
    for key, value in log.items():
        a = np.asarray(value)
        if key.endswith("_names") or a.ndim == 0 or a.shape[0] != N:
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
    if key in ("push_torque", "hand_torque"):
        return names["push_names" if key == "push_torque" else "hand_names"][idx[0]]
    if key in ("ee_position", "ee_desired_position"):
        return "xyz"[idx[0]]
    return ",".join(str(i) for i in idx)


def load_log(path) -> RunLog:
    """Read a ``.npz`` written by ``save_log`` back into a ``RunLog``, its model re-read from its scenario."""
    from drake_energy_ctrl.run_model import RunModel

    with np.load(path, allow_pickle=False) as data:
        text = str(data["scenario_yaml"]) if "scenario_yaml" in data.files else ""
        arrays = {k: data[k] for k in data.files if k != "scenario_yaml"}
    return RunLog(arrays, model=RunModel.from_yaml(text) if text else None)
