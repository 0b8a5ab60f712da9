"""A barrel's travel scale: its true travel (laser fixes) over its dead-reckoned travel (thesis 6.1, external error).

ROS-free. A barrel whose wheels creep, or whose rolling radius is off, believes it covered its
segment when it is short of it (or past it), and dead reckoning cannot see that. The lead can:
at each command period it pairs the barrel's latest fix with the barrel's odometry at that fix.
The trapezoidal time law brings a barrel nearly to rest at every period boundary, so a pair is
taken where neither the radio's delay of the odometry nor the scan's timing matter much. The
ratio of the summed fix steps to the summed odometry steps is the barrel's scale r (its
identification nudge gives the first step, so the plan's first period is scaled too), and a MOVE
waypoint is placed at measured + (waypoint - measured) / r, so that the barrel's short (or long)
travel ends where the plan wants it, stretched by at most MAX_STRETCH (docs/lead.md, "Travel scale").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

MIN_STEP = 0.2            # m of odometry travel for a pair of samples to count (laser noise ~5 mm)
LIMITS = (0.8, 1.25)      # a pair, or the scale, outside these is not a barrel's scale (a reset odom frame, a mix-up)
MAX_STRETCH = 1.1         # a waypoint is stretched by at most this: a barrel asked for 1.2 times the plan's speed
                          # ran saturated at the end of a period, swung its heading and left its path (lossy radio)


@dataclass
class TravelScale:
    laser: float = 0.0                # m, summed fix steps of the counted pairs
    odom: float = 0.0                 # m, summed odometry steps of the same pairs
    pairs: int = 0
    _last: tuple | None = None        # ((x, y) fix, (x, y) odometry) of the previous sample

    def sample(self, fix, odom) -> None:
        """One (fix, odometry at that fix) pair, taken at a command period's start."""
        if fix is None or odom is None:
            return
        here = ((float(fix[0]), float(fix[1])), (float(odom[0]), float(odom[1])))
        if self._last is not None:
            dl = math.dist(here[0], self._last[0])
            do = math.dist(here[1], self._last[1])
            if do < MIN_STEP and dl < MIN_STEP:
                return                        # barely moved: keep the older sample as this step's start
            self.step(dl, do)
        self._last = here

    def step(self, laser_m: float, odom_m: float, min_step: float = MIN_STEP) -> bool:
        """Count one move seen both ways (laser_m by the fixes, odom_m by the barrel's odometry, at rest at both
        ends); False if it is too short or its ratio is not a barrel's scale."""
        if odom_m < min_step or not LIMITS[0] <= laser_m / odom_m <= LIMITS[1]:
            return False
        self.laser, self.odom, self.pairs = self.laser + laser_m, self.odom + odom_m, self.pairs + 1
        return True

    @property
    def scale(self) -> float:
        """True travel per metre of dead-reckoned travel (1.0 until a pair has counted)."""
        return self.laser / self.odom if self.pairs else 1.0

    def waypoint(self, measured, waypoint) -> tuple:
        """(x, y) to command so that a barrel at `measured` that travels `scale` times its odometry ends at `waypoint`
        (stretched by at most MAX_STRETCH: the plan leaves a barrel that little speed to spare)."""
        k = min(1.0 / self.scale, MAX_STRETCH)
        return (measured[0] + (waypoint[0] - measured[0]) * k, measured[1] + (waypoint[1] - measured[1]) * k)
