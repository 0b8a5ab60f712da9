"""Local trajectory generation in the robot frame {R} (thesis 4.3.2): the cubic time law s(t) (eq. 4-8), waypoints (eq. 4-10 ... 4-12), and the wheel-angle set points of the revised scheme (Fig. 4-8), on the path curves of rsb_common.paths."""
from __future__ import annotations

import math

import numpy as np

from rsb_common import time_law
from rsb_common.paths import Parabola, PlanarPath


def time_law_s(length: float, duration: float, t, law: int = time_law.CUBIC):
    """s(t) with s(0) = 0, s(T) = L and zero speed at both ends: eq. 4-8 (cubic) or the trapezoid (rsb_common.time_law)."""
    return length * time_law.fraction(law, np.asarray(t, dtype=float) / duration)


def cubic_time_law(length: float, duration: float, t):
    """eq. 4-8: s(t) with s(0) = 0, s(T) = L and zero speed at both ends."""
    return time_law_s(length, duration, t, time_law.CUBIC)


def waypoints(path: PlanarPath, duration: float, period: float, law: int = time_law.CUBIC):
    """Waypoints (k, 3) of (Rx, Ry, Rpsi) at t = period, 2 period, ..., duration (the last one at T), and s there."""
    n = max(1, round(duration / period))
    s = time_law_s(path.length, duration, np.arange(1, n + 1) * (duration / n), law)
    return np.array([path.pose_at(float(v)) for v in s]), s


def thesis_waypoints(path: Parabola, duration: float, period: float):
    """The thesis iteration (eq. 4-10 ... 4-12): step along the previous heading by the arc increment."""
    n = max(1, round(duration / period))
    s = cubic_time_law(path.length, duration, np.arange(0, n + 1) * (duration / n))
    x, out = 0.0, []
    for k in range(1, n + 1):
        psi = math.atan(2.0 * path.c * x)
        x += path.direction * (s[k] - s[k - 1]) * math.cos(psi)           # eq. 4-10
        out.append((x, path.c * x * x, math.atan(2.0 * path.c * x)))   # eq. 4-11, 4-12
    return np.array(out)


def wheel_setpoints(path: PlanarPath, s, wheel_radius: float, track_width: float) -> np.ndarray:
    """Revised scheme (Fig. 4-8): wheel-angle increments (k, 2) from the start for a robot that follows
    the path exactly: with sigma = direction s the distance along the robot's +x and psi(s) its yaw
    (continuous, not wrapped), each wheel travels sigma -+ (D/2) psi; this holds driving backwards too."""
    s = np.asarray(s, dtype=float)
    psi = np.array([path.pose_at(float(v))[2] for v in s])
    sigma = path.direction * s
    left = (sigma - track_width / 2.0 * psi) / wheel_radius
    right = (sigma + track_width / 2.0 * psi) / wheel_radius
    return np.column_stack([left, right])
