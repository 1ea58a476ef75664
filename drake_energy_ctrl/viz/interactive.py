"""``--interactive``: Meshcat sliders for the gains and bounds and a pose widget for the target, applied safely.

Four sliders in the Meshcat control panel and ``MeshcatPoseSliders`` for the
desired pose.  The sliders reach the running controller through its optional
input ports (``Kt_scale``, ``E_max_scale``, ``P_max_scale``,
``stiffness_scale``, see ``controller.EnergyAwareController``), never by
rebuilding:

==========================  ===========================  ======================================
slider                      range                        controller input
==========================  ===========================  ======================================
``Kt scale``                0 .. 1                       ``Kt_scale``: Kt times the value
``E_max [J]``               0 .. the scenario's E_max    ``E_max_scale``: value / E_max
``P_max [W]``               0 .. the scenario's P_max    ``P_max_scale``: value / P_max
``wall stiffness scale``    0.5 .. 1                     ``stiffness_scale``: every wall's l times it
==========================  ===========================  ======================================

Safety, in three layers: each slider's range ends at the scenario's value;
``SetpointRamp`` clamps every request to that range again and moves to it
linearly over ``RAMP_TIME`` s (a new request mid-way starts a new ramp from
where the value is); and the terms clamp their inputs ([0, 1], the walls'
[``MIN_STIFFNESS_SCALE``, 1]), so nothing connected to those ports can raise the
energy bound above the scenario's E_max or a gain above its value.  No slider
touches a wall's place: the walls are fixed when the diagram is built.

The pose widget starts at the trajectory's first pose; ``PoseRamp`` moves the
desired pose to a new widget pose over ``RAMP_TIME`` s (position linearly,
orientation by slerp), and the spring's energy stays bounded by E_max
(eq. 12) whatever the target.

Every request is logged with its time: the run log's ``interactive_target``
holds the clamped requests (the four values, then x, y, z, roll, pitch, yaw
of the pose widget) and ``interactive_value`` the ramped values the
controller received; ``changes(log)`` lists each change, and
``run.run_scenario`` writes them to ``interactive_changes.json``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer

from drake_energy_ctrl.control.terms.wall_fields import MIN_STIFFNESS_SCALE

#: s: every change of a slider or the pose widget reaches the controller linearly over this time.
RAMP_TIME = 1.0
#: s: how often the sliders are read.
SAMPLE_PERIOD = 0.05
#: m: the pose widget's position range around the start pose.
POSE_RANGE = 0.4

#: The controller inputs the four sliders drive, in order.
SCALE_INPUTS = ("Kt_scale", "E_max_scale", "P_max_scale", "stiffness_scale")
#: The names of the logged target and value components.
CHANNELS = ("Kt_scale", "E_max", "P_max", "stiffness_scale", "x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class Slider:
    """One Meshcat slider: its label, range and step, in the value's own unit; it starts at ``high``."""

    label: str
    low: float
    high: float
    step: float
    nominal: float  # the scenario's value: the controller input is value / nominal


def sliders_for(E_max: float, P_max: float) -> tuple[Slider, ...]:
    """The four sliders of a scenario (see the module table)."""
    return (
        Slider("Kt scale", 0.0, 1.0, 0.01, 1.0),
        Slider("E_max [J]", 0.0, float(E_max), float(E_max) / 100, float(E_max)),
        Slider("P_max [W]", 0.0, float(P_max), float(P_max) / 100, float(P_max)),
        Slider("wall stiffness scale", MIN_STIFFNESS_SCALE, 1.0, 0.01, 1.0),
    )


class MeshcatSliderSource(LeafSystem):
    """Adds the sliders to Meshcat (anew, at the scenario's values); output ``requested`` (k): their values."""

    def __init__(self, meshcat, sliders):
        super().__init__()
        self._meshcat, self._sliders = meshcat, tuple(sliders)
        _delete_sliders(meshcat, [s.label for s in self._sliders])
        for s in self._sliders:
            meshcat.AddSlider(s.label, s.low, s.high, s.step, s.high)
        self.DeclareVectorOutputPort("requested", len(self._sliders), self._calc)

    @property
    def sliders(self) -> tuple[Slider, ...]:
        return self._sliders

    def _calc(self, context, output):
        output.SetFromVector([self._meshcat.GetSliderValue(s.label) for s in self._sliders])


