"""Beam visibility of barrels (thesis 3.4.4: enough beams must reach a barrel to localize it), by exact ray casting (rsb_common.raycast) or from a scan."""
from __future__ import annotations

import math
from typing import Mapping, NamedTuple

import numpy as np

from rsb_common.raycast import angular_extent, ray_circle_ranges

from .params import BARREL_RADIUS, NO_DETECTION, OCCLUDED, TOO_FEW_BEAMS
from .scan_filter import FilteredScan, _finite, _laser_pose


class Visibility(NamedTuple):
    """Beams a barrel would get: with nothing in front (free), not blocked (unblocked); whether no unblocked beam is within
    one increment of its centre's direction (centre_blocked: the detector cannot find it)."""

    free: int
    unblocked: int
    centre_blocked: bool = False


def _reason(visibility: tuple | None, min_beams: int) -> str:
    if visibility is not None:
        v = Visibility(*visibility)
        if v.free < min_beams:
            return TOO_FEW_BEAMS
        if v.unblocked < min_beams or v.centre_blocked:
            return OCCLUDED
    return NO_DETECTION


def _as_points(xy) -> tuple[np.ndarray, tuple]:
    a = np.asarray(xy, dtype=float)
    if a.shape[-1:] != (2,):
        raise ValueError(f"positions must have a last axis of 2 (x, y), got shape {a.shape}")
    return a.reshape(-1, 2), a.shape[:-1]


def _ray_hits(ox, oy, dx, dy, cx, cy, radius, min_range, max_range):
    """Range along unit rays (dx, dy) from (ox, oy) to circles (cx, cy) as the simulator casts it (inf for a miss), and the hits within [min_range, max_range]."""
    t = ray_circle_ranges(ox, oy, dx, dy, cx, cy, radius)
    return t, np.isfinite(t) & (t >= min_range) & (t <= max_range)


