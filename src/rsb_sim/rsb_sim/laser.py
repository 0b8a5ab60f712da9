"""Simulated SICK LMS200 (thesis 2.2): 180-degree planar scan by exact ray casting (rsb_common.raycast) against barrel circles and world segments.

Every beam is intersected exactly with every circle and segment, so barrels occlude each other
and the world. Ranges follow REP-117: no return within range_max is
+inf, a return closer than range_min is -inf. Figures of the device (SICK LMS200 technical
description, technical data): angular resolution 1 / 0.5 / 0.25 deg over 180 deg at 75 / 37.5 /
18.75 Hz (the mirror turns at 75 Hz, finer resolutions interlace revolutions); range
resolution 10 mm (cm mode; modelled as quantization); statistical error 5 mm (1 sigma, modelled
as Gaussian noise); typical range 32 m (thesis 2.2). Its systematic error (about +-15 mm) is not
modelled.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsb_common.raycast import cast

# LMS200 angular resolutions and the scan rates they allow (the mirror turns at 75 Hz; finer
# resolutions interlace 2 or 4 revolutions).
SCAN_RATE_HZ = {1.0: 75.0, 0.5: 37.5, 0.25: 18.75}


@dataclass(frozen=True)
class LaserParams:
    resolution_deg: float = 0.5
    max_range: float = 32.0      # m (thesis 2.2: typical range 32 m)
    min_range: float = 0.1       # m
    quantization: float = 0.01   # m, cm mode of the LMS200
    noise_std: float = 0.005     # m, 1-sigma statistical range error of the LMS200

    @property
    def beams(self) -> int:
        return int(round(180.0 / self.resolution_deg)) + 1

    def angles(self) -> np.ndarray:
        """Beam angles in the laser frame, -90 deg .. +90 deg."""
        return np.linspace(-np.pi / 2, np.pi / 2, self.beams)


def scan(laser_pose, params: LaserParams, circles=(), segments=(), rng=None) -> np.ndarray:
    """One scan from laser_pose (x, y, yaw) in the map frame; ranges in the laser frame (m)."""
    x, y, yaw = laser_pose
    ranges = cast(float(x), float(y), params.angles() + yaw, np.asarray(circles, dtype=float).reshape(-1, 3),
                  np.asarray(segments, dtype=float).reshape(-1, 4))
    hit = np.isfinite(ranges)
    if rng is not None and params.noise_std > 0:
        ranges[hit] += rng.normal(0.0, params.noise_std, hit.sum())
    if params.quantization > 0:
        ranges[hit] = np.round(ranges[hit] / params.quantization) * params.quantization
    ranges[(ranges > params.max_range)] = np.inf
    ranges[hit & (ranges < params.min_range)] = -np.inf   # REP-117: too close
    return ranges
