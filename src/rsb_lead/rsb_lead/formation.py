"""Lane-closure formation: MUTCD merging-taper targets for the barrels and their bottleneck assignment (thesis 6.3)."""
from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import pdist, squareform

from rsb_common.geometry import inside_or_near
from rsb_common.scenario import LANE_SIDES, LaneClosure, Scenario

__all__ = [
    "FOOT",
    "HIGH_SPEED_FROM_MPH",
    "bottleneck_assignment",
    "closure_parts",
    "device_spacing_m",
    "merging_taper",
    "scale_to_fit",
    "taper_for_scenario",
    "taper_length_m",
    "taper_positions",
]

FOOT = 0.3048  # m, exactly
# MUTCD 2009 Table 6C-4 gives L = W*S^2/60 for "40 mph or less" and L = W*S for "45 mph or more". Posted
# speeds are multiples of 5 mph, so the gap only matters for an odd input: below 45 mph we keep the low-speed
# formula, where the table changes formula (at 42 mph: 29.4 W, not 42 W).
HIGH_SPEED_FROM_MPH = 45.0

# Geometry (map frame, REP-103: x along the road, y to the left). Traffic travels in +x in the closed lane,
# so the taper always begins upstream at (start_x, edge_y) and ends downstream at start_x + L, where it
# reaches the far line of the lane, y = edge_y + lane_width (side right) or edge_y - lane_width (side left).
# 'scale' shrinks the lengths along the road (taper length and device spacing) but not the lane width: the
# formation still closes the real lane, as the thesis's shrunken field taper did (6.3). Because both lengths
# scale together, the number of devices in the taper is that of the full-size taper.
#
# Devices: MUTCD 2009 6F.63 caps the spacing in a taper at about S ft. The taper is divided into
# ceil(L / spacing) equal intervals, so the spacing is at most the MUTCD spacing and both ends of the taper
# get a device: taper_positions() = ceil(L / spacing) + 1. With more barrels, the rest continue downstream
# along the far lane line (tangent) at the full spacing (MUTCD allows 2 S there; we use S). With fewer
# barrels, they are spread evenly over the whole taper, so it stays closed end to end (wider gaps rather than
# an open end). A single barrel marks where the taper begins.

TANGENT_SPACING_FACTOR = 2.0  # MUTCD 6K.01: devices on a tangent at most 2 S ft apart (S in a taper)
DOWNSTREAM_SPACING_M = 20 * FOOT  # m: about 20 ft between the devices of a downstream taper (MUTCD 6C.08)
_ROUND_SLACK = 1e-9  # relative slack in ceil(L / spacing), so an exact multiple does not get an extra interval
_BOUNDARY_SLACK = 1e-9  # m: a target this close to the work area's boundary counts as on it (rounding)

Point = tuple[float, float]


# --------------------------------------------------------------------------- MUTCD


def taper_length_m(lane_width_m: float, speed_mph: float) -> float:
    """Merging taper length L in m (MUTCD 2009 Table 6C-4: W*S^2/60 ft below 45 mph, W*S ft from 45 mph), W the lane width in m."""
    width = _positive(lane_width_m, "lane_width_m")
    speed = _positive(speed_mph, "speed_mph")
    # L and W are both in feet in the table, so L / W (S^2/60 or S, S in mph) is the same in metres; computing
    # it in metres avoids the rounding of a round trip through feet (3.0 m at 25 mph gives exactly 31.25 m).
    ratio = speed if speed >= HIGH_SPEED_FROM_MPH else speed**2 / 60.0
    return width * ratio


def device_spacing_m(speed_mph: float) -> float:
    """Device spacing in a taper in m: about S ft at S mph (MUTCD 2009 6F.63, maximum for taper channelization)."""
    return _positive(speed_mph, "speed_mph") * FOOT


