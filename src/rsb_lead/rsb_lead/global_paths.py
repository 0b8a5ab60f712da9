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
from functools import cached_property

import numpy as np

from rsb_common.geometry import distance_to_boundary, points_in_polygon, to_map_frame, to_robot_frame
from rsb_common.paths import SINGULAR_TOLERANCE, Cubic, Parabola, SingularPath, UnreachableHeading
from rsb_common.scenario import RobotParams

# A target nearer than this is reached by holding: no path that short exists (the parabola and the order-3 curve need
# |Rx_f| of at least SINGULAR_TOLERANCE), and the deployment counts a barrel this close as placed (final_tolerance).
STILL_DISTANCE = SINGULAR_TOLERANCE
BOW_DEG_RAD = tuple(math.radians(d) for d in (30.0, -30.0, 60.0, -60.0))   # headings off the straight line
ORDER3_FINAL_RAD = tuple(math.radians(d) for d in (0.0, 30.0, -30.0))   # its final heading off the way's bearing
VIA_OFFSETS = (0.2, -0.2, 0.4, -0.4)   # intermediate points beside the straight way's midpoint, x its length ...
VIA_MOST = 3.0                         # ... at most this far (m)
VIA_TURNS_RAD = tuple(math.radians(d) for d in (0.0, 25.0, 50.0))   # headings past the point, away from the target


class NoPath(ValueError):
    """No parabola from this barrel's pose (after any turn in place) stays inside the work area."""


@dataclass(frozen=True)
class GlobalPath:
    """One barrel's path: an optional turn in place at the start, then the parabola to the target (or two tangent
    parabolas through an intermediate point)."""
    barrel_id: int
    start: tuple                 # (x, y, yaw) map frame
    target: tuple                # (x, y)
    heading: float               # yaw after the turn in place (rad, map frame)
    turn: float                  # signed turn in place before the parabola (rad, 0 = none)
    parabola: Parabola | None
    table_s: np.ndarray          # arc-length table (m) ...
    table_xy: np.ndarray         # ... and the map points on it (k, 2), for fast interpolation
    table_yaw: np.ndarray        # robot yaw along the path (rad, unwrapped)
    table_wheel: np.ndarray      # the outer wheel's travel (m) from the start: ds + |dyaw| D/2
    via: tuple | None = None     # (x, y): an intermediate point; the parabola then ends there, and a second one,
                                 # tangent to it, goes on to the target (the tables hold both)
    order3: Cubic | None = None  # the order-3 curve (eq. 4-7) with a chosen final heading instead of the parabola
                                 # (then parabola is None)

    def s_at_wheel(self, w) -> np.ndarray:
        """Arc length at which the outer wheel has travelled w (inverse of table_wheel)."""
        return np.interp(w, self.table_wheel, self.table_s)

    def wheel_at(self, s) -> np.ndarray:
        return np.interp(s, self.table_s, self.table_wheel)

    def move_end(self, s0: float, max_advance: float) -> float:
        """The farthest arc length one period's move from s0 may reach: the time law spreads arc length, not wheel
        travel, over the period, so the outer wheel's peak is the move's length times its steepest wheel travel per
        metre (1 + |curvature| D/2); that product stays within max_advance."""
        s = self.table_s
        if s0 >= self.length - 1e-12:
            return self.length
        k0 = max(0, int(np.searchsorted(s, s0, side="right")) - 1)
        cm = np.maximum.accumulate(self._slope[k0:])
        over = np.flatnonzero((s[k0 + 1:] - s0) * cm > max_advance + 1e-12)
        if not len(over):
            return self.length
        k = over[0]
        return float(max(s[k0 + k] if k > 0 else s0, min(s[k0 + k + 1], s0 + max_advance / cm[k])))

    @cached_property
    def _slope(self) -> np.ndarray:
        """Wheel travel per metre of arc on each table interval, at least 1."""
        return np.maximum(np.diff(self.table_wheel) / np.maximum(np.diff(self.table_s), 1e-12), 1.0)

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

    @property
    def direction(self) -> float:
        """+1 driving forwards, -1 backwards (along the parabola, or the order-3 curve)."""
        return (self.parabola or self.order3).direction

    def coefficients(self) -> dict:
        """eq. 3-9: A X^2 + B Y^2 + C XY + D X + E Y + F = 0 of the parabola in the map frame."""
        if self.parabola is None:
            raise ValueError(f"barrel {self.barrel_id}: an order-3 path has no parabola (eq. 3-9)")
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
    local = par.poses(s)
    xy = to_map_frame((start[0], start[1], heading), local[:, :2])
    yaw = heading + local[:, 2]
    return GlobalPath(barrel_id, tuple(start), tuple(target), heading, turn, par, s, xy, yaw,
                      _wheel_travel(s, yaw, track_width))


