"""Stations of a lead that stops on the shoulder to deploy a full-size closure: the fewest laser stops by greedy interval stabbing."""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from rsb_common.geometry import to_robot_frame, wrap_angle
from rsb_common.scenario import LeadSpec

__all__ = [
    "FOV_MARGIN_RAD",
    "HALF_FOV_RAD",
    "USABLE_RANGE_M",
    "StationPlan",
    "barrel_intervals",
    "covered",
    "one_per_barrel",
    "plan_stations",
    "point_intervals",
]

# The SICK LMS200 (thesis 2.2) fits a barrel reliably to about 30 m: beyond, fewer than min_beams of its
# 0.5-degree beams fall on a 0.25 m drum (2 asin(0.25 / 30) = 0.95 deg). A scenario's lead.usable_range overrides it.
USABLE_RANGE_M = LeadSpec.usable_range
# The scan covers 180 degrees; a barrel at the scan's edge is half outside it. 5 degrees keeps the whole near
# arc of a 0.25 m drum in the scan from 2.9 m on (asin(0.25 / 2.9) = 4.9 deg).
FOV_MARGIN_RAD = math.radians(5.0)
HALF_FOV_RAD = math.pi / 2.0 - FOV_MARGIN_RAD


@dataclass(frozen=True)
class StationPlan:
    """Stations on the shoulder (ascending x) and the barrels each one deploys (or retrieves)."""

    xs: np.ndarray              # (S,) m, station x along the road, ascending
    shoulder_y: float           # m, map y of the laser at every station
    yaw: float                  # rad, the laser's yaw at every station
    assignment: np.ndarray      # (B,) int, barrel -> index into xs of the station that sees all its points
    barrels: tuple              # S int arrays: the barrels of each station, ascending
    intervals: np.ndarray       # (B, 2) m, [lo, hi] of the station x that sees all of a barrel's points

    @property
    def poses(self) -> np.ndarray:
        """(S, 3) laser poses (x, y, yaw) of the stations in the map frame."""
        n = len(self.xs)
        return np.column_stack([self.xs, np.full(n, self.shoulder_y), np.full(n, self.yaw)])

    def dwell_order(self, direction: int = 1) -> np.ndarray:
        """Station indices in the order a lead driving along +x (direction 1) or -x (direction -1) stops at them."""
        order = np.arange(len(self.xs))
        return order if _direction(direction) > 0 else order[::-1]

    def retrieval_order(self, direction: int = 1) -> np.ndarray:
        """Station indices for the retrieval, which runs back the other way: dwell_order(direction) reversed."""
        return self.dwell_order(direction)[::-1]


def covered(station, points, usable_range_m: float = USABLE_RANGE_M, half_fov: float = HALF_FOV_RAD,
            tol: float = 1e-9) -> np.ndarray:
    """(k,) bool: points (k, 2) within usable_range_m of the laser at station (x, y, yaw) and half_fov of its axis.

    The definition the intervals implement; a point at the laser itself is not covered. tol (m on the
    range, rad on the bearing) absorbs the rounding at the boundary.
    """
    rel = to_robot_frame(tuple(float(v) for v in station), np.asarray(points, dtype=float).reshape(-1, 2))
    r = np.hypot(rel[:, 0], rel[:, 1])
    bearing = np.arctan2(rel[:, 1], rel[:, 0])
    return (r > 0) & (r <= usable_range_m + tol) & (np.abs(bearing) <= half_fov + tol)