def taper_positions(closure: LaneClosure) -> int:
    """Devices that close the taper end to end at no more than the MUTCD spacing: ceil(L / spacing) + 1 (scale-free)."""
    _check_closure(closure)
    ratio = taper_length_m(closure.lane_width, closure.speed_mph) / device_spacing_m(closure.speed_mph)
    return max(1, math.ceil(ratio * (1 - _ROUND_SLACK))) + 1


# --------------------------------------------------------------------------- formation


def merging_taper(
    closure: LaneClosure,
    n_barrels: int,
    work_area: Sequence[Sequence[float]] | None = None,
    min_separation_m: float = 0.0,
    uniform: bool = False,
) -> list[Point]:
    """Targets (x m, y m) in the map frame, upstream first, for n_barrels forming the MUTCD merging taper of closure (thesis 6.3).

    uniform: the tangent continues at the taper's own interval (at most S ft), so that the whole formation is one
    lattice along the road: a moving work zone advances it one interval at a time (rsb_lead.moving_zone)."""
    n = _barrel_count(n_barrels)
    min_separation_m = _non_negative(min_separation_m, "min_separation_m")
    scale = _scale(closure)
    offsets, fractions = _layout(closure, n, uniform)
    points = _place(closure, scale, offsets, fractions)
    if work_area is not None:
        _check_inside(closure, scale, points, work_area)
    if min_separation_m > 0 and n > 1:
        _check_separation(closure, scale, offsets, fractions, points, min_separation_m)
    return points


def taper_for_scenario(scenario: Scenario, n_barrels: int | None = None) -> list[Point]:
    """The scenario's lane-closure targets for its barrels (or n_barrels), inside world.work_area, robot.safety_distance apart."""
    if scenario.lane_closure is None:
        raise ValueError(f"{scenario.source}: goal has no lane_closure (it lists explicit targets)")
    return merging_taper(
        scenario.lane_closure,
        len(scenario.barrels) if n_barrels is None else n_barrels,
        work_area=scenario.world.work_area,
        min_separation_m=scenario.robot.safety_distance,
        uniform=scenario.moving_zone is not None,
    )


def scale_to_fit(closure: LaneClosure, max_length_m: float, n_barrels: int | None = None) -> LaneClosure:
    """A copy whose scale shrinks the taper (with n_barrels: the whole formation) to at most max_length_m along the road, as the thesis shrank its field taper (6.3); never enlarges."""
    max_length_m = _positive(max_length_m, "max_length_m")
    scale = _scale(closure)
    if n_barrels is None:
        full = taper_length_m(closure.lane_width, closure.speed_mph)
    else:
        offsets, _ = _layout(closure, _barrel_count(n_barrels))
        full = float(np.ptp(offsets))
    if full * scale <= max_length_m:
        return closure
    fitted = max_length_m / full
    while fitted * full > max_length_m:  # at most a step or two of rounding
        fitted = float(np.nextafter(fitted, 0.0))
    return dataclasses.replace(closure, scale=fitted)


def closure_parts(closure: LaneClosure, n: int | None = None) -> dict:
    """Devices per part of a closure with a layout (MUTCD 6K.01, 11th ed.; 2009: 6F.63, 6C.08): {'shoulder taper',
    'merging taper', 'tangent', 'downstream taper'}. Tapers at most S ft apart, the buffer and tangent at most 2 S ft;
    a tangent without a length takes the barrels the other parts leave (n)."""
    layout = closure.layout
    spacing = device_spacing_m(closure.speed_mph)
    parts = {"shoulder taper": 0, "merging taper": taper_positions(closure), "tangent": 0, "downstream taper": 0}
    if layout is None:
        return parts
    if layout.shoulder_width is not None:        # its last device is the merging taper's first
        parts["shoulder taper"] = _intervals(taper_length_m(layout.shoulder_width, closure.speed_mph) / 3.0, spacing)
    if layout.downstream_taper is not None:      # its first device is the tangent's last
        parts["downstream taper"] = _intervals(layout.downstream_taper, DOWNSTREAM_SPACING_M)
    if layout.tangent is not None:
        parts["tangent"] = _intervals(layout.buffer + layout.tangent, TANGENT_SPACING_FACTOR * spacing)
    elif n is not None:
        parts["tangent"] = n - sum(parts.values())
    return parts


