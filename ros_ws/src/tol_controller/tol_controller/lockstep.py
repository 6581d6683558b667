"""When a pose-triggered controller computes a new command: the control ticks of the incoming
pose stamps (``controller_node`` with ``trigger:=pose``, the simulator in lockstep). No rclpy.

Each pose carries a stamp t (simulated seconds). ``LockstepTicks.on_stamp(t)`` says what to do:

    NEW      a control tick is due: compute a command (the first stamp, or t >= the next tick)
    REPEAT   the stamp of the last tick again (the simulator re-sends while it waits for the
             command): publish the same command again
    SKIP     a stamp between ticks (the path samples in between): nothing to send
    RESTART  the stamps went back (the simulator reset after a blow-up or began a new trial,
             or the last stamp lay in the future): a new episode -- reset the controller and
             compute a command for t

Before RESTART existed, one stamp far in the future (t = 1e6) or stamps going back to 0 left
the next tick out of reach, and a lockstep pair waited for each other for good.
"""

from __future__ import annotations

import enum
import math

from tol_controller.checks import require_number

_EPS = 1e-9


class Tick(enum.Enum):
    NEW = "new"
    REPEAT = "repeat"
    SKIP = "skip"
    RESTART = "restart"


class LockstepTicks:
    """The tick decision for a stream of pose stamps; ``dt`` is the control period (s)."""

    def __init__(self, dt: float) -> None:
        self.dt = require_number("dt", dt, 0, strict=True)
        self.last: float | None = None      # stamp of the last tick
        self.next: float | None = None      # earliest stamp of the next tick

    def on_stamp(self, t: float) -> Tick:
        """What stamp ``t`` asks for; a non-finite stamp is skipped (nothing can be timed by
        it)."""
        if not math.isfinite(t):
            return Tick.SKIP
        if self.last is not None and abs(t - self.last) < _EPS:
            return Tick.REPEAT
        if self.last is not None and t < self.last - _EPS:
            self._tick(t)
            return Tick.RESTART
        if self.next is not None and t < self.next - _EPS:
            return Tick.SKIP
        self._tick(t)
        return Tick.NEW

    def _tick(self, t: float) -> None:
        self.last, self.next = t, t + self.dt
