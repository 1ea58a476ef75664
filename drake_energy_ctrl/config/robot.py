"""Which station drives the robot: ``robot: !Sim {...}`` | ``!Fri {...}`` | ``!Lcm {...}``.

One tagged section instead of a name beside three sections: the tag picks
the station and the mapping is that station's configuration, checked when
the scenario loads.  No ``robot:`` (or an untagged mapping) is ``!Sim``.

The simulated robot's controller may run slower than its plant:
``robot: !Sim {controller_period: 0.005}`` holds each command for 5 ms (a
zero-order hold, ``command_hold.CommandHold``) while the plant steps at its
own ``time_step``, as on a robot whose FRI send period is 5 ms.

The simulated robot's joint friction is a tagged entry too:
``friction: !PublishedFriction {}`` (the default), ``!NoFriction {}`` or
``!CustomFriction {viscous: [7 values], coulomb: [7 values]}``; see
``stations.friction`` for the law and its regularisation speed.
"""

import dataclasses
import typing

from pydrake.multibody.plant import ApplyMultibodyPlantConfig, MultibodyPlant, MultibodyPlantConfig

from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.friction import (
    PUBLISHED_COULOMB,
    PUBLISHED_VISCOUS,
    REGULARISATION_SPEED,
    FrictionLaw,
)
from drake_energy_ctrl.stations.lcm_config import LcmConfig
from drake_energy_ctrl.common.validation import ConfigError, check_finite, check_positive, within

#: Longest simulated plant step, s: the controller runs once per step and its
#: gains (Table I) are tuned for a 1 kHz-class loop.
MAX_TIME_STEP = 0.01
#: Longest controller period of the simulated robot, s (``Sim.controller_period``): ten times FRI's
#: slowest useful send period; beyond it the walls' fields are no longer felt as springs.
MAX_CONTROLLER_PERIOD = 0.1
#: Bounds of a simulated run's target real-time rate (0, as fast as possible, is allowed too).
MIN_REALTIME_RATE, MAX_REALTIME_RATE = 0.01, 100.0


def hold_steps(controller_period: float | None, time_step: float) -> int:
    """Plant steps per controller tick (None: 1); ``ConfigError`` naming ``controller_period``.

    A tick must fall on a plant step: the period is a whole multiple of the step, at most
    ``MAX_CONTROLLER_PERIOD``.
    """
    if controller_period is None:
        return 1
    period = check_positive("controller_period", controller_period)
    if period > MAX_CONTROLLER_PERIOD:
        raise ConfigError(f"controller_period: must be at most {MAX_CONTROLLER_PERIOD:g} s, got {period!r}")
    steps = round(period / time_step)
    if steps < 1 or abs(period / time_step - steps) > 1e-9 * steps:
        raise ConfigError(
            f"controller_period: must be a whole number of plant steps (time_step {time_step:g} s: "
            f"{time_step:g}, {2 * time_step:g}, ... s), got {period!r}"
        )
    return steps


def _check_plant_config(config: MultibodyPlantConfig, time_step: float) -> None:
    """A plant config the station can apply: its time step the robot's, Drake's own checks passed."""
    default = MultibodyPlantConfig().time_step
    if config.time_step not in (default, time_step):
        raise ConfigError(
            f"time_step: the plant steps at robot.time_step ({time_step:g} s); set that instead, "
            f"got {config.time_step!r}"
        )
    for field in MultibodyPlantConfig.__fields__:  # one field at a time, so the message names it
        probe = MultibodyPlantConfig(time_step=time_step)
        setattr(probe, field.name, getattr(config, field.name))
        probe.time_step = time_step
        try:
            ApplyMultibodyPlantConfig(probe, MultibodyPlant(time_step))
        except Exception as e:  # Drake's message names the bad value
            text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            value = getattr(config, field.name)
            raise ConfigError(f"{field.name}: {text}" + ("" if repr(value) in text else f", got {value!r}")) from None


@dataclasses.dataclass
class PublishedFriction:
    """Viscous and Coulomb joint friction identified on the LBR iiwa 14 R820.

    Stuerz, Affolter and Smith, "Parameter identification of the KUKA LBR iiwa
    robot including constraints on physical feasibility", IFAC-PapersOnLine
    50(1), 2017, Table 3; used for the iiwa 7 until its own values are known.
    """

    kind: typing.ClassVar[str] = "published"

    # Speed v_s of the Coulomb term's tanh(v / v_s) regularisation, rad/s.
    regularisation_speed: float = REGULARISATION_SPEED

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_positive("regularisation_speed", self.regularisation_speed)

    def law(self) -> FrictionLaw:
        """The friction law the station applies."""
        return FrictionLaw(PUBLISHED_VISCOUS, PUBLISHED_COULOMB, self.regularisation_speed)


@dataclasses.dataclass
class NoFriction:
    """Frictionless joints: the worst case for safety checks (nothing dissipates but the controller)."""

    kind: typing.ClassVar[str] = "none"

    def validate(self) -> None:
        """Nothing to check."""

    def law(self) -> None:
        """None: the station applies no friction."""
        return None


