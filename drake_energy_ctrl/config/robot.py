"""Which station drives the robot: ``robot: !Sim {...}`` | ``!Fri {...}`` | ``!Lcm {...}``.

One tagged section instead of a name beside three sections: the tag picks
the station and the mapping is that station's configuration, checked when
the scenario loads.  No ``robot:`` (or an untagged mapping) is ``!Sim``.
"""

import dataclasses
import typing

from drake_energy_ctrl.fri.config import FriConfig
from drake_energy_ctrl.stations.lcm_config import LcmConfig
from drake_energy_ctrl.validation import ConfigError, check_positive

#: Longest simulated plant step, s: the controller runs once per step and its
#: gains (Table I) are tuned for a 1 kHz-class loop.
MAX_TIME_STEP = 0.01


@dataclasses.dataclass
class Sim:
    """The simulated iiwa (``stations.sim_station``): a discrete MultibodyPlant."""

    kind: typing.ClassVar[str] = "sim"

    # Time step of the discrete MultibodyPlant, s; the controller runs once per step.
    time_step: float = 0.001
    # Simulator target real-time rate (0: as fast as possible).
    target_realtime_rate: float = 0.0

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_positive("time_step", self.time_step)
        if self.time_step > MAX_TIME_STEP:
            raise ConfigError(
                f"time_step: must be <= {MAX_TIME_STEP} s for a stable 1 kHz-class controller, got {self.time_step!r}")
        check_positive("target_realtime_rate", self.target_realtime_rate, strict=False)

    @property
    def control_period(self) -> float:
        """The station's update period, s: the plant step."""
        return self.time_step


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

__all__ = ["Fri", "Lcm", "MAX_TIME_STEP", "ROBOTS", "Robot", "Sim"]
