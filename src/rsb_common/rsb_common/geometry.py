"""Planar geometry of the map frame and the robot frame {R} (thesis 3.2.1, eq. 4-5): angle wrap, frame transforms, point-in-polygon, polygon distances and simplicity."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

_Point = tuple[float, float]


def wrap_angle(a):
    """Angle(s) wrapped to (-pi, pi], unchanged (exactly) when already there; a float for a float, an array for an array."""
    if isinstance(a, (float, int)):
        w = math.remainder(a, math.tau)
        return math.pi if w <= -math.pi else w
    a = np.asarray(a, dtype=float)
    return np.where((a > -np.pi) & (a <= np.pi), a, np.pi - (np.pi - a) % (2.0 * np.pi))


def to_robot_frame(start, target):
    """eq. 4-5: map point target (x, y) in the frame {R} at start (x, y, yaw) as (Rx, Ry); (k, 2) points give a (k, 2) array."""
    x0, y0, yaw = start
    c, s = math.cos(yaw), math.sin(yaw)
    if np.ndim(target) == 1:
        dx, dy = target[0] - x0, target[1] - y0
        return c * dx + s * dy, -s * dx + c * dy
    pts = np.asarray(target, dtype=float)
    dx, dy = pts[..., 0] - x0, pts[..., 1] - y0
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def to_map_frame(start, points) -> np.ndarray:
    """Robot-frame rows (Rx, Ry[, Rpsi]) to map-frame (x, y[, yaw]) from start (x, y, yaw); the yaw wrapped to [-pi, pi)."""
    x0, y0, yaw = start
    c, s = math.cos(yaw), math.sin(yaw)
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    x = x0 + c * pts[:, 0] - s * pts[:, 1]
    y = y0 + s * pts[:, 0] + c * pts[:, 1]
    if pts.shape[1] < 3:
        return np.column_stack([x, y])
    return np.column_stack([x, y, wrap_angle(yaw + pts[:, 2])])


def carried(pose, odom_then, odom_now) -> tuple:
    """pose (x, y, yaw) of an instant moved on by the odometry's motion since it, odom_then to odom_now (both in the odometry's own frame): pose composed with odom_then^-1 odom_now."""
    dx, dy = to_robot_frame(odom_then, odom_now[:2])
    x, y = to_map_frame(pose, [(dx, dy)])[0]
    return float(x), float(y), float(wrap_angle(pose[2] + wrap_angle(odom_now[2] - odom_then[2])))


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad) of a rotation quaternion, about the z axis (REP-103)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by yaw about the z axis."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def _on_boundary(px, py, x0, y0, x1, y1, tolerance: float = 1e-9):
    """(N, E) bool: point n lies on edge e within tolerance metres."""
    ex, ey = x1 - x0, y1 - y0
    length = np.hypot(ex, ey)
    qx, qy = px - x0, py - y0
    safe = np.where(length > 0, length, 1.0)
    off = np.abs(ex * qy - ey * qx) / safe
    along = (qx * ex + qy * ey) / safe
    on_edge = (off <= tolerance) & (along >= -tolerance) & (along <= length + tolerance)
    return np.where(length > 0, on_edge, np.hypot(qx, qy) <= tolerance)


def points_in_polygon(points, polygon) -> np.ndarray:
    """(N,) bool: which points (N, 2) lie strictly inside the polygon or on its boundary (even-odd rule)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    poly = np.asarray(polygon, dtype=float).reshape(-1, 2)
    px, py = pts[:, :1], pts[:, 1:]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddles = (y0 > py) != (y1 > py)                                     # (N, E)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    inside = np.count_nonzero(straddles & (px < x_cross), axis=1) % 2 == 1
    return inside | _on_boundary(px, py, x0, y0, x1, y1).any(axis=1)


def point_in_polygon(x: float, y: float, polygon) -> bool:
    """One point: points_in_polygon for (x, y)."""
    return bool(points_in_polygon([(x, y)], polygon)[0])


def distance_to_polyline(points, line) -> np.ndarray:
    """Distance of each point (k, 2) to the polyline (m, 2)."""
    points, line = np.atleast_2d(np.asarray(points, float)), np.asarray(line, float)
    if len(line) == 1:
        return np.hypot(*(points - line[0]).T)
    a, b = line[:-1], line[1:]
    ab = b - a
    den = np.maximum((ab * ab).sum(-1), 1e-18)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(-1) / den[None], 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - proj, axis=-1).min(axis=1)