def point_intervals(points, shoulder_y: float, yaw: float, usable_range_m: float = USABLE_RANGE_M,
                    half_fov: float = HALF_FOV_RAD) -> np.ndarray:
    """(k, 2) [lo, hi] of the station x on the line y = shoulder_y that covers each point (k, 2); NaN where none does.

    Range: |sx - px| <= sqrt(R^2 - dy^2), dy = py - shoulder_y. Field of view: the bearing of the point
    from the station sweeps the half circle on the point's side (0..pi for dy > 0, -pi..0 for dy < 0)
    monotonically as sx runs along the road. With phi the bearing measured from that half circle's middle
    (+-pi/2), sx = px + dy tan(phi); the field of view [yaw - h, yaw + h] (h <= pi/2) meets that half
    circle in one arc, so its two ends give the interval exactly. A point on the laser's line (dy = 0) is
    seen ahead (sx < px) if the axis is within h of +x, behind if within h of -x. The intervals are closed.
    """
    pts = _points(points, "points")
    sy, yaw = _number(shoulder_y, "shoulder_y"), _number(yaw, "yaw")
    rng, h = _range_and_fov(usable_range_m, half_fov)
    px, dy = pts[:, 0], pts[:, 1] - sy
    with np.errstate(invalid="ignore"):
        w = np.sqrt(rng * rng - dy * dy)              # NaN beyond the range
    side = np.where(dy >= 0, 1.0, -1.0)
    c = wrap_angle(yaw - side * math.pi / 2.0)        # the axis, from the middle of the point's half circle
    lo_phi = np.maximum(c - h, -math.pi / 2.0)
    hi_phi = np.minimum(c + h, math.pi / 2.0)
    seen = (lo_phi <= hi_phi) & (lo_phi < math.pi / 2.0) & (hi_phi > -math.pi / 2.0)
    with np.errstate(invalid="ignore", over="ignore"):
        t_lo = np.where(lo_phi <= -math.pi / 2.0, -np.inf, np.tan(lo_phi))
        t_hi = np.where(hi_phi >= math.pi / 2.0, np.inf, np.tan(hi_phi))
        e1, e2 = px + dy * t_lo, px + dy * t_hi
    fov_lo, fov_hi = np.minimum(e1, e2), np.maximum(e1, e2)
    # on the laser's line: ahead (bearing 0) and / or behind (bearing pi)
    ahead = abs(wrap_angle(yaw)) <= h
    behind = abs(wrap_angle(yaw - math.pi)) <= h
    on_line = dy == 0
    fov_lo = np.where(on_line, -np.inf if ahead else px, fov_lo)
    fov_hi = np.where(on_line, np.inf if behind else px, fov_hi)
    seen = np.where(on_line, ahead or behind, seen)
    lo, hi = np.maximum(px - w, fov_lo), np.minimum(px + w, fov_hi)
    ok = seen & np.isfinite(w) & (lo <= hi)
    return np.column_stack([np.where(ok, lo, np.nan), np.where(ok, hi, np.nan)])


def barrel_intervals(barrel_points, shoulder_y: float, yaw: float, usable_range_m: float = USABLE_RANGE_M,
                     half_fov: float = HALF_FOV_RAD) -> np.ndarray:
    """(B, 2) [lo, hi] of the station x that covers all of each barrel's points together; NaN where none does.

    barrel_points: (B, K, 2), or B arrays (k_i, 2) (start, target and any path points of barrel i); a
    (B, 2) array is one point per barrel.
    """
    flat, offsets, _ = _flatten(barrel_points)
    return _joint(point_intervals(flat, shoulder_y, yaw, usable_range_m, half_fov), offsets)