def _intervals(length: float, spacing: float) -> int:
    return max(1, math.ceil(length / spacing * (1 - _ROUND_SLACK)))


def _full_layout(closure: LaneClosure, n: int) -> tuple[np.ndarray, np.ndarray]:
    """_layout of a closure with a layout: the shoulder taper from the outer shoulder edge to the edge line, the
    merging taper, the buffer and tangent along the far line, the downstream taper back to the edge line."""
    layout = closure.layout
    parts = closure_parts(closure, n)
    total = sum(parts.values())
    if total != n or parts["tangent"] < 1:
        fixed = {k: v for k, v in parts.items() if k != "tangent" or layout.tangent is not None}
        needed = sum(fixed.values()) + (0 if layout.tangent is not None else 1)
        what = ", ".join(f"{k} {v}" for k, v in fixed.items() if v)
        rule = "exactly" if layout.tangent is not None else "at least (1 on the tangent)"
        raise ValueError(f"lane closure layout: it takes {rule} {needed} devices ({what}), the scenario has {n} "
                         f"barrels; fix: as many barrels, or another layout (a tangent without a length takes the rest)")
    length = taper_length_m(closure.lane_width, closure.speed_mph)
    spacing = device_spacing_m(closure.speed_mph)
    offsets, fractions = [], []
    if parts["shoulder taper"]:
        k = parts["shoulder taper"]
        ls = taper_length_m(layout.shoulder_width, closure.speed_mph) / 3.0
        i = np.arange(k)
        offsets.append(-ls + ls * i / k)
        fractions.append(-(layout.shoulder_width / closure.lane_width) * (1 - i / k))
    k = parts["merging taper"] - 1
    offsets.append(length * np.arange(k + 1) / k)
    fractions.append(np.arange(k + 1) / k)
    k = parts["tangent"]
    step = (layout.buffer + layout.tangent) / k if layout.tangent is not None else TANGENT_SPACING_FACTOR * spacing
    offsets.append(length + step * np.arange(1, k + 1))
    fractions.append(np.ones(k))
    if parts["downstream taper"]:
        k = parts["downstream taper"]
        i = np.arange(1, k + 1)
        offsets.append(offsets[-1][-1] + layout.downstream_taper * i / k)
        fractions.append(1 - i / k)
    return np.concatenate(offsets), np.concatenate(fractions)


