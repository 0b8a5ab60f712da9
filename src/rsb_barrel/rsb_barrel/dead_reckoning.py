"""Dead reckoning from wheel-encoder increments (thesis eq. 4-13 ... 4-15) and its inverse (eq. 4-16).

ROS-free. Each increment is taken as an arc of constant radius: heading change
dpsi = r (dthR - dthL) / D (eq. 4-13), chord in the robot frame from eq. 4-14 (the thesis
approximates the chord by the arc length; here the exact chord 2 R sin(dpsi/2) is used, which
equals the arc for small dpsi), rotated into the map frame (eq. 4-15).

`inverse_increments` is eq. 4-16, the wheel-angle increments for a chord (dx, dy) in {R}: the
chord angle a = atan(dy/dx) is dpsi/2 (eq. 4-14), so dthR - dthL = 2 D a / r, and
dthL + dthR = 2 ds / r with the arc length ds = chord a / sin(a) (the thesis's ds ~ chord gives
dth = (sqrt(dx^2 + dy^2) -+ D a) / r, its first quadrant formula). Made exact, and extended to all
quadrants with a signed chord (negative when dx < 0: driving backwards) and a in (-90, 90] deg
(dx = 0: a = 90 deg, chord = dy, a semicircle), it inverts `DeadReckoning.update` exactly for
motions of any size.
"""
from __future__ import annotations

import math

from rsb_common.geometry import wrap_angle


def inverse_increments(dx: float, dy: float, wheel_radius: float, track_width: float) -> tuple[float, float]:
    """eq. 4-16: wheel-angle increments (dthL, dthR) in rad that move the robot by (dx, dy) in {R} along one constant-curvature arc."""
    if not (wheel_radius > 0 and track_width > 0):
        raise ValueError("wheel_radius and track_width must be > 0")
    if not (math.isfinite(dx) and math.isfinite(dy)):
        raise ValueError(f"motion not finite: dx = {dx}, dy = {dy}")
    if dx == 0.0 and dy == 0.0:
        return 0.0, 0.0
    if dx == 0.0:
        half, chord = math.pi / 2.0, dy                     # semicircle; chord angle +90 deg
    else:
        sign = 1.0 if dx > 0 else -1.0
        half = math.atan2(sign * dy, sign * dx)             # atan(dy/dx) in (-90, 90) deg, = dpsi / 2
        chord = sign * math.hypot(dx, dy)                   # signed: backwards when dx < 0
    ds = chord * (half / math.sin(half) if abs(half) > 1e-9 else 1.0)   # arc length of the centre
    return (ds - track_width * half) / wheel_radius, (ds + track_width * half) / wheel_radius


class DeadReckoning:
    """Pose from wheel-angle readings, one constant-radius arc per increment (eq. 4-13 ... 4-15)."""

    def __init__(self, wheel_radius: float, track_width: float, pose=(0.0, 0.0, 0.0)):
        if not (wheel_radius > 0 and track_width > 0):
            raise ValueError("wheel_radius and track_width must be > 0")
        self.r, self.D = wheel_radius, track_width
        self.x, self.y, self.yaw = (float(v) for v in pose)
        self._last = None   # wheel angles (left, right) of the previous reading

    @property
    def pose(self):
        return self.x, self.y, self.yaw

    def reset(self, pose) -> None:
        """Adopt an external pose fix (the lead's laser measurement); wheel history is kept."""
        self.x, self.y, self.yaw = (float(v) for v in pose)

    def update(self, left_angle: float, right_angle: float):
        """Integrate from the previous wheel angles to these (rad); returns the new pose."""
        if self._last is None:
            self._last = (left_angle, right_angle)
            return self.pose
        d_l, d_r = left_angle - self._last[0], right_angle - self._last[1]
        self._last = (left_angle, right_angle)
        ds = self.r * (d_l + d_r) / 2.0                     # arc length of the centre
        dpsi = self.r * (d_r - d_l) / self.D                # eq. 4-13
        half = dpsi / 2.0
        chord = ds * (math.sin(half) / half if abs(half) > 1e-9 else 1.0)
        # eq. 4-14 in the robot frame is (chord cos(dpsi/2), chord sin(dpsi/2)); eq. 4-15 rotates it.
        heading = self.yaw + half
        self.x += chord * math.cos(heading)
        self.y += chord * math.sin(heading)
        self.yaw = wrap_angle(float(self.yaw + dpsi))
        return self.pose


def odometry_twist(before, after, dt: float) -> tuple[float, float]:
    """(v m/s, omega rad/s) in the robot frame between two dead-reckoned poses dt s apart, inverting eq. 4-14/4-15 (the chord lies at the mean heading)."""
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    dpsi = float(wrap_angle(after[2] - before[2]))
    mid = before[2] + 0.5 * dpsi
    chord = (after[0] - before[0]) * math.cos(mid) + (after[1] - before[1]) * math.sin(mid)
    half = 0.5 * dpsi
    ds = chord * (half / math.sin(half) if abs(half) > 1e-9 else 1.0)      # arc length from the chord
    return ds / dt, dpsi / dt
