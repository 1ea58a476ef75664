"""The Drake loggers of a run and the named arrays they become: ``SIGNALS``, ``add_loggers``, ``RunLog``.

``SIGNALS`` names every signal a run logs and the output port it comes from
(the station, the controller's terms of eq. (2) by the term registry, the
zero-order hold, the people, the interactive sliders, a hardware station's
link).  :func:`add_loggers` logs them at the scenario's logging period, one
``VectorLogSink`` per part of the diagram behind a ``Multiplexer`` (every sink
costs a publish event per step whatever it logs), each signal a
:class:`SignalLog`, its rows of that sink.  :func:`collect_log` reads the sinks
after a run and :func:`shape_log` gives each signal its shape: a
:class:`RunLog`, numpy arrays with the first axis over samples plus the run's
``RunModel``.  The table of the signals, their shapes and units is in
``wiring/logs.py``, which saves and loads a log.
"""

from __future__ import annotations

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
    """Named arrays of one run (the table of ``wiring/logs.py``) plus ``model``, its ``RunModel``."""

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
    """A ``RunLog`` from raw logger rows: ``raw[name]`` is (N, size), reshaped by the table of ``wiring/logs.py``.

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
