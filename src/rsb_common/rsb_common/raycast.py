"""Exact planar ray casting against circles and segments (thesis 2.2, the laser's beams): the one beam-visibility computation of the simulator, the localization, the planner and the validator.

numba compiles the kernels when it is installed; without it the same code runs interpreted.
"""
from __future__ import annotations

import numpy as np


def ray_circle(ox: float, oy: float, dx: float, dy: float, cx: float, cy: float, r: float) -> float:
    """Distance along the unit ray (o, d) to its first intersection with a circle; inf for none.

    A ray starting inside the circle hits its far side.
    """
    ocx, ocy = cx - ox, cy - oy
    tca = dx * ocx + dy * ocy                      # projection of the centre on the ray
    d2 = ocx * ocx + ocy * ocy - tca * tca         # squared ray-centre distance
    r2 = r * r
    if d2 > r2:
        return np.inf
    thc = np.sqrt(r2 - d2)
    t = tca - thc if tca - thc > 0.0 else tca + thc
    return t if t > 0.0 else np.inf


def ray_segment(ox: float, oy: float, dx: float, dy: float, x0: float, y0: float, x1: float, y1: float) -> float:
    """Distance along the unit ray (o, d) to the segment (x0, y0)-(x1, y1); inf for none."""
    ex, ey = x1 - x0, y1 - y0
    denom = dx * ey - dy * ex                      # cross(d, e)
    if abs(denom) < 1e-12:
        return np.inf
    px, py = x0 - ox, y0 - oy
    t = (px * ey - py * ex) / denom
    u = (px * dy - py * dx) / denom
    return t if (t > 0.0 and 0.0 <= u <= 1.0) else np.inf


def cast(ox: float, oy: float, angles, circles, segments) -> np.ndarray:
    """Exact ranges of every beam (map-frame angles) to the nearest circle (cx, cy, r) or segment (x0 y0 x1 y1)."""
    out = np.full(angles.shape[0], np.inf)
    for k in range(angles.shape[0]):
        dx, dy = np.cos(angles[k]), np.sin(angles[k])
        best = np.inf
        for j in range(circles.shape[0]):
            best = min(best, ray_circle(ox, oy, dx, dy, circles[j, 0], circles[j, 1], circles[j, 2]))
        for j in range(segments.shape[0]):
            best = min(best, ray_segment(ox, oy, dx, dy, segments[j, 0], segments[j, 1], segments[j, 2],
                                         segments[j, 3]))
        out[k] = best
    return out


try:   # one scan of 361 beams against 100 barrels is 36 100 exact intersections: compile them
    from numba import njit
    ray_circle = njit(cache=True)(ray_circle)
    ray_segment = njit(cache=True)(ray_segment)
    cast = njit(cache=True)(cast)
except ImportError:  # same code, interpreted
    pass


def box_segments(center, size, yaw=0.0) -> np.ndarray:
    """The 4 edges (4, 4) of a rectangle of size (length, width) at center, rotated by yaw."""
    L, W = size
    corners = np.array([[L, W], [-L, W], [-L, -W], [L, -W]]) / 2.0
    c, s = np.cos(yaw), np.sin(yaw)
    pts = corners @ np.array([[c, s], [-s, c]]) + np.asarray(center, dtype=float)
    return np.hstack([pts, np.roll(pts, -1, axis=0)])


def polyline_segments(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.hstack([pts[:-1], pts[1:]])


def world_geometry(features):
    """Circles (C, 3) and segments (S, 4) the laser sees, from the scenario's world features."""
    circles, segments = [], []
    for f in features:
        if f.kind == "circle":
            circles.append((*f.center, f.radius))
        elif f.kind == "line":
            segments.extend(polyline_segments(f.points))
        elif f.kind == "box":
            segments.extend(box_segments(f.center, f.size, f.yaw))
    return np.array(circles, dtype=float).reshape(-1, 3), np.array(segments, dtype=float).reshape(-1, 4)


def beam_angles(yaw: float, resolution: float, count: int | None = None) -> np.ndarray:
    """Map-frame angles of a 180-degree scan at yaw: yaw - pi/2 + resolution k, k = 0 ... count - 1 (all beams by default)."""
    n = int(round(np.pi / resolution)) + 1 if count is None else count
    return yaw - np.pi / 2 + resolution * np.arange(n)


def circle_hits(ox: float, oy: float, angles, ranges, circles, tolerance: float = 1e-6) -> np.ndarray:
    """Index of the circle (cx, cy, r) each beam's return lies on (-1: none, or something else)."""
    angles = np.asarray(angles, dtype=float)
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    if not len(circles):
        return np.full(len(angles), -1)
    r = np.where(np.isfinite(ranges), ranges, 0.0)
    px = ox + np.cos(angles) * r
    py = oy + np.sin(angles) * r
    d = np.hypot(px[:, None] - circles[None, :, 0], py[:, None] - circles[None, :, 1]) - circles[None, :, 2]
    k = np.argmin(np.abs(d), axis=1)
    ok = np.isfinite(ranges) & (np.abs(d[np.arange(len(angles)), k]) < tolerance)
    return np.where(ok, k, -1)


def ray_circle_ranges(ox, oy, dx, dy, cx, cy, r) -> np.ndarray:
    """ray_circle for arrays: range along the unit rays (dx, dy) from (ox, oy) to the circles (cx, cy, r), broadcast; inf for a miss."""
    ocx, ocy = cx - ox, cy - oy
    tca = dx * ocx + dy * ocy
    d2 = ocx * ocx + ocy * ocy - tca * tca
    r2 = r * r
    thc = np.sqrt(np.maximum(r2 - d2, 0.0))
    t = np.where(tca - thc > 0.0, tca - thc, tca + thc)
    return np.where((d2 <= r2) & (t > 0.0), t, np.inf)


def angular_extent(ox: float, oy: float, yaw: float, xy, r):
    """(distance, bearing from yaw in [-pi, pi), half-angle) under which circles of radius r at xy (..., 2) appear from (ox, oy); the beams within bearing +- half-angle meet them."""
    from .geometry import wrap_angle

    d = np.asarray(xy, dtype=float) - (ox, oy)
    dist = np.hypot(d[..., 0], d[..., 1])
    bearing = wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - yaw)
    half = np.arcsin(np.minimum(1.0, r / np.maximum(dist, 1e-12)))
    return dist, bearing, half