def _build_via(barrel_id, start, via, target, heading, turn, table_step, track_width):
    """Two parabolas (eq. 3-1 twice), forward only: from the start along `heading` to `via`, then from `via` along
    the first one's final heading to the target. Raises SingularPath when either does not exist, is driven
    backwards, or is tighter than the inner wheel at rest."""
    first = _build(barrel_id, start, via, heading, turn, table_step, track_width)
    h1 = float(first.table_yaw[-1])
    second = _build(barrel_id, (via[0], via[1], h1), target, h1, 0.0, table_step, track_width)
    for piece in (first, second):
        if piece.parabola.direction < 0 or 2.0 * abs(piece.parabola.c) > 2.0 / track_width:
            raise SingularPath("a piece of the path through the intermediate point is backwards or too tight")
    s = np.concatenate([first.table_s, first.length + second.table_s[1:]])
    xy = np.vstack([first.table_xy, second.table_xy[1:]])
    yaw = np.concatenate([first.table_yaw, second.table_yaw[1:] - second.table_yaw[0] + first.table_yaw[-1]])
    return GlobalPath(barrel_id, tuple(start), tuple(target), heading, turn, first.parabola, s, xy, yaw,
                      _wheel_travel(s, yaw, track_width), via=(float(via[0]), float(via[1])))


def _build_order3(barrel_id, start, target, heading, turn, final_yaw, table_step, track_width):
    """The order-3 curve (eq. 4-7) from the start along `heading` to the target, arriving at `final_yaw` (map frame),
    driven forwards. Raises SingularPath when it does not exist, turns by 90 deg or more, or is tighter than the
    inner wheel at rest anywhere."""
    rx, ry = to_robot_frame((start[0], start[1], heading), target)
    try:
        cub = Cubic.to(rx, ry, final_yaw - heading)
    except UnreachableHeading as exc:
        raise SingularPath(str(exc)) from exc
    if cub.direction < 0:
        raise SingularPath("the order-3 curve would be driven backwards")
    n = max(2, int(math.ceil(cub.length / table_step)) + 1)
    x = np.linspace(0.0, cub.x_f, 4 * n)
    slope = 2.0 * cub.c2 * x + 3.0 * cub.c3 * x * x
    kappa = (2.0 * cub.c2 + 6.0 * cub.c3 * x) / (1.0 + slope**2) ** 1.5
    if np.abs(kappa).max() > 2.0 / track_width:
        raise SingularPath("the order-3 curve is tighter than the inner wheel at rest")
    local = np.column_stack([x, cub.c2 * x * x + cub.c3 * x**3])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(local, axis=0).T))])
    xy = to_map_frame((start[0], start[1], heading), local)
    yaw = heading + np.arctan(slope)
    return GlobalPath(barrel_id, tuple(start), tuple(target), heading, turn, None, s, xy, yaw,
                      _wheel_travel(s, yaw, track_width), order3=cub)


