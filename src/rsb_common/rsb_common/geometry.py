"""Planar geometry of the map frame and the robot frame {R} (thesis 3.2.1, eq. 4-5): angle wrap, frame transforms, point-in-polygon and polygon distances."""
from __future__ import annotations

import math

import numpy as np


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
