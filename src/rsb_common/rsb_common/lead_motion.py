"""The lead's drive between stations (issue 13), ROS-free: the rest-to-rest trapezoidal speed profile, shared by the simulated vehicle and the lead's station timing.

Accelerate at max_accel, cruise at max_speed, brake at max_accel; a triangle (peak sqrt(a d)) when
the distance d is shorter than max_speed^2 / max_accel.
"""
from __future__ import annotations

import math
import numbers

import numpy as np


def _finite(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _plan(distance: float, max_speed: float, max_accel: float) -> tuple[float, float, float, float]:
    """(peak speed, end of acceleration, start of braking, duration) of the rest-to-rest profile over distance."""
    if distance >= max_speed * max_speed / max_accel:                  # trapezoid: max_speed is reached
        ramp = max_speed / max_accel
        duration = distance / max_speed + ramp
        return max_speed, ramp, duration - ramp, duration
    half = math.sqrt(distance / max_accel)                              # triangle
    return max_accel * half, half, half, 2.0 * half


def profile_time(distance: float, max_speed: float, max_accel: float) -> float:
    """Travel time (s) of the rest-to-rest trapezoidal profile over distance (m) under max_speed and max_accel."""
    if not (_finite(distance) and distance >= 0):
        raise ValueError(f"distance must be a finite number >= 0 m, got {distance!r}")
    for name, value in (("max_speed", max_speed), ("max_accel", max_accel)):
        if not (_finite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return _plan(float(distance), float(max_speed), float(max_accel))[3]


def profile_position(t, distance: float, max_speed: float, max_accel: float):
    """Distance (m) covered t s into the rest-to-rest profile over `distance` (t may be an array; clipped to
    [0, profile_time])."""
    vp, t1, t2, duration = _plan(float(distance), float(max_speed), float(max_accel))
    tt = np.clip(np.asarray(t, dtype=float), 0.0, duration)
    a = float(max_accel)
    ramp = 0.5 * a * t1 * t1
    s = np.where(tt < t1, 0.5 * a * tt * tt,
                 np.where(tt <= t2, ramp + vp * (tt - t1),
                          distance - 0.5 * a * (duration - tt) ** 2))
    return float(s) if np.ndim(s) == 0 else s