def plan_stations(barrel_points, shoulder_y: float, yaw: float, x_min: float, x_max: float, *,
                  usable_range_m: float = USABLE_RANGE_M, half_fov: float = HALF_FOV_RAD,
                  centre: bool = True, barrel_x_min=None) -> StationPlan:
    """The fewest stations (sx, shoulder_y, yaw), x_min <= sx <= x_max, from which every barrel's points are all covered.

    barrel_points: (B, K, 2), or B arrays (k_i, 2): the map points the laser must see while it commands
    barrel i (its start and target, optionally points of its path); a (B, 2) array is one point per barrel.
    Each barrel gives the interval of station x that covers all its points (barrel_intervals, clipped to
    [x_min, x_max]); the classic greedy stabbing (sort by right end, place a station at the right end of
    the first interval no station stabs yet) places the fewest stations that stab them all, and each
    barrel belongs to the station that first stabs it. With centre, each station then moves to the middle of the common part of its
    barrels' intervals (which holds the greedy point): same count and assignment, the largest margin to
    the tightest barrel.

    barrel_x_min: (B,) optional per-barrel lower bounds on its station's x (for example: the lead
    must have passed the spot where it dropped the barrel); a barrel whose bound leaves no station
    raises ValueError naming it.

    Limitation: a barrel is deployed from one station. A barrel that no single station covers (its start
    and target too far apart along the road, or a point beyond the usable range or outside the field of
    view from anywhere on the shoulder) raises ValueError naming it; handing a barrel over from one
    station to the next is not implemented.
    """
    flat, offsets, counts = _flatten(barrel_points)
    x_lo, x_hi = _number(x_min, "x_min"), _number(x_max, "x_max")
    if x_lo > x_hi:
        raise ValueError(f"x_min must be <= x_max, got x_min={x_min!r}, x_max={x_max!r}")
    sy, yaw = _number(shoulder_y, "shoulder_y"), _number(yaw, "yaw")
    rng, h = _range_and_fov(usable_range_m, half_fov)
    iv = _joint(point_intervals(flat, sy, yaw, rng, h), offsets)
    clipped = np.column_stack([np.maximum(iv[:, 0], x_lo), np.minimum(iv[:, 1], x_hi)])
    for b in np.flatnonzero(np.isnan(iv[:, 0]) | (clipped[:, 0] > clipped[:, 1])):
        pts = flat[offsets[b]:offsets[b] + counts[b]]
        raise ValueError(_uncoverable(int(b), pts, iv[b], sy, yaw, rng, h, x_lo, x_hi))
    if barrel_x_min is not None:
        bound = np.asarray(barrel_x_min, dtype=float).reshape(-1)
        if bound.shape != (len(iv),) or not np.all(np.isfinite(bound)):
            raise ValueError(f"barrel_x_min must be {len(iv)} finite numbers, one per barrel, got {barrel_x_min!r}")
        clipped[:, 0] = np.maximum(clipped[:, 0], bound)
        for b in np.flatnonzero(clipped[:, 0] > clipped[:, 1]):
            raise ValueError(f"barrel {int(b)}: no station at x >= {bound[b]:.2f} m (its bound) covers all its points "
                             f"(they are covered from x {iv[b, 0]:.2f} to {iv[b, 1]:.2f} m)")
    lo, hi = clipped[:, 0], clipped[:, 1]
    assignment = np.zeros(len(lo), dtype=int)
    xs: list[float] = []
    common_lo: list[float] = []
    for b in np.lexsort((lo, hi)):                 # by right end, ties by left end
        if not xs or lo[b] > xs[-1]:
            xs.append(float(hi[b]))
            common_lo.append(float(lo[b]))
        else:
            common_lo[-1] = max(common_lo[-1], float(lo[b]))
        assignment[b] = len(xs) - 1
    station_x = np.asarray(xs, dtype=float)
    if centre and len(xs):
        station_x = 0.5 * (np.asarray(common_lo) + station_x)
    groups = tuple(_frozen(np.flatnonzero(assignment == s)) for s in range(len(xs)))
    return StationPlan(_frozen(station_x), sy, yaw, _frozen(assignment), groups, _frozen(clipped))


# --------------------------------------------------------------------------- helpers