def _delete_sliders(meshcat, names) -> None:
    """Remove the sliders of an earlier run on the same Meshcat, so a new run starts from its own values."""
    existing = set(meshcat.GetSliderNames())
    for name in names:
        if name in existing:
            meshcat.DeleteSlider(name)


class SetpointRamp(LeafSystem):
    """Clamps requested values to their ranges and ramps to each new one over ``ramp_time``.

    .. pydrake_system::

        name: SetpointRamp
        input_ports:
        - requested
        output_ports:
        - target
        - value
        - scale

    ``requested`` (k) is sampled every ``period`` s; a value that differs from
    the current target (after clamping to [low, high]) becomes the new target,
    and ``value`` goes from where it is to it linearly in ``ramp_time`` s.
    ``target`` (k): the clamped requests; ``scale`` (k): value / nominal.
    Starts at ``initial`` (clamped), with no ramp.
    """

    def __init__(self, low, high, nominal, initial=None, ramp_time: float = RAMP_TIME, period: float = SAMPLE_PERIOD):
        super().__init__()
        self._low, self._high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self._nominal = np.asarray(nominal, dtype=float)
        if not ramp_time > 0:
            raise ValueError(f"ramp_time must be > 0 s, got {ramp_time}")
        self._T = float(ramp_time)
        k = len(self._low)
        start = self._clamp(self._high if initial is None else np.asarray(initial, dtype=float))
        self._k = k
        # [start value (k), target (k), ramp start time (k)]
        self._state = self.DeclareDiscreteState(np.concatenate([start, start, np.full(k, -np.inf)]))
        self._requested = self.DeclareVectorInputPort("requested", k)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        deps = {self.discrete_state_ticket(self._state), self.time_ticket()}
        self.DeclareVectorOutputPort(
            "target", k, self._calc_target, prerequisites_of_calc={self.discrete_state_ticket(self._state)}
        )
        self.DeclareVectorOutputPort(
            "value", k, lambda c, o: o.SetFromVector(self.value_at(c)), prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "scale", k, lambda c, o: o.SetFromVector(self.value_at(c) / self._nominal), prerequisites_of_calc=deps
        )

    def _clamp(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.clip(np.where(np.isfinite(x), x, self._low), self._low, self._high)

    def _parts(self, context):
        z = context.get_discrete_state(self._state).get_value()
        k = self._k
        return z[:k], z[k : 2 * k], z[2 * k :]

    def value_at(self, context, t: float | None = None) -> np.ndarray:
        start, target, t0 = self._parts(context)
        t = context.get_time() if t is None else t
        frac = np.clip((t - t0) / self._T, 0.0, 1.0)
        return self._clamp(start + (target - start) * frac)

    def _calc_target(self, context, output):
        output.SetFromVector(self._parts(context)[1])

    def _update(self, context, discrete_state):
        start, target, t0 = (p.copy() for p in self._parts(context))
        request = self._clamp(self._requested.Eval(context))
        changed = request != target
        if np.any(changed):
            now = self.value_at(context)
            start[changed], target[changed], t0[changed] = now[changed], request[changed], context.get_time()
        discrete_state.get_mutable_vector(self._state).SetFromVector(np.concatenate([start, target, t0]))


def _pose_vector(X: RigidTransform) -> np.ndarray:
    q = X.rotation().ToQuaternion()
    return np.concatenate([X.translation(), [q.w(), q.x(), q.y(), q.z()]])


def _pose_of(v) -> RigidTransform:
    q = Quaternion(np.asarray(v[3:7], dtype=float) / np.linalg.norm(v[3:7]))
    return RigidTransform(q, np.asarray(v[:3], dtype=float))


class PoseRamp(LeafSystem):
    """Moves the desired pose to each new requested pose over ``ramp_time`` (position linear, orientation slerp).

    .. pydrake_system::

        name: PoseRamp
        input_ports:
        - requested
        output_ports:
        - X_WD
        - target
        - value

    ``requested``: a pose (abstract ``RigidTransform``, the pose widget's),
    sampled at initialisation and every ``period`` s.  ``X_WD``: the ramped pose;
    ``target`` and ``value`` (6): x, y, z, roll, pitch, yaw of the requested and
    of the ramped pose, for the log.
    """

    def __init__(self, initial: RigidTransform, ramp_time: float = RAMP_TIME, period: float = SAMPLE_PERIOD):
        super().__init__()
        self._T = float(ramp_time)
        v = _pose_vector(initial)
        self._state = self.DeclareDiscreteState(np.concatenate([v, v, [-np.inf]]))  # start, target, t0
        self._requested = self.DeclareAbstractInputPort("requested", AbstractValue.Make(RigidTransform()))
        # At initialisation the widget's pose (the start pose rounded to its step) becomes the target.
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        deps = {self.discrete_state_ticket(self._state), self.time_ticket()}
        self.DeclareAbstractOutputPort(
            "X_WD",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self.pose_at(c)),
            prerequisites_of_calc=deps,
        )
        self.DeclareVectorOutputPort(
            "target",
            6,
            lambda c, o: o.SetFromVector(_xyz_rpy(_pose_of(self._z(c)[7:14]))),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.DeclareVectorOutputPort(
            "value", 6, lambda c, o: o.SetFromVector(_xyz_rpy(self.pose_at(c))), prerequisites_of_calc=deps
        )

    def _z(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def pose_at(self, context, t: float | None = None) -> RigidTransform:
        z = self._z(context)
        t = context.get_time() if t is None else t
        frac = float(np.clip((t - z[14]) / self._T, 0.0, 1.0))
        a, b = _pose_of(z[:7]), _pose_of(z[7:14])
        p = (1.0 - frac) * a.translation() + frac * b.translation()
        return RigidTransform(a.rotation().ToQuaternion().slerp(frac, b.rotation().ToQuaternion()), p)

    def _update(self, context, discrete_state):
        z = self._z(context).copy()
        request = _pose_vector(self._requested.Eval(context))
        target = _pose_of(z[7:14])
        if not _pose_of(request).IsExactlyEqualTo(target):
            z[:7] = _pose_vector(self.pose_at(context))
            z[7:14], z[14] = request, context.get_time()
        discrete_state.get_mutable_vector(self._state).SetFromVector(z)


def _xyz_rpy(X: RigidTransform) -> np.ndarray:
    return np.concatenate([X.translation(), RollPitchYaw(X.rotation()).vector()])


class InteractiveSetpoints(Diagram):
    """The sliders, the pose widget and their ramps, as one diagram (see the module docstring).

    .. pydrake_system::

        name: InteractiveSetpoints
        output_ports:
        - Kt_scale
        - E_max_scale
        - P_max_scale
        - stiffness_scale
        - X_WD
        - target
        - value

    ``X_WD`` only when built with an initial pose (not in manual guidance);
    ``target`` and ``value`` (10): the channels of ``CHANNELS`` (pose entries 0 without a pose).
    """

    def __init__(
        self,
        meshcat,
        E_max: float,
        P_max: float,
        initial_pose: RigidTransform | None = None,
        ramp_time: float = RAMP_TIME,
        requested=None,
    ):
        super().__init__()
        from pydrake.systems.primitives import ConstantVectorSource, Multiplexer
        from pydrake.visualization import MeshcatPoseSliders

        b = DiagramBuilder()
        sliders = sliders_for(E_max, P_max)
        if requested is None:
            requested = MeshcatSliderSource(meshcat, sliders)
        source = b.AddNamedSystem("sliders", requested)
        ramp = b.AddNamedSystem(
            "setpoint_ramp",
            SetpointRamp(
                [s.low for s in sliders], [s.high for s in sliders], [s.nominal for s in sliders], ramp_time=ramp_time
            ),
        )
        b.Connect(source.get_output_port(0), ramp.GetInputPort("requested"))
        demux = b.AddNamedSystem("scales", Demultiplexer(len(sliders)))
        b.Connect(ramp.GetOutputPort("scale"), demux.get_input_port())
        for i, name in enumerate(SCALE_INPUTS):
            b.ExportOutput(demux.get_output_port(i), name)
        if initial_pose is not None:
            lo = np.concatenate([[-np.pi] * 3, initial_pose.translation() - POSE_RANGE])
            hi = np.concatenate([[np.pi] * 3, initial_pose.translation() + POSE_RANGE])
            _delete_sliders(meshcat, [f"target_{a}" for a in ("roll", "pitch", "yaw", "x", "y", "z")])
            widget = b.AddNamedSystem(
                "pose_sliders",
                MeshcatPoseSliders(
                    meshcat,
                    initial_pose=initial_pose,
                    lower_limit=lo,
                    upper_limit=hi,
                    step=np.full(6, 0.005),
                    prefix="target",
                ),
            )
            pose = b.AddNamedSystem("pose_ramp", PoseRamp(initial_pose, ramp_time))
            b.Connect(widget.get_output_port(), pose.GetInputPort("requested"))
            b.ExportOutput(pose.GetOutputPort("X_WD"), "X_WD")
            pose_target, pose_value = pose.GetOutputPort("target"), pose.GetOutputPort("value")
        else:
            zero = b.AddNamedSystem("no_pose", ConstantVectorSource(np.zeros(6)))
            pose_target = pose_value = zero.get_output_port()
        for name, a, c in (
            ("target", ramp.GetOutputPort("target"), pose_target),
            ("value", ramp.GetOutputPort("value"), pose_value),
        ):
            mux = b.AddNamedSystem(f"{name}_mux", Multiplexer([len(sliders), 6]))
            b.Connect(a, mux.get_input_port(0))
            b.Connect(c, mux.get_input_port(1))
            b.ExportOutput(mux.get_output_port(), name)
        b.BuildInto(self)
        self.set_name("interactive")
        self.sliders = sliders
        self.ramp = ramp


def add_interactive(builder, meshcat, controller, model, desired_port=None, *, requested=None):
    """Add the sliders and pose widget, connect them to the controller's optional inputs.

    ``desired_port``: the trajectory's X_WD output (None in manual guidance);
    its value at t = 0 is the widget's start pose.  Returns
    ``(InteractiveSetpoints, X_WD output to connect to the controller or None)``.
    """
    initial = None
    if desired_port is not None:
        system = desired_port.get_system()
        initial = desired_port.Eval(system.CreateDefaultContext())
    setpoints = builder.AddSystem(InteractiveSetpoints(meshcat, model.E_max, model.P_max, initial, requested=requested))
    for name in SCALE_INPUTS:
        builder.Connect(setpoints.GetOutputPort(name), controller.GetInputPort(name))
    return setpoints, (setpoints.GetOutputPort("X_WD") if initial is not None else None)


def changes(log) -> list[dict]:
    """Every change of a slider or the pose widget in a run log: time, channel, old and new target.

    ``time`` is that of the first log sample holding the new request (the
    request was read at most one logging period before).
    """
    if "interactive_target" not in log or np.asarray(log["interactive_target"]).shape[1:] != (len(CHANNELS),):
        return []
    t, x = np.asarray(log["time"]), np.asarray(log["interactive_target"])
    out = []
    for i in range(1, len(t)):
        for c in np.flatnonzero(x[i] != x[i - 1]):
            out.append({"time": float(t[i]), "channel": CHANNELS[c], "from": float(x[i - 1, c]), "to": float(x[i, c])})
    return out
