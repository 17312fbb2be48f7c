"""``Watchdog``: no command from a frame for ``timeout_s`` -> the driver sends a zero command.

The :class:`~trailnav.navigation.driver.Driver` holds one, with its ``no_frame_timeout_s``: on
the ROS nodes' monotonic clock (checked by a timer) and on the closed-loop simulator's time
(checked every robot step). A frame that yields a command kicks it; a camera that stops, frames
that are dropped or a segmenter that stalls let it expire, and the driver then holds the robot
still until commands return.
"""

from __future__ import annotations

import math

from trailnav.errors import ConfigError

__all__ = ["Watchdog"]


class Watchdog:
    """Expires ``timeout_s`` after the last :meth:`kick`.

    Args:
        timeout_s: seconds without a kick after which :meth:`expired` is true.
        now_s: the time it starts from (counts as a kick, so a driver that never sees a frame
            stops ``timeout_s`` after it started).

    >>> w = Watchdog(0.5, now_s=10.0)
    >>> w.expired(10.4), w.expired(10.6)
    (False, True)
    >>> w.kick(10.6); w.expired(11.0)
    False
    """

    def __init__(self, timeout_s: float, now_s: float = 0.0) -> None:
        if not (isinstance(timeout_s, int | float) and math.isfinite(timeout_s) and timeout_s > 0):
            raise ConfigError(
                f"expected a positive number of seconds, got {timeout_s!r}",
                path="no_frame_timeout_s",
            )
        self.timeout_s = float(timeout_s)
        self._last = float(now_s)

    def kick(self, now_s: float) -> None:
        """A frame produced a command at ``now_s``."""
        self._last = float(now_s)

    def age_s(self, now_s: float) -> float:
        """Seconds since the last kick."""
        return now_s - self._last

    def expired(self, now_s: float) -> bool:
        """True when more than ``timeout_s`` passed since the last kick."""
        return now_s - self._last > self.timeout_s