def distance_to_boundary(points, polygon) -> np.ndarray:
    """Distance of each point (k, 2) to the polygon's boundary (its closed edge loop)."""
    poly = np.asarray(polygon, float)
    return distance_to_polyline(points, np.vstack([poly, poly[:1]]))


def inside_or_near(points, polygon, margin: float) -> np.ndarray:
    """(N,) bool: each point inside the polygon, or within margin (m) of its boundary."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return points_in_polygon(pts, polygon) | (distance_to_boundary(pts, polygon) <= margin)


def polygon_is_simple(polygon: Sequence[Sequence[float]]) -> bool:
    """At least 3 distinct consecutive vertices, nonzero area, and no edge touching a non-adjacent one."""
    return polygon_defect(polygon) is None


def polygon_is_convex(polygon: Sequence[Sequence[float]]) -> bool:
    """A simple polygon whose turns all have one sign (collinear vertices allowed): every segment between two
    points inside it stays inside."""
    pts = np.asarray(polygon, dtype=float)
    if not polygon_is_simple(polygon):
        return False
    d = np.roll(pts, -1, axis=0) - pts
    turn = d[:, 0] * np.roll(d, -1, axis=0)[:, 1] - d[:, 1] * np.roll(d, -1, axis=0)[:, 0]
    return bool((turn >= -1e-12).all() or (turn <= 1e-12).all())


def polygon_defect(polygon: Sequence[Sequence[float]]) -> str | None:
    """Why the polygon is not simple, or None."""
    points = [(float(x), float(y)) for x, y in polygon]
    n = len(points)
    if n < 3:
        return f"expected at least 3 vertices, got {n}"
    edges = [(points[i], points[(i + 1) % n]) for i in range(n)]
    for i, (a, b) in enumerate(edges):
        if a == b:
            return f"vertices {i} and {(i + 1) % n} coincide"
    if all(_cross(points[0], points[1], p) == 0 for p in points[2:]):
        return "has zero area (all vertices on one line)"
    for i in range(n):
        for j in range(i + 1, n):
            (a, b), (p, q) = edges[i], edges[j]
            if j == i + 1:  # b == p is shared: only a fold back along the same line overlaps
                bad = _folds_back(b, a, q)
            elif i == 0 and j == n - 1:  # a == q is shared
                bad = _folds_back(a, b, p)
            else:
                bad = _segments_intersect(a, b, p, q)
            if bad:
                return f"is self-intersecting: edge {i}-{(i + 1) % n} meets edge {j}-{(j + 1) % n}"
    xs, ys = zip(*points, strict=False)
    extent = max(max(xs) - min(xs), max(ys) - min(ys))
    if abs(sum(a[0] * b[1] - b[0] * a[1] for a, b in edges)) <= 1e-12 * extent**2:
        return "has zero area"
    return None


def _cross(o: _Point, a: _Point, b: _Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _folds_back(shared: _Point, a: _Point, b: _Point) -> bool:
    """Edges shared-a and shared-b lie on one line and point the same way (they overlap)."""
    same_direction = (a[0] - shared[0]) * (b[0] - shared[0]) + (a[1] - shared[1]) * (b[1] - shared[1]) > 0
    return _cross(shared, a, b) == 0 and same_direction


def _in_box(p: _Point, a: _Point, b: _Point) -> bool:
    return min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])


def _segments_intersect(a: _Point, b: _Point, p: _Point, q: _Point) -> bool:
    """Closed segments a-b and p-q share at least one point."""
    d1, d2, d3, d4 = _cross(p, q, a), _cross(p, q, b), _cross(a, b, p), _cross(a, b, q)
    if ((d1 > 0) != (d2 > 0) and d1 != 0 and d2 != 0) and ((d3 > 0) != (d4 > 0) and d3 != 0 and d4 != 0):
        return True
    return (
        (d1 == 0 and _in_box(a, p, q))
        or (d2 == 0 and _in_box(b, p, q))
        or (d3 == 0 and _in_box(p, a, b))
        or (d4 == 0 and _in_box(q, a, b))
    )
