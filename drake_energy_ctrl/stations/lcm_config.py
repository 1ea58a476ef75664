"""Configuration of the LCM station (the ``lcm:`` section of a scenario).

Plain types and defaults only, so it loads with ``yaml_load_typed``.  The
defaults match RobotLocomotion's drake-iiwa-driver (torque-only mode).
"""

import dataclasses


@dataclasses.dataclass
class LcmConfig:
    """How the LCM station talks to Drake's iiwa driver."""

    # LCM URL: "memq://" in one process (tests), "udpm://239.255.76.67:7667?ttl=0"
    # for drake-iiwa-driver on the local network.
    url: str = "memq://"
    # Channel on which the driver publishes lcmt_iiwa_status.
    status_channel: str = "IIWA_STATUS"
    # Channel on which the station publishes lcmt_iiwa_command.
    command_channel: str = "IIWA_COMMAND"
    # Period of the command publisher and of the controller, s (the driver's
    # status period is 5 ms).
    period: float = 0.005