def _joint(iv: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Per barrel (points contiguous from offsets), the intersection of its points' intervals; NaN if empty."""
    if not len(offsets):
        return np.zeros((0, 2))
    bad = np.add.reduceat(np.isnan(iv[:, 0]).astype(int), offsets) > 0
    lo = np.maximum.reduceat(np.where(np.isnan(iv[:, 0]), np.inf, iv[:, 0]), offsets)
    hi = np.minimum.reduceat(np.where(np.isnan(iv[:, 1]), -np.inf, iv[:, 1]), offsets)
    ok = ~bad & (lo <= hi)
    return np.column_stack([np.where(ok, lo, np.nan), np.where(ok, hi, np.nan)])


def _uncoverable(b: int, pts: np.ndarray, interval: np.ndarray, sy: float, yaw: float, rng: float, h: float,
                 x_lo: float, x_hi: float) -> str:
    """Why no station covers barrel b."""
    shown = ", ".join(f"({x:.2f}, {y:.2f})" for x, y in pts)
    head = f"barrel {b} with points [{shown}]: no single station covers all its points"
    where = (f"(laser on y = {sy:g} m at yaw {yaw:g} rad, usable range {rng:g} m, half field of view "
             f"{h:g} rad)")
    one = point_intervals(pts, sy, yaw, rng, h)
    alone = [f"({x:.2f}, {y:.2f})" for (x, y), (lo, _) in zip(pts, one, strict=True) if np.isnan(lo)]
    if alone:
        why = f"no station sees point(s) {', '.join(alone)} at all"
    elif np.isnan(interval[0]):
        parts = ", ".join(f"[{lo:.2f}, {hi:.2f}]" for lo, hi in one)
        why = f"each point is seen from station x in {parts}, and these do not overlap"
    else:
        why = (f"it is seen from station x in [{interval[0]:.2f}, {interval[1]:.2f}], outside "
               f"x_min..x_max = [{x_lo:g}, {x_hi:g}]")
    return f"{head} {where}: {why}; handing a barrel over between stations is not supported"


def _flatten(barrel_points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 2) points of all barrels, each barrel's offset into them and its point count."""
    if isinstance(barrel_points, (np.ndarray, Sequence)):
        arrays = list(barrel_points)
    else:
        raise ValueError(f"barrel_points must be a (B, K, 2) array or a sequence of (k, 2) arrays, "
                         f"got {type(barrel_points).__name__}")
    pts = [_points(p, f"barrel_points[{i}]") for i, p in enumerate(arrays)]
    for i, p in enumerate(pts):
        if not len(p):
            raise ValueError(f"barrel_points[{i}] is empty: a barrel needs at least one point to cover")
    counts = np.asarray([len(p) for p in pts], dtype=int)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int) if len(pts) else np.zeros(0, dtype=int)
    flat = np.concatenate(pts) if pts else np.zeros((0, 2))
    return flat, offsets, counts


def _points(value, name: str) -> np.ndarray:
    """A finite (k, 2) float array, or ValueError naming the input."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (k, 2) numbers, got {value!r}") from None
    if arr.ndim == 1 and arr.shape == (2,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (k, 2), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _number(value: object, name: str) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _range_and_fov(usable_range_m: object, half_fov: object) -> tuple[float, float]:
    rng, h = _number(usable_range_m, "usable_range_m"), _number(half_fov, "half_fov")
    if rng <= 0:
        raise ValueError(f"usable_range_m must be > 0, got {usable_range_m!r}")
    if not 0 < h <= math.pi / 2:
        raise ValueError(f"half_fov must be in (0, pi/2] rad (the LMS200 scans 180 degrees), got {half_fov!r}")
    return rng, h


def _direction(direction: object) -> int:
    if isinstance(direction, bool) or direction not in (1, -1):
        raise ValueError(f"direction must be +1 (driving along +x) or -1 (along -x), got {direction!r}")
    return int(direction)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def one_per_barrel(stations: StationPlan, near) -> StationPlan:
    """The same barrels, each its own station (a lead that drives through and starts each barrel once it sees all of
    its points): at the x of its interval nearest near[b] (m, the middle of its points: the most beams on it),
    the stations ascending by their interval's start."""
    iv = np.asarray(stations.intervals, dtype=float)
    near = np.asarray(near, dtype=float).reshape(-1)
    if near.shape != (len(iv),) or not np.all(np.isfinite(near)):
        raise ValueError(f"near must be {len(iv)} finite numbers, one per barrel, got {near!r}")
    order = np.lexsort((iv[:, 1], iv[:, 0]))
    xs = np.clip(near[order], iv[order, 0], iv[order, 1])
    assignment = np.empty(len(iv), dtype=int)
    assignment[order] = np.arange(len(iv))
    groups = tuple(_frozen(np.array([b])) for b in order)
    return StationPlan(_frozen(xs), stations.shoulder_y, stations.yaw, _frozen(assignment), groups,
                       _frozen(iv.copy()))
