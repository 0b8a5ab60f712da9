"""The Path Planning Problem (thesis 3.3): a parabola per barrel from its pose to its target (eq. 3-1 ... 3-4), kept inside the work area, with a turn in place to a new initial heading when none exists.

ROS-free. The global parabola in the barrel's frame {L} (origin at its position, x along its
heading) is the same curve as the barrel's own order-2 local path (eq. 4-6), so both use
rsb_common.paths.Parabola. A path is rejected, as in the thesis, when it is singular
(X_f' ~ 0: the target abeam) or leaves the work-area polygon; the barrel then turns in place to
the nearest heading, in steps, from which the parabola exists and stays inside (the straight
line to the target is among the candidates). A parabola whose vertex curvature 2c exceeds 2/D
(the inner wheel would have to reverse) counts as singular too: near-abeam targets give such
hairpins, which the cubic time law cannot drive within the wheels' speed. A target behind the barrel (X_f' < 0) is reached
along the parabola driving backwards (eq. 3-4 allows either sign).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rsb_common.geometry import distance_to_boundary, points_in_polygon, to_map_frame, to_robot_frame
from rsb_common.paths import Parabola, SingularPath
from rsb_common.scenario import RobotParams


class NoPath(ValueError):
    """No parabola from this barrel's pose (after any turn in place) stays inside the work area."""


@dataclass(frozen=True)
class GlobalPath:
    """One barrel's path: an optional turn in place at the start, then the parabola to the target."""
    barrel_id: int
    start: tuple                 # (x, y, yaw) map frame
    target: tuple                # (x, y)
    heading: float               # yaw after the turn in place (rad, map frame)
    turn: float                  # signed turn in place before the parabola (rad, 0 = none)
    parabola: Parabola
    table_s: np.ndarray          # arc-length table (m) ...
    table_xy: np.ndarray         # ... and the map points on it (k, 2), for fast interpolation
    table_yaw: np.ndarray        # robot yaw along the path (rad, unwrapped)
    table_wheel: np.ndarray      # the outer wheel's travel (m) from the start: ds + |dyaw| D/2

    def s_at_wheel(self, w) -> np.ndarray:
        """Arc length at which the outer wheel has travelled w (inverse of table_wheel)."""
        return np.interp(w, self.table_wheel, self.table_s)

    def wheel_at(self, s) -> np.ndarray:
        return np.interp(s, self.table_s, self.table_wheel)

    @property
    def length(self) -> float:
        return float(self.table_s[-1])

    def points(self, s) -> np.ndarray:
        """Map-frame (x, y) at arc lengths s (any shape) by interpolation of the table (< 0.1 mm error)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        return np.stack([np.interp(s, self.table_s, self.table_xy[:, 0]),
                         np.interp(s, self.table_s, self.table_xy[:, 1])], axis=-1)

    def yaw(self, s) -> np.ndarray:
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        return np.interp(s, self.table_s, self.table_yaw)

    def coefficients(self) -> dict:
        """eq. 3-9: A X^2 + B Y^2 + C XY + D X + E Y + F = 0 of the parabola in the map frame."""
        c, (x0, y0), psi = self.parabola.c, self.start[:2], self.heading
        cs, sn = math.cos(psi), math.sin(psi)
        return {"A": c * cs * cs, "B": c * sn * sn, "C": 2 * c * sn * cs,
                "D": sn - 2 * c * cs * cs * x0 - 2 * c * sn * cs * y0,
                "E": -cs - 2 * c * sn * sn * y0 - 2 * c * sn * cs * x0,
                "F": -sn * x0 + cs * y0 + c * cs * cs * x0 * x0 + c * sn * sn * y0 * y0 + 2 * c * sn * cs * x0 * y0}


def _wheel_travel(s, yaw, track_width):
    return np.concatenate([[0.0], np.cumsum(np.diff(s) + np.abs(np.diff(yaw)) * track_width / 2.0)])


def _build(barrel_id, start, target, heading, turn, table_step, track_width):
    rx, ry = to_robot_frame((start[0], start[1], heading), target)
    par = Parabola.to(rx, ry)                                   # raises SingularPath
    n = max(2, int(math.ceil(par.length / table_step)) + 1)
    s = np.linspace(0.0, par.length, n)
    local = np.array([par.pose_at(float(v)) for v in s])
    xy = to_map_frame((start[0], start[1], heading), local[:, :2])
    yaw = heading + local[:, 2]
    return GlobalPath(barrel_id, tuple(start), tuple(target), heading, turn, par, s, xy, yaw,
                      _wheel_travel(s, yaw, track_width))


def _inside(path: GlobalPath, work_area, margin: float) -> bool:
    pts = path.table_xy[:: max(1, len(path.table_xy) // 200)]
    if not points_in_polygon(np.vstack([pts, path.table_xy[-1:]]), work_area).all():
        return False
    if margin <= 0.0:
        return True
    # the barrel's body (radius margin) stays inside too
    return bool(distance_to_boundary(pts, work_area).min() >= margin)


def plan_global_path(barrel_id: int, start, target, work_area, margin: float = 0.0, singular_ratio: float = 0.05,
                     turn_step_deg: float = 5.0, table_step: float = 0.01,
                     track_width: float = RobotParams.track_width) -> GlobalPath:
    """The thesis's parabola from `start` (x, y, yaw) to `target` (x, y); when it is singular (|X_f'| below
    singular_ratio of the distance) or leaves `work_area` (centre within `margin` of an edge), the smallest
    turn in place (in turn_step_deg steps, up to 180 deg) that gives a valid one."""
    dist = math.hypot(target[0] - start[0], target[1] - start[1])
    if dist < 1e-3:
        return _still(barrel_id, start)
    for k in range(0, int(round(180.0 / turn_step_deg)) + 1):
        for sign in ((0,) if k == 0 else (1, -1)):
            turn = math.radians(sign * k * turn_step_deg)
            heading = start[2] + turn
            rx, _ = to_robot_frame((start[0], start[1], heading), target)
            if abs(rx) < singular_ratio * dist:
                continue
            try:
                path = _build(barrel_id, start, target, heading, turn, table_step, track_width)
            except SingularPath:
                continue
            if 2.0 * abs(path.parabola.c) > 2.0 / track_width:     # tighter than the inner wheel at rest
                continue
            if _inside(path, work_area, margin):
                return path
    raise NoPath(f"barrel {barrel_id}: no parabola from ({start[0]:.2f}, {start[1]:.2f}) to "
                 f"({target[0]:.2f}, {target[1]:.2f}) stays inside the work area, for any turn in place")


def _still(barrel_id: int, start) -> GlobalPath:
    """A barrel already at its target: a zero-length path."""
    par = Parabola(1e-9, 0.0)
    s = np.array([0.0, par.length])
    xy = np.array([start[:2], start[:2]], dtype=float)
    return GlobalPath(barrel_id, tuple(start), tuple(start[:2]), start[2], 0.0, par, s, xy,
                      np.array([start[2], start[2]]), np.zeros(2))
