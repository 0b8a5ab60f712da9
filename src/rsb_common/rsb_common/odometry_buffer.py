"""A robot's dead-reckoned poses by stamp (thesis 3.4.4: a laser fix is paired with the odometry of its own instant; the lead for its fixes, the barrel for the lead's measured pose)."""
from __future__ import annotations

import bisect
import math
from collections import deque

from rsb_common.geometry import wrap_angle


class OdometryBuffer:
    """The last `horizon_s` of one barrel's dead-reckoned poses (x, y, yaw) with their twists (v, omega), by stamp.

    At the lead the odometry crosses the radio, so it arrives 0.1-0.5 s after the scan of the same instant; on the
    barrel it is current, and carries the lead's measured pose from its instant to the command's arrival. `at(t)`
    interpolates between the two poses around t. Past the newest pose it carries that pose along a constant-curvature
    arc at its own twist, for `max_extrapolation_s` at most (a turn ends; an old twist is no forecast). Before the
    oldest pose it returns the oldest. Stamps are the barrel's, on the same clock as the lead's scans (sim time, or
    a synchronized clock on real robots).
    """

    def __init__(self, horizon_s: float = 3.0, max_extrapolation_s: float = 0.5):
        if not (horizon_s > 0 and max_extrapolation_s >= 0):
            raise ValueError(f"horizon_s must be > 0 and max_extrapolation_s >= 0, got {horizon_s}, "
                             f"{max_extrapolation_s}")
        self.horizon_s, self.max_extrapolation_s = float(horizon_s), float(max_extrapolation_s)
        self._t: deque[float] = deque()
        self._pose: deque[tuple] = deque()
        self._twist: deque[tuple] = deque()

    def __len__(self) -> int:
        return len(self._t)

    @property
    def oldest_stamp(self) -> float | None:
        return self._t[0] if self._t else None

    @property
    def newest(self) -> tuple | None:
        """(stamp, (x, y, yaw), (v, omega)) of the newest pose, None when empty."""
        return (self._t[-1], self._pose[-1], self._twist[-1]) if self._t else None

    def add(self, stamp: float, pose, twist=(0.0, 0.0)) -> bool:
        """Take one pose; False (and ignored) unless it is newer than every pose held (the radio reorders)."""
        stamp = float(stamp)
        x, y, yaw = (float(v) for v in pose)
        v, w = (float(r) for r in twist)
        if not all(math.isfinite(q) for q in (stamp, x, y, yaw, v, w)):
            raise ValueError(f"odometry must be finite, got stamp {stamp!r}, pose {pose!r}, twist {twist!r}")
        if self._t and stamp <= self._t[-1]:
            return False
        self._t.append(stamp)
        self._pose.append((x, y, yaw))
        self._twist.append((v, w))
        while len(self._t) > 2 and self._t[1] < stamp - self.horizon_s:
            self._t.popleft()
            self._pose.popleft()
            self._twist.popleft()
        return True

    def covers(self, t: float, max_gap: float) -> bool:
        """t lies within the history, between two poses at most max_gap s apart (or on one): at(t) interpolates."""
        if not self._t or not self._t[0] <= t <= self._t[-1]:
            return False
        k = bisect.bisect_left(self._t, t)
        return self._t[k] == t or self._t[k] - self._t[k - 1] <= max_gap

    def at(self, t: float) -> tuple | None:
        """The pose (x, y, yaw) at time t; None when empty."""
        if not self._t:
            return None
        t = float(t)
        if t >= self._t[-1]:
            x, y, yaw = self._pose[-1]
            v, w = self._twist[-1]
            tau = min(t - self._t[-1], self.max_extrapolation_s)
            mid = yaw + 0.5 * w * tau
            return (x + v * tau * math.cos(mid), y + v * tau * math.sin(mid), float(wrap_angle(yaw + w * tau)))
        if t <= self._t[0]:
            return self._pose[0]
        k = bisect.bisect_right(self._t, t)
        t0, t1 = self._t[k - 1], self._t[k]
        (x0, y0, a0), (x1, y1, a1) = self._pose[k - 1], self._pose[k]
        s = (t - t0) / (t1 - t0)
        return (x0 + s * (x1 - x0), y0 + s * (y1 - y0), float(wrap_angle(a0 + s * wrap_angle(a1 - a0))))
