"""Barrel heading (thesis 3.4.4): the direction of the laser fixes' displacement while a barrel moves, fused with its odometry's rotation."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from rsb_common.geometry import wrap_angle


@dataclass
class HeadingEstimator:
    """Heading of one barrel from consecutive laser fixes while it moves, fused with its odometry's rotation.

    The laser gives no heading, only positions; the barrel's odometry gives a yaw whose changes are
    good over short distances but whose offset is unknown at start (the barrel was placed by hand) and
    drifts. The state is a heading psi and its variance P:

    - every update, psi follows the odometry's yaw change (P grows by odom_drift_rad2_per_m per metre
      travelled);
    - once the fix has moved min_travel_m from the last anchor, the chord gives a measurement
      z = atan2(dy, dx) + (odometry rotation since the anchor) / 2 (on a constant-curvature arc the
      chord points half-way between the start and end headings), plus pi when driving in reverse. Whether
      it drove in reverse comes from the odometry when its position is given (its displacement between the
      chord's ends against its mean yaw: the wheels know), else from the caller's flag. An odometry displacement
      under half the chord tells no direction (its odometry of that instant has not arrived, a barrel starting off
      looks at rest): that chord waits, from the same anchor, until the odometry has seen the travel.
      Its variance is 2 fix_sigma_m^2 / s^2 for a chord of length s. psi moves toward z by the weight
      w = P / (P + 2 fix_sigma_m^2 / s^2): a complementary blend weighted by travel (long chords and
      uncertain odometry trust the laser). The chord's end becomes the next anchor.

    Without odometry yaw (None), psi is the last chord's heading. heading is None until a first chord.
    """

    min_travel_m: float = 0.1
    fix_sigma_m: float = 0.005
    odom_drift_rad2_per_m: float = 0.05 ** 2
    heading: float | None = None
    variance: float = math.inf
    _anchor: tuple | None = field(default=None, repr=False)        # (x, y, odom yaw at the anchor)
    _last: tuple | None = field(default=None, repr=False)          # (x, y, odom yaw) of the last update
    _anchor_odom: tuple | None = field(default=None, repr=False)   # odometry (x, y) at the anchor

    def carried(self, odom_yaw: float | None) -> float | None:
        """The heading at another instant, whose odometry yaw is odom_yaw: psi turned by the odometry's rotation since
        the last update (psi unchanged without a yaw)."""
        if self.heading is None or odom_yaw is None or self._last is None or self._last[2] is None:
            return self.heading
        return float(wrap_angle(self.heading + wrap_angle(float(odom_yaw) - self._last[2])))

    def reanchor(self, fix_xy, odom_yaw: float | None = None) -> float | None:
        """A fix taken while the barrel's heading should not be measured (e.g. it turns in place or is held):
        follow the odometry's rotation since the last update and restart the chord here, without a chord measurement."""
        x, y = (float(v) for v in fix_xy)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"fix must be finite, got {fix_xy!r}")
        yaw = None if odom_yaw is None or not math.isfinite(float(odom_yaw)) else float(odom_yaw)
        if self._last is not None and self.heading is not None and yaw is not None and self._last[2] is not None:
            self.heading = float(wrap_angle(self.heading + wrap_angle(yaw - self._last[2])))
        self._last = self._anchor = (x, y, yaw)
        self._anchor_odom = None
        return self.heading

    def update(self, fix_xy, odom_yaw: float | None = None, reverse: bool = False, odom_xy=None) -> float | None:
        """One laser fix (x, y) with the odometry yaw of the same instant; odom_xy: the odometry's position then, which
        tells whether the chord was driven in reverse; without it, `reverse` (the barrel drives backwards)."""
        x, y = (float(v) for v in fix_xy)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"fix must be finite, got {fix_xy!r}")
        yaw = None if odom_yaw is None or not math.isfinite(float(odom_yaw)) else float(odom_yaw)
        if self._last is not None:
            lx, ly, lyaw = self._last
            if self.heading is not None and yaw is not None and lyaw is not None:
                self.heading = float(wrap_angle(self.heading + wrap_angle(yaw - lyaw)))
                self.variance += self.odom_drift_rad2_per_m * math.hypot(x - lx, y - ly)
        self._last = (x, y, yaw)
        odom = None if odom_xy is None else (float(odom_xy[0]), float(odom_xy[1]))
        if self._anchor is None:
            self._anchor, self._anchor_odom = (x, y, yaw), odom
            return self.heading
        ax, ay, ayaw = self._anchor
        s = math.hypot(x - ax, y - ay)
        if s < self.min_travel_m:
            return self.heading
        if odom is not None and self._anchor_odom is not None and yaw is not None and ayaw is not None:
            mid = ayaw + 0.5 * float(wrap_angle(yaw - ayaw))
            dx, dy = odom[0] - self._anchor_odom[0], odom[1] - self._anchor_odom[1]
            along = dx * math.cos(mid) + dy * math.sin(mid)
            if abs(along) < 0.5 * s:       # the odometry has not seen this travel (it comes late, or the wheels slip):
                return self.heading        # no direction, no chord; the anchor stays for a longer one
            reverse = along < 0.0
        z = math.atan2(y - ay, x - ax) + (math.pi if reverse else 0.0)
        if yaw is not None and ayaw is not None:
            z += 0.5 * float(wrap_angle(yaw - ayaw))
        r = 2.0 * self.fix_sigma_m ** 2 / (s * s)
        if self.heading is None or yaw is None:
            self.heading, self.variance = float(wrap_angle(z)), r
        else:
            w = self.variance / (self.variance + r) if math.isfinite(self.variance) else 1.0
            self.heading = float(wrap_angle(self.heading + w * float(wrap_angle(z - self.heading))))
            self.variance = (1.0 - w) * self.variance if math.isfinite(self.variance) else r
        self._anchor, self._anchor_odom = (x, y, yaw), odom
        return self.heading
