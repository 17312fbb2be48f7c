"""A node whose watchdog fails, for the ROS nodes' fail-safe tests."""

# A node whose watchdog raises once three frames have been processed (a fault no configuration
# can make any more: the watchdog's rate has a declared range), started as `trailnav ...`.
FAILING_WATCHDOG = """
import sys
from trailnav.navigation import watchdog as w
kicks = []
kick = w.Watchdog.kick
def counted(self, now_s):
    kicks.append(now_s)
    kick(self, now_s)
def expired(self, now_s):
    if len(kicks) >= 3:
        raise ZeroDivisionError("float division by zero")
    return now_s - self._last > self.timeout_s
w.Watchdog.kick, w.Watchdog.expired = counted, expired
from trailnav.cli.main import main
sys.exit(main(sys.argv[1:]))
"""