def cast_visible_beams(laser_pose, target_xy, others_xy=(), radius: float = BARREL_RADIUS,
                  resolution: float = math.radians(0.5), *, fov: float = math.pi, min_range: float = 0.1,
                  max_range: float = 32.0, require_centre: bool = False, chunk: int = 2_000_000):
    """Beams of the LMS200 that hit a barrel at target_xy and are not blocked by barrels at others_xy (thesis 3.4.4).

    laser_pose (x, y, yaw) in the map frame; beams at yaw - fov/2 + k * resolution, k = 0 .. round(fov /
    resolution) (resolution in rad: 0.5 deg is 0.00873 rad). target_xy is (2,) or (..., 2): the count
    is returned per position, an int for a single one. others_xy is (K, 2), the same occluders for all
    positions, or (..., K, 2), one set per position. A beam counts when it meets the target's circle
    within [min_range, max_range] and no other circle nearer, exactly as rsb_sim.laser casts it. With
    require_centre, the count is 0 unless a beam within one increment of the target's centre
    direction is seen: the detector (fit_barrels) needs one, so a barrel is detectable when this
    count is at least min_beams. Work is done in chunks of about `chunk` beam-occluder pairs.
    """
    resolution = _finite("resolution", resolution)
    if not 0.0 < resolution <= 0.2:
        raise ValueError(f"resolution is the angle between beams in rad (0 < resolution <= 0.2; 0.5 deg = "
                         f"{math.radians(0.5):.5f} rad), got {resolution}")
    x0, y0, yaw = _laser_pose(laser_pose)
    targets, shape = _as_points(target_xy)
    others = np.asarray(others_xy, dtype=float)
    if others.size == 0:
        others = np.zeros((len(targets), 0, 2))
    elif others.ndim == 2 and others.shape[1] == 2:
        others = np.broadcast_to(others, (len(targets),) + others.shape)
    else:
        if others.shape[-1:] != (2,) or others.shape[:-2] != shape:
            raise ValueError(f"others_xy must be (K, 2) or {shape + ('K', 2)}, got shape {others.shape}")
        others = others.reshape(len(targets), -1, 2)
    n_beams = int(round(fov / resolution)) + 1
    angle_min = -fov / 2.0
    dist, bearing, alpha = angular_extent(x0, y0, yaw, targets, radius)
    lo = np.floor((bearing - alpha - angle_min) / resolution).astype(int) - 1
    hi = np.ceil((bearing + alpha - angle_min) / resolution).astype(int) + 1
    lo, hi = np.clip(lo, 0, n_beams - 1), np.clip(hi, 0, n_beams - 1)
    counts = np.zeros(len(targets), dtype=int)
    width = int(np.max(hi - lo, initial=-1)) + 1
    if width <= 0:
        return _shape_counts(counts, shape)
    k_occ = others.shape[1]
    step = max(1, chunk // max(1, width * max(1, k_occ)))
    for a in range(0, len(targets), step):
        b = min(len(targets), a + step)
        beam = lo[a:b, None] + np.arange(width)[None, :]
        inside = beam <= hi[a:b, None]
        ang = yaw + angle_min + resolution * beam
        dx, dy = np.cos(ang), np.sin(ang)
        t, hit = _ray_hits(x0, y0, dx, dy, targets[a:b, 0, None], targets[a:b, 1, None], radius, min_range,
                           max_range)
        hit &= inside
        seen = hit.copy()
        if k_occ:
            occ = others[a:b]
            t_occ, _ = _ray_hits(x0, y0, dx[:, :, None], dy[:, :, None], occ[:, None, :, 0], occ[:, None, :, 1],
                                 radius, 0.0, np.inf)
            seen &= ~np.any(t_occ < t[:, :, None], axis=2)
        counts[a:b] = seen.sum(axis=1)
        if require_centre:     # a beam within one increment of the centre's direction must be seen (as fit_barrels)
            centre = (bearing[a:b, None] - angle_min) / resolution
            counts[a:b] *= np.any(seen & (np.abs(beam - centre) <= 1.0), axis=1)
    return _shape_counts(counts, shape)


def _shape_counts(counts, shape):
    return int(counts[0]) if shape == () else counts.reshape(shape)


def scan_visibility(fs: FilteredScan, positions: Mapping[int, tuple[float, float]], radius: float = BARREL_RADIUS,
                    block_margin_m: float = 0.1) -> dict[int, tuple[int, int]]:
    """Per predicted barrel {id: (x, y)}: Visibility(beams of this scan that would hit it with nothing in front, of those
    not blocked, whether the beam toward its nearest point is blocked).

    A beam is blocked when this scan saw something nearer than the predicted barrel's surface by more
    than block_margin_m: a return that is nearer, too close (-inf) or unknown (NaN). The evidence is
    the scan itself, so other barrels, world features and unknown objects (a worker) all occlude.
    """
    ids = list(positions)
    if not ids:
        return {}
    pts = np.asarray([positions[i] for i in ids], dtype=float).reshape(-1, 2)
    x0, y0, yaw = fs.laser_pose
    n = fs.ranges.shape[0]
    inc = fs.angle_increment
    dist, bearing, alpha = angular_extent(x0, y0, yaw, pts, radius)
    centre = (bearing - fs.angle_min) / inc     # fractional beam index
    half = alpha / abs(inc)
    lo = np.clip(np.floor(centre - half).astype(int) - 1, 0, n - 1)
    width = int(np.max(np.ceil(2 * half), initial=0)) + 3
    beam = np.minimum(lo[:, None] + np.arange(width)[None, :], n - 1)
    dup = np.zeros(beam.shape, dtype=bool)
    dup[:, 1:] = beam[:, 1:] == beam[:, :-1]             # clipped at the scan's last beam
    ang = fs.angles[beam]
    t, hit = _ray_hits(x0, y0, np.cos(ang), np.sin(ang), pts[:, 0, None], pts[:, 1, None], radius,
                       fs.range_min, fs.range_max)
    hit &= ~dup
    r = fs.ranges[beam]
    with np.errstate(invalid="ignore"):
        blocked = np.isnan(r) | (r == -np.inf) | (np.isfinite(r) & (r < t - block_margin_m))
    free = hit.sum(axis=1)
    unblocked = (hit & ~blocked).sum(axis=1)
    # no unblocked beam within one increment of the centre's direction (the barrel's nearest point)
    centre_blocked = (free > 0) & ~np.any(hit & ~blocked & (np.abs(beam - centre[:, None]) <= 1.0), axis=1)
    return {i: Visibility(int(free[k]), int(unblocked[k]), bool(centre_blocked[k])) for k, i in enumerate(ids)}
