"""Configuration of the LCM station (a scenario's ``robot: !Lcm {...}``).

Plain types and defaults only, so it loads with ``yaml_load_typed``;
``validate()`` names the first bad field.  The defaults match
RobotLocomotion's drake-iiwa-driver (torque-only mode).
"""

import dataclasses
import ipaddress
import math
import re

from drake_energy_ctrl.common.validation import ConfigError

#: LCM providers a URL may name (``provider://...``).
LCM_PROVIDERS = ("udpm", "memq", "tcpq", "file")

#: A channel name: LCM subscribes by regular expression, so only characters
#: that match themselves.
_CHANNEL = re.compile(r"[A-Za-z0-9_\-/]+")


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

    def validate(self) -> None:
        """Raise ``ConfigError`` (a ValueError) naming the field and saying what is allowed."""
        provider, sep, address = self.url.partition("://")
        if not sep or provider not in LCM_PROVIDERS:
            raise ConfigError(
                f"url: must be an LCM URL {' | '.join(p + '://...' for p in LCM_PROVIDERS)}, got {self.url!r}"
            )
        if provider == "udpm" and not address.startswith("?") and address:  # empty: LCM's default group
            host, _, rest = address.partition(":")
            port = rest.partition("?")[0]
            try:
                multicast = ipaddress.IPv4Address(host).is_multicast
            except ValueError:
                multicast = False
            if not multicast:
                raise ConfigError(f"url: udpm:// needs a multicast IPv4 address (224.0.0.0/4), got {host!r}")
            if not (port.isdigit() and 1 <= int(port) <= 65535):
                raise ConfigError(f"url: udpm:// needs a port in 1..65535 (udpm://ADDRESS:PORT), got {port!r}")
        for name in ("status_channel", "command_channel"):
            value = getattr(self, name)
            if not _CHANNEL.fullmatch(value):
                raise ConfigError(f"{name}: must be a channel name of letters, digits, '_', '-' or '/', got {value!r}")
        if self.status_channel == self.command_channel:
            raise ConfigError(f"command_channel: must differ from status_channel, both are {self.command_channel!r}")
        if not (self.period > 0.0 and math.isfinite(self.period)):
            raise ConfigError(f"period: must be > 0 s, got {self.period}")