@dataclasses.dataclass
class CustomFriction:
    """Viscous and Coulomb joint friction of one's own."""

    kind: typing.ClassVar[str] = "custom"

    # Viscous friction Fv per joint, N m s/rad (7 values >= 0).
    viscous: list[float] = dataclasses.field(default_factory=lambda: list(PUBLISHED_VISCOUS))
    # Coulomb friction Fs per joint, N m (7 values >= 0).
    coulomb: list[float] = dataclasses.field(default_factory=lambda: list(PUBLISHED_COULOMB))
    # Speed v_s of the Coulomb term's tanh(v / v_s) regularisation, rad/s.
    regularisation_speed: float = REGULARISATION_SPEED

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        for name in ("viscous", "coulomb"):
            a = check_finite(name, getattr(self, name), shape=(7,))
            if (a < 0).any():
                raise ConfigError(f"{name}: must be 7 values >= 0, got {a.tolist()}")
        check_positive("regularisation_speed", self.regularisation_speed)

    def law(self) -> FrictionLaw:
        """The friction law the station applies."""
        return FrictionLaw(tuple(self.viscous), tuple(self.coulomb), self.regularisation_speed)


#: The friction models of ``robot: !Sim {friction: ...}``; the first is the default.
FRICTIONS = (PublishedFriction, NoFriction, CustomFriction)

#: The type of ``Sim.friction``.
Friction = typing.Union[FRICTIONS]


@dataclasses.dataclass
class Sim:
    """The simulated iiwa (``stations.sim_station``): a discrete MultibodyPlant."""

    kind: typing.ClassVar[str] = "sim"

    # Time step of the discrete MultibodyPlant, s; the controller runs once per step.
    time_step: float = 0.001
    # Simulator target real-time rate (0: as fast as possible).
    target_realtime_rate: float = 0.0
    # Joint friction of the simulated robot (the controller does not know it):
    # !PublishedFriction {} (default), !NoFriction {} or
    # !CustomFriction {viscous: [7], coulomb: [7]}.
    friction: Friction = dataclasses.field(default_factory=FRICTIONS[0])
    # The controller's period, s: a whole number of plant steps; the station holds each command
    # (a zero-order hold) until the next controller tick.  None: the controller runs every plant step.
    controller_period: typing.Optional[float] = None
    # Drake's MultibodyPlantConfig for the simulated plant (contact_model,
    # discrete_contact_approximation, penetration_allowance, ...), applied with
    # ApplyMultibodyPlantConfig; its time_step is this section's time_step (leave it out).
    # None: Drake's defaults.
    plant_config: typing.Optional[MultibodyPlantConfig] = None

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_positive("time_step", self.time_step)
        if self.plant_config is not None:
            with within("plant_config"):
                _check_plant_config(self.plant_config, self.time_step)
        if self.time_step > MAX_TIME_STEP:
            raise ConfigError(
                f"time_step: must be <= {MAX_TIME_STEP} s for a stable 1 kHz-class controller, got {self.time_step!r}"
            )
        hold_steps(self.controller_period, self.time_step)
        rate = self.target_realtime_rate
        if not (rate == 0.0 or MIN_REALTIME_RATE <= rate <= MAX_REALTIME_RATE):
            # Slower than 1/100 of real time a 1 h run would take over four days.
            raise ConfigError(
                f"target_realtime_rate: must be 0 (as fast as possible) or {MIN_REALTIME_RATE:g} to "
                f"{MAX_REALTIME_RATE:g} x real time, got {rate!r}"
            )
        with within("friction"):
            self.friction.validate()

    @property
    def control_period(self) -> float:
        """The station's update period, s: the plant step."""
        return self.time_step

    @property
    def controller_steps(self) -> int:
        """Plant steps per controller tick: 1 without ``controller_period``."""
        return hold_steps(self.controller_period, self.time_step)


@dataclasses.dataclass
class Fri(FriConfig):
    """A robot over FRI (``stations.fri_station``): a real iiwa or ``fri-sim``; the fields of ``FriConfig``."""

    kind: typing.ClassVar[str] = "fri"

    @property
    def control_period(self) -> float:
        """The station's update period, s: the robot's FRI send period."""
        return self.send_period


@dataclasses.dataclass
class Lcm(LcmConfig):
    """A robot behind Drake's LCM iiwa driver (``stations.lcm_station``); the fields of ``LcmConfig``."""

    kind: typing.ClassVar[str] = "lcm"

    @property
    def control_period(self) -> float:
        """The station's update period, s: the command period."""
        return self.period


#: The stations a scenario's ``robot:`` can name; the first is the default.
ROBOTS = (Sim, Fri, Lcm)

#: The type of ``Scenario.robot``.
Robot = typing.Union[ROBOTS]

__all__ = [
    "CustomFriction",
    "FRICTIONS",
    "Fri",
    "Friction",
    "Lcm",
    "MAX_CONTROLLER_PERIOD",
    "MAX_TIME_STEP",
    "NoFriction",
    "PublishedFriction",
    "ROBOTS",
    "Robot",
    "Sim",
]