def _layout(closure: LaneClosure, n: int, uniform: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Full-size offsets along the road from start_x (m) and fractions across the lane (0 at edge_y, 1 at the far line);
    uniform: the tangent at the taper's interval."""
    if closure.layout is not None:
        if uniform:
            raise ValueError("lane closure layout: a uniform lattice (a moving work zone) takes a merging taper and "
                             "its tangent only, not a layout (shoulder taper, buffer, downstream taper)")
        return _full_layout(closure, n)
    length = taper_length_m(closure.lane_width, closure.speed_mph)
    spacing = device_spacing_m(closure.speed_mph)
    in_taper = taper_positions(closure)
    if n == 1:
        return np.zeros(1), np.zeros(1)
    k = min(n, in_taper) - 1  # intervals over the taper
    if uniform:
        spacing = length / k
    fractions = np.concatenate([np.arange(k + 1) / k, np.ones(n - k - 1)])
    offsets = np.concatenate([length * np.arange(k + 1) / k, length + spacing * np.arange(1, n - k)])
    return offsets, fractions


def _place(closure: LaneClosure, scale: float, offsets: np.ndarray, fractions: np.ndarray) -> list[Point]:
    far_y = _far_y(closure)
    xs = closure.start_x + scale * offsets
    ys = np.where(fractions >= 1.0, far_y, closure.edge_y + (far_y - closure.edge_y) * fractions)
    return [(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]


def _far_y(closure: LaneClosure) -> float:
    """Map y of the closed lane's far line, where the taper ends."""
    return closure.edge_y + closure.lane_width if closure.side == "right" else closure.edge_y - closure.lane_width


def _check_inside(closure: LaneClosure, scale: float, points: list[Point], work_area: Sequence[Sequence[float]]) -> None:
    area = [(float(x), float(y)) for x, y in work_area]
    outside = [int(i) for i in np.flatnonzero(~inside_or_near(points, area, _BOUNDARY_SLACK))] if points else []
    if not outside:
        return
    named = ", ".join(f"{i} {_show_point(points[i])}" for i in outside[:4])
    more = f" and {len(outside) - 4} more" if len(outside) > 4 else ""
    xs, ys = zip(*points, strict=True)
    ax, ay = zip(*area, strict=True)
    length = scale * taper_length_m(closure.lane_width, closure.speed_mph)
    raise ValueError(
        f"lane closure: work area: target{'s' if len(outside) > 1 else ''} {named}{more} of {len(points)} "
        f"lie{'' if len(outside) > 1 else 's'} outside the work area (x {min(ax):g}..{max(ax):g}, "
        f"y {min(ay):g}..{max(ay):g}); the formation spans x {min(xs):.3f}..{max(xs):.3f}, "
        f"y {min(ys):.3f}..{max(ys):.3f} (taper {length:.3f} m at scale {scale:g}, start_x {closure.start_x:g}, "
        f"edge_y {closure.edge_y:g}); fix: a smaller scale (scale_to_fit), another start_x or edge_y, fewer barrels "
        f"or a larger work area"
    )


def _check_separation(
    closure: LaneClosure,
    scale: float,
    offsets: np.ndarray,
    fractions: np.ndarray,
    points: list[Point],
    min_sep: float,
) -> None:
    distance = squareform(pdist(np.asarray(points)))
    np.fill_diagonal(distance, np.inf)
    i, j = np.unravel_index(np.argmin(distance), distance.shape)
    i, j = sorted((int(i), int(j)))
    closest = float(distance[i, j])
    if closest >= min_sep:
        return
    # distance^2 = (scale * d_offset)^2 + d_y^2 grows with the scale (d_y does not scale): the smallest scale
    # that separates every pair is the largest of the per-pair requirements.
    d_offset = pdist(offsets[:, None])
    d_y = pdist((fractions * closure.lane_width)[:, None])
    need = np.sqrt(np.maximum(min_sep**2 - d_y**2, 0.0)) / d_offset
    needed_scale = math.ceil(float(need.max()) * 1000) / 1000
    if needed_scale <= 1.0:
        fix = f"a larger scale (scale >= {needed_scale:g}), fewer barrels or a smaller minimum separation"
    else:
        fix = (
            f"even scale 1 is not enough (it needs {needed_scale:g}); use fewer barrels "
            f"(the taper has {taper_positions(closure)} positions) or a smaller minimum separation"
        )
    raise ValueError(
        f"lane closure: minimum separation: targets {i} {_show_point(points[i])} and {j} {_show_point(points[j])} "
        f"are {closest:.3f} m apart, closer than {min_sep:.3f} m (device spacing "
        f"{scale * device_spacing_m(closure.speed_mph):.3f} m at scale {scale:g}); fix: {fix}"
    )


def _show_point(p: Point) -> str:
    return f"({p[0]:.3f}, {p[1]:.3f})"


# --------------------------------------------------------------------------- assignment


def bottleneck_assignment(cost: Sequence[Sequence[float]] | np.ndarray, tie_cost=None) -> np.ndarray:
    """Barrel index per target minimising the latest completion time, ties by the least total of tie_cost (default cost) (cost: barrels x targets, s, inf = impossible; thesis 6.3)."""
    c = np.array(cost, dtype=float)
    if c.ndim != 2:
        raise ValueError(f"cost must be a matrix of barrels x targets, got shape {c.shape}")
    n_barrels, n_targets = c.shape
    if n_targets > n_barrels:
        raise ValueError(f"{n_targets} targets but {n_barrels} barrels: every target needs a barrel of its own")
    bad = np.argwhere(np.isnan(c) | (c == -np.inf))
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"cost[{i}, {j}] is {c[i, j]}: costs must be finite or +inf (impossible)")
    if n_targets == 0:
        return np.empty(0, dtype=np.intp)
    unreachable = np.flatnonzero(~np.isfinite(c).any(axis=0))
    if unreachable.size:
        raise ValueError(f"no finite assignment: no barrel can reach target(s) {', '.join(map(str, unreachable))}")
    levels = np.unique(c[np.isfinite(c)])  # sorted distinct finite costs: the candidate bottlenecks
    if not _perfect_within(c, levels[-1]):
        raise ValueError(
            f"no finite assignment: the {n_targets} targets cannot each get a different barrel of the {n_barrels} "
            "with a finite cost (too few barrels can reach some of them)"
        )
    lo, hi = 0, len(levels) - 1  # invariant: levels[hi] is feasible
    while lo < hi:
        mid = (lo + hi) // 2
        if _perfect_within(c, levels[mid]):
            hi = mid
        else:
            lo = mid + 1
    tie = c if tie_cost is None else np.array(tie_cost, dtype=float)
    if tie.shape != c.shape:
        raise ValueError(f"tie_cost has shape {tie.shape}, cost {c.shape}")
    allowed = np.where(c <= levels[hi], tie, np.inf)
    targets, barrels = linear_sum_assignment(allowed.T)
    assignment = np.empty(n_targets, dtype=np.intp)
    assignment[targets] = barrels
    return assignment


def _perfect_within(c: np.ndarray, threshold: float) -> bool:
    """Whether every target can get its own barrel using only costs <= threshold (a 0/1 assignment problem)."""
    forbidden = (c > threshold).T.astype(float)  # NaN-free, inf > threshold
    if (forbidden.min(axis=1) > 0).any():
        return False
    targets, barrels = linear_sum_assignment(forbidden)
    return not forbidden[targets, barrels].any()


# --------------------------------------------------------------------------- argument checks


def _number(value: object, name: str) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _positive(value: object, name: str) -> float:
    x = _number(value, name)
    if x <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def _non_negative(value: object, name: str) -> float:
    x = _number(value, name)
    if x < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return x


def _barrel_count(n: object) -> int:
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n_barrels must be an integer >= 1, got {n!r}")
    return int(n)


def _scale(closure: LaneClosure) -> float:
    _check_closure(closure)
    return 1.0 if closure.scale is None else float(closure.scale)


def _check_closure(closure: LaneClosure) -> None:
    """The loader's rules, for closures built in code; a merging taper also needs a lane to merge into."""
    if closure.side not in LANE_SIDES:
        raise ValueError(f"lane_closure.side must be one of {', '.join(map(repr, LANE_SIDES))}, got {closure.side!r}")
    _positive(closure.lane_width, "lane_closure.lane_width")
    _positive(closure.speed_mph, "lane_closure.speed_mph")
    _number(closure.start_x, "lane_closure.start_x")
    _number(closure.edge_y, "lane_closure.edge_y")
    if closure.scale is not None and not (_positive(closure.scale, "lane_closure.scale") <= 1.0):
        raise ValueError(f"lane_closure.scale must be <= 1, got {closure.scale!r}")
    if not isinstance(closure.lanes, numbers.Integral) or isinstance(closure.lanes, bool) or closure.lanes < 2:
        raise ValueError(
            f"lane_closure.lanes = {closure.lanes!r}: a merging taper needs at least 2 lanes (one left open to merge into)"
        )