def via_path(barrel_id: int, start, via, target, work_area, margin: float = 0.0, table_step: float = 0.01,
             track_width: float = RobotParams.track_width) -> GlobalPath | None:
    """The path through `via` (_build_via) inside the work area of least wheel travel over the turns in place tried:
    none, or one to face the point or to a heading past it on the far side from the target (the first parabola then
    arrives turned toward the target). None when no such path exists."""
    face = math.atan2(via[1] - start[1], via[0] - start[0])
    toward = math.copysign(1.0, math.remainder(math.atan2(target[1] - via[1], target[0] - via[0]) - face,
                                               2 * math.pi))
    turns = {0.0, *(math.remainder(face - toward * d - start[2], 2 * math.pi) for d in VIA_TURNS_RAD)}
    valid = []
    for turn in turns:
        try:
            path = _build_via(barrel_id, start, via, target, start[2] + turn, turn, table_step, track_width)
        except SingularPath:
            continue
        if _inside(path, work_area, margin):
            valid.append(path)
    return min(valid, key=lambda p: float(p.table_wheel[-1]) + abs(p.turn) * track_width / 2.0) if valid else None


def via_points(start, target, offsets=VIA_OFFSETS, most: float = VIA_MOST) -> list:
    """Intermediate points beside the straight way: its midpoint moved perpendicular to it by `offsets` (signed, to
    the left of travel) times the way's length, at most `most` m."""
    sx, sy, tx, ty = start[0], start[1], target[0], target[1]
    d = math.hypot(tx - sx, ty - sy)
    if d < 1e-6:
        return []
    nx, ny = -(ty - sy) / d, (tx - sx) / d
    return [((sx + tx) / 2.0 + math.copysign(min(abs(o) * d, most), o) * nx,
             (sy + ty) / 2.0 + math.copysign(min(abs(o) * d, most), o) * ny) for o in offsets]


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
    if dist < STILL_DISTANCE:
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


def path_periods(path: GlobalPath, max_advance: float) -> int:
    """Command periods the path takes at best: one for its turn in place, then the longest moves (move_end)."""
    n, s = (1 if path.turn != 0.0 else 0), 0.0
    while s < path.length - 1e-9:
        s = path.move_end(s, max_advance)
        n += 1
    return n


def path_options(barrel_id: int, start, target, work_area, margin: float = 0.0, table_step: float = 0.01,
                 track_width: float = RobotParams.track_width, bows: bool = True, vias: bool = True,
                 order3: bool = True) -> list:
    """The paths a barrel can take to its target with the existing commands (a turn in place, then a parabola):
    the thesis's parabola after the smallest turn that makes it valid (3.3), and a turn onto the straight line to
    the target, facing it or backing along it, parabolas after a turn 30 or 60 deg off that line, bowing out to
    either side, the order-3 curve (eq. 4-7) with a chosen final heading, and two tangent parabolas through a point
    beside the straight way (the thesis's future work: better paths where the parabola is poor).
    Every one stays inside the work area; empty when none does."""
    out = []
    try:
        out.append(plan_global_path(barrel_id, start, target, work_area, margin, table_step=table_step,
                                    track_width=track_width))
    except NoPath:
        pass
    dx, dy = target[0] - start[0], target[1] - start[1]
    if math.hypot(dx, dy) < STILL_DISTANCE:
        return out
    bearing = math.atan2(dy, dx)
    # straight, facing the target or backing along the line; then parabolas that bow out to either side
    # (a turn onto a heading off the line): ways around what stands on the straight one
    for off in (0.0, math.pi, *(BOW_DEG_RAD if bows else ())):
        heading = bearing + off
        turn = math.remainder(heading - start[2], 2 * math.pi)
        if abs(turn) < 1e-9:
            continue                       # without a turn it is the thesis's parabola, the first candidate
        try:
            path = _build(barrel_id, start, target, start[2] + turn, turn, table_step, track_width)
        except SingularPath:
            continue
        if 2.0 * abs(path.parabola.c) > 2.0 / track_width:     # tighter than the inner wheel at rest
            continue
        if _inside(path, work_area, margin):
            out.append(path)
    if order3:
        # the order-3 curve without a turn, arriving along the straight way's bearing or 30 deg off it (the parabola's
        # final heading is fixed by its start; this one's is chosen)
        for off in ORDER3_FINAL_RAD:
            try:
                path = _build_order3(barrel_id, start, target, start[2], 0.0, bearing + off, table_step, track_width)
            except SingularPath:
                continue
            if _inside(path, work_area, margin):
                out.append(path)
    if vias:
        # through an intermediate point beside the straight way: a turn in place to face it (or none), a parabola to
        # it, and one tangent to that on to the target
        for via in via_points(start, target):
            path = via_path(barrel_id, start, via, target, work_area, margin, table_step, track_width)
            if path is not None:
                out.append(path)
    return out


