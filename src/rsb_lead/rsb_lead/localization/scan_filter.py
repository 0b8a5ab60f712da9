"""Scan filtering (thesis 2.2): check a LaserScan and turn its valid ranges into map-frame points (REP-103 map frame, REP-117 ranges)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FilteredScan:
    """One scan in the map frame. Arrays are per beam (N,); points are NaN where a beam is not valid."""

    ranges: np.ndarray          # (N,) m, as received (float64)
    angles: np.ndarray          # (N,) rad, map-frame beam directions
    valid: np.ndarray           # (N,) bool: finite and within [range_min, range_max]
    points: np.ndarray          # (N, 2) m, map frame
    counts: dict                # beams by reason: valid, nan, no_return (+inf), too_close (-inf), out_of_range
    laser_pose: tuple           # (x m, y m, yaw rad) in the map frame
    angle_min: float            # rad, laser frame
    angle_increment: float      # rad
    range_min: float            # m
    range_max: float            # m

    @property
    def index(self) -> np.ndarray:
        """Beam indices of the valid beams."""
        return np.flatnonzero(self.valid)

    @property
    def xy(self) -> np.ndarray:
        """(M, 2) map-frame points of the valid beams."""
        return self.points[self.valid]


def _finite(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _laser_pose(laser_pose) -> tuple[float, float, float]:
    try:
        x, y, yaw = laser_pose
    except (TypeError, ValueError):
        raise ValueError(f"laser_pose must be (x, y, yaw), got {laser_pose!r}") from None
    return _finite("laser_pose x", x), _finite("laser_pose y", y), _finite("laser_pose yaw", yaw)


def filter_scan(ranges, angle_min: float, angle_max: float, angle_increment: float, range_min: float,
                range_max: float, laser_pose=(0.0, 0.0, 0.0)) -> FilteredScan:
    """Check a LaserScan's fields and return its valid beams as map-frame points, with the invalid beams counted.

    The beam count must agree with the angle fields (sensor_msgs/LaserScan: angle_max is the last
    beam's angle, so there are round((angle_max - angle_min) / angle_increment) + 1 beams); any
    disagreement, a non-finite or zero increment, or range_min >= range_max is a ValueError. Ranges
    that are NaN, +inf (no return), -inf (too close) or finite outside [range_min, range_max] are
    filtered and counted in ``counts``.
    """
    r = np.asarray(ranges, dtype=float)
    if r.ndim != 1:
        raise ValueError(f"ranges must be one-dimensional, got shape {r.shape}")
    angle_min = _finite("angle_min", angle_min)
    angle_max = _finite("angle_max", angle_max)
    inc = _finite("angle_increment", angle_increment)
    range_min = _finite("range_min", range_min)
    range_max = _finite("range_max", range_max)
    pose = _laser_pose(laser_pose)
    if inc == 0.0:
        raise ValueError("angle_increment must not be 0")
    if not 0.0 <= range_min < range_max:
        raise ValueError(f"need 0 <= range_min < range_max, got range_min {range_min} and range_max {range_max}")
    steps = (angle_max - angle_min) / inc
    expected = int(round(steps)) + 1
    if abs(steps - round(steps)) > 1e-3 or expected < 1:
        raise ValueError(f"angle fields are inconsistent: (angle_max - angle_min) / angle_increment = {steps:.6g} "
                         f"is not a whole number of increments >= 0 (angle_min {angle_min}, angle_max {angle_max}, "
                         f"angle_increment {inc})")
    if r.shape[0] != expected:
        raise ValueError(f"scan has {r.shape[0]} ranges but its angle fields give {expected} beams (angle_min "
                         f"{angle_min:.6g}, angle_max {angle_max:.6g}, angle_increment {inc:.6g} rad)")
    nan = np.isnan(r)
    pos_inf = r == np.inf
    neg_inf = r == -np.inf
    finite = ~(nan | pos_inf | neg_inf)
    with np.errstate(invalid="ignore"):
        inside = finite & (r >= range_min) & (r <= range_max)
    counts = {"valid": int(inside.sum()), "nan": int(nan.sum()), "no_return": int(pos_inf.sum()),
              "too_close": int(neg_inf.sum()), "out_of_range": int((finite & ~inside).sum())}
    x, y, yaw = pose
    angles = yaw + angle_min + inc * np.arange(expected)
    rr = np.where(inside, r, np.nan)
    points = np.column_stack([x + rr * np.cos(angles), y + rr * np.sin(angles)])
    return FilteredScan(r, angles, inside, points, counts, pose, angle_min, inc, range_min, range_max)