def fastest_path(barrel_id: int, start, target, work_area, max_advance: float, margin: float = 0.0,
                 table_step: float = 0.01, track_width: float = RobotParams.track_width) -> GlobalPath:
    """Of path_options, the one that completes in the fewest periods (then the least wheel travel): chosen by
    completion time, not by rule. NoPath when there is none."""
    opts = path_options(barrel_id, start, target, work_area, margin, table_step, track_width, bows=False, vias=False,
                        order3=False)
    if not opts:
        raise NoPath(f"barrel {barrel_id}: no path from ({start[0]:.2f}, {start[1]:.2f}) to "
                     f"({target[0]:.2f}, {target[1]:.2f}) stays inside the work area (parabola after any turn in "
                     f"place, or turn and straight line)")
    return by_completion(opts, max_advance, track_width)[0]


def periods_alone(barrel_id: int, start, target, work_area, max_advance: float, table_step: float = 0.01,
                  track_width: float = RobotParams.track_width, line_inside: bool | None = None) -> int:
    """path_periods of fastest_path, without building every option: a straight line after a turn in place takes
    1 + ceil(d / max_advance) periods and no path takes fewer than ceil(d / max_advance), so when the straight line
    stays inside the work area only the parabola without a turn can do better (line_inside: whether it does, if the
    caller knows). Raises NoPath as fastest_path."""
    d = math.hypot(target[0] - start[0], target[1] - start[1])
    if d < STILL_DISTANCE:
        return 0
    if line_inside is None:                      # the caller may know it (a convex work area: always)
        line = np.linspace((start[0], start[1]), (target[0], target[1]), max(2, int(math.ceil(d / 0.05)) + 1))
        line_inside = bool(points_in_polygon(line, work_area).all())
    if not line_inside:
        return path_periods(fastest_path(barrel_id, start, target, work_area, max_advance, 0.0, table_step,
                                         track_width), max_advance)
    straight = straight_periods(d, max_advance)
    rx, ry = to_robot_frame(start, target)
    if abs(rx) >= 0.05 * d:                      # plan_global_path's singular ratio
        try:
            par = Parabola.to(rx, ry)
        except SingularPath:
            return straight + 1
        # its moves advance at most max_advance of arc each: longer by a period than the line, it cannot win
        if 2.0 * abs(par.c) > 2.0 / track_width or straight_periods(par.length, max_advance) > straight:
            return straight + 1
        path = _build(barrel_id, start, target, start[2], 0.0, table_step, track_width)
        if _inside(path, work_area, 0.0):
            return min(path_periods(path, max_advance), straight + 1)
    return straight + 1


def straight_periods(d: float, max_advance: float) -> int:
    """path_periods of the moves along a straight line of length d (each advances max_advance)."""
    n, s = 0, 0.0
    while s < d - 1e-9:
        s = min(d, s + max_advance)
        n += 1
    return n


def by_completion(opts: list, max_advance: float, track_width: float = RobotParams.track_width) -> list:
    """Path options sorted by the periods they take alone, then by their wheel travel."""
    return sorted(opts, key=lambda p: (path_periods(p, max_advance),
                                       float(p.table_wheel[-1]) + abs(p.turn) * track_width / 2.0))


def _still(barrel_id: int, start) -> GlobalPath:
    """A barrel already at its target: a zero-length path."""
    par = Parabola(1e-9, 0.0)
    s = np.array([0.0, par.length])
    xy = np.array([start[:2], start[:2]], dtype=float)
    return GlobalPath(barrel_id, tuple(start), tuple(start[:2]), start[2], 0.0, par, s, xy,
                      np.array([start[2], start[2]]), np.zeros(2))
