"""Tests of rsb_lead.stations: exact coverage intervals, the greedy stations against brute force, uncoverable barrels, a full-size taper."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rsb_common.scenario import LaneClosure
from rsb_lead.formation import device_spacing_m, merging_taper, taper_length_m
from rsb_lead.stations import (
    HALF_FOV_RAD,
    USABLE_RANGE_M,
    barrel_intervals,
    covered,
    one_per_barrel,
    plan_stations,
    point_intervals,
)

ACROSS = math.pi / 2          # a right closure: the lead on the right shoulder looks across the road (+y)


def covered_from(sx, sy, yaw, pts, rng=USABLE_RANGE_M, h=HALF_FOV_RAD, tol=1e-9) -> bool:
    return bool(covered((sx, sy, yaw), pts, rng, h, tol).all())


# --------------------------------------------------------------------------- intervals


def test_interval_of_one_point_is_exact():
    # point 18 m across the road, 10 m along; half field of view 30 deg, range 30 m
    h = math.radians(30.0)
    (lo, hi), = point_intervals([(10.0, 18.0)], 0.0, ACROSS, 30.0, h)
    assert lo == pytest.approx(10.0 - 18.0 * math.tan(h), abs=1e-12)
    assert hi == pytest.approx(10.0 + 18.0 * math.tan(h), abs=1e-12)
    # 60 deg: the range binds instead, |sx - px| <= sqrt(30^2 - 18^2) = 24
    (lo, hi), = point_intervals([(10.0, 18.0)], 0.0, ACROSS, 30.0, math.radians(60.0))
    assert (lo, hi) == pytest.approx((-14.0, 34.0), abs=1e-12)
    for sx, inside in ((lo + 1e-6, True), (hi - 1e-6, True), (lo - 1e-6, False), (hi + 1e-6, False)):
        assert covered_from(sx, 0.0, ACROSS, [(10.0, 18.0)], 30.0, math.radians(60.0), tol=0.0) is inside


def test_interval_of_a_turned_laser_is_asymmetric():
    # the axis turned 20 deg toward +x: bearings 25..115 deg, and sx = px - dy cot(bearing)
    yaw, h = math.radians(70.0), math.radians(45.0)
    (lo, hi), = point_intervals([(0.0, 5.0)], 0.0, yaw, 30.0, h)
    assert lo == pytest.approx(-5.0 / math.tan(math.radians(25.0)))
    assert hi == pytest.approx(-5.0 / math.tan(math.radians(115.0)))


def test_points_nobody_sees_have_no_interval():
    iv = point_intervals([(0.0, -1.0), (0.0, 31.0), (0.0, 0.0)], 0.0, ACROSS)
    assert np.isnan(iv).all()   # behind the laser, beyond the range, on the laser's line outside the view


def test_points_on_the_laser_line():
    # looking along +x: the point on the line is seen from behind it, up to the range
    (lo, hi), = point_intervals([(5.0, 0.0)], 0.0, 0.0, 30.0, math.radians(80.0))
    assert (lo, hi) == pytest.approx((-25.0, 5.0))


@pytest.mark.parametrize("seed", range(20))
def test_intervals_agree_with_the_coverage_definition(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-40, -35], [40, 35], size=(60, 2))
    sy, yaw = rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)
    reach, h = rng.uniform(5, 40), rng.uniform(0.05, math.pi / 2)
    iv = point_intervals(pts, sy, yaw, reach, h)
    for sx in rng.uniform(-90, 90, size=80):
        got = covered((sx, sy, yaw), pts, reach, h, tol=0.0)
        lo, hi = iv[:, 0], iv[:, 1]
        inside = (lo <= sx) & (sx <= hi)
        near = (np.abs(sx - lo) < 1e-7) | (np.abs(sx - hi) < 1e-7)
        assert np.array_equal(got[~near], inside[~near])


def test_a_barrel_interval_is_the_intersection_of_its_points():
    pts = [np.array([(0.0, 4.0), (10.0, 8.0)]), np.array([(30.0, 2.0)]), np.array([(50.0, 3.0), (50.0, 20.0),
                                                                                  (60.0, 5.0)])]
    got = barrel_intervals(pts, -2.0, ACROSS)
    for b, p in enumerate(pts):
        each = point_intervals(p, -2.0, ACROSS)
        assert got[b] == pytest.approx([each[:, 0].max(), each[:, 1].min()])
    same = barrel_intervals(np.array([[(0.0, 4.0), (10.0, 8.0)], [(30.0, 2.0), (30.0, 2.0)]]), -2.0, ACROSS)
    assert same == pytest.approx(got[:2])


# --------------------------------------------------------------------------- greedy against brute force


def fewest_by_brute_force(masks: list[int], full: int) -> int:
    """The least number of candidate stations whose barrel masks cover every barrel (all subsets, smallest first)."""
    distinct = sorted(set(masks) - {0})
    for k in range(1, len(distinct) + 1):
        if any(_union(c) == full for c in itertools.combinations(distinct, k)):
            return k
    raise AssertionError("no subset of the candidates covers every barrel")


def _union(masks) -> int:
    out = 0
    for m in masks:
        out |= m
    return out


def assert_minimal_by_duality(plan) -> None:
    """Each station's first barrel (smallest right end) has an interval disjoint from the others': S pairwise
    disjoint intervals need S stations, so S is the fewest."""
    lead = [int(g[np.argmin(plan.intervals[g, 1])]) for g in plan.barrels]
    iv = plan.intervals[lead]
    assert np.all(iv[1:, 0] > iv[:-1, 1])


def random_instance(rng):
    n = int(rng.integers(3, 8))
    targets = np.column_stack([rng.uniform(0, 150, n), rng.uniform(-3.6, 3.6, n)])
    starts = np.column_stack([targets[:, 0] + rng.uniform(-15, 15, n), rng.uniform(-4.5, -3.0, n)])
    via = 0.5 * (starts + targets) + rng.normal(0, 1.0, (n, 2))
    via[:, 1] = np.maximum(via[:, 1], -4.5)                 # on the road side of the laser
    pts = [np.vstack([s, v, t]) if rng.random() < 0.5 else np.vstack([s, t])
           for s, v, t in zip(starts, via, targets, strict=True)]
    return pts


def test_greedy_is_minimal_and_covers_every_barrel():
    rng = np.random.default_rng(13)
    sy, x_min, x_max = -6.0, -20.0, 170.0
    planned = 0
    for _ in range(200):
        pts = random_instance(rng)
        plan = plan_stations(pts, sy, ACROSS, x_min, x_max)
        right = plan_stations(pts, sy, ACROSS, x_min, x_max, centre=False)
        assert np.array_equal(plan.assignment, right.assignment)
        assert len(plan.xs) == len(right.xs)
        assert np.all(np.diff(plan.xs) > 0) and np.all((plan.xs >= x_min) & (plan.xs <= x_max))
        for b, p in enumerate(pts):
            assert covered_from(plan.xs[plan.assignment[b]], sy, ACROSS, p)
            assert covered_from(right.xs[right.assignment[b]], sy, ACROSS, p, tol=1e-7)
            assert b in plan.barrels[plan.assignment[b]]
        # candidates: a fine grid and the intervals' right ends (an optimal set can use right ends only);
        # each candidate's coverage straight from the definition, not from the intervals
        ends = barrel_intervals(pts, sy, ACROSS)[:, 1]
        candidates = np.concatenate([np.arange(x_min, x_max + 1e-9, 2.0), np.minimum(ends, x_max) - 1e-9])
        masks = [sum(1 << b for b, p in enumerate(pts) if covered_from(x, sy, ACROSS, p, tol=1e-7))
                 for x in candidates]
        assert len(plan.xs) == fewest_by_brute_force(masks, (1 << len(pts)) - 1)
        assert_minimal_by_duality(plan)
        planned += len(plan.xs) > 1
    assert planned > 100            # most instances need more than one station


def test_dwell_and_retrieval_orders():
    pts = np.array([[(x, -3.0), (x, 2.0)] for x in (0.0, 60.0, 120.0)])
    plan = plan_stations(pts, -6.0, ACROSS, -50.0, 200.0)
    assert len(plan.xs) == 3
    assert plan.dwell_order(1).tolist() == [0, 1, 2]
    assert plan.dwell_order(-1).tolist() == [2, 1, 0]
    assert plan.retrieval_order(1).tolist() == [2, 1, 0]
    assert plan.retrieval_order(-1).tolist() == [0, 1, 2]
    assert plan.poses[:, 1:] == pytest.approx(np.tile([-6.0, ACROSS], (3, 1)))
    with pytest.raises(ValueError, match="direction must be"):
        plan.dwell_order(0)


def test_no_barrels_no_stations():
    plan = plan_stations([], -6.0, ACROSS, 0.0, 10.0)
    assert plan.xs.shape == (0,) and plan.assignment.shape == (0,) and plan.barrels == ()


# --------------------------------------------------------------------------- errors


def test_a_barrel_no_single_station_covers_is_named():
    pts = np.array([[(0.0, 0.0), (5.0, 1.0)], [(40.0, 0.0), (42.0, 2.0)], [(60.0, 0.0), (130.0, 0.0)]])
    with pytest.raises(ValueError, match=r"barrel 2 with points \[\(60\.00, 0\.00\), \(130\.00, 0\.00\)\].*"
                                         r"do not overlap.*handing a barrel over"):
        plan_stations(pts, -6.0, ACROSS, -50.0, 200.0)


def test_a_point_no_station_sees_is_named():
    with pytest.raises(ValueError, match=r"barrel 0 .*no station sees point\(s\) \(3\.00, -8\.00\)"):
        plan_stations([[(0.0, 1.0), (3.0, -8.0)]], -6.0, ACROSS, -50.0, 200.0)    # behind the laser
    with pytest.raises(ValueError, match=r"barrel 1 .*no station sees point\(s\) \(0\.00, 26\.00\)"):
        plan_stations([[(0.0, 1.0)], [(0.0, 26.0)]], -6.0, ACROSS, -50.0, 200.0, usable_range_m=30.0)


def test_a_barrel_outside_the_stretch_is_named():
    with pytest.raises(ValueError, match=r"barrel 0 .*outside x_min\.\.x_max = \[100, 200\]"):
        plan_stations([[(0.0, 1.0)]], -6.0, ACROSS, 100.0, 200.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(x_min=5.0, x_max=1.0), "x_min must be <= x_max"),
    (dict(usable_range_m=0.0), "usable_range_m must be > 0"),
    (dict(half_fov=2.0), r"half_fov must be in \(0, pi/2\]"),
    (dict(shoulder_y=math.nan), "shoulder_y must be a finite number"),
    (dict(barrel_points=[[(0.0, 1.0, 2.0)]]), r"barrel_points\[0\] must have shape \(k, 2\)"),
    (dict(barrel_points=[np.zeros((0, 2))]), r"barrel_points\[0\] is empty"),
    (dict(barrel_points=[[(0.0, math.inf)]]), r"barrel_points\[0\] must be finite"),
])
def test_bad_input_is_named(kwargs, match):
    args = dict(barrel_points=[[(0.0, 1.0)]], shoulder_y=-6.0, yaw=ACROSS, x_min=-50.0, x_max=50.0) | kwargs
    with pytest.raises(ValueError, match=match):
        plan_stations(**args)


# --------------------------------------------------------------------------- a full-size closure


def test_full_size_45_mph_right_lane_taper():
    closure = LaneClosure(side="right", lane_width=3.6, speed_mph=45, start_x=0.0, edge_y=-3.6)
    targets = np.asarray(merging_taper(closure, 20))            # 13 on the 162 m taper, 7 on the tangent
    assert taper_length_m(3.6, 45) == pytest.approx(162.0)
    assert targets[:, 0].max() == pytest.approx(162.0 + 7 * device_spacing_m(45))
    # the barrels wait on the shoulder opposite their targets; the lead's laser is 2.4 m farther out
    starts = np.column_stack([targets[:, 0], np.full(20, -4.8)])
    sy = -7.2
    plan = plan_stations(np.stack([starts, targets], axis=1), sy, ACROSS, -30.0, 300.0)
    iv = barrel_intervals(np.stack([starts, targets], axis=1), sy, ACROSS)
    width = iv[:, 1] - iv[:, 0]
    span = targets[:, 0].max() - targets[:, 0].min()
    # windows of about 55 m (the starts, 2.4 m off the laser's line, bind the field of view) on 258 m of barrels
    assert width.min() > 50.0
    assert len(plan.xs) <= math.ceil(span / width.min()) + 1
    assert_minimal_by_duality(plan)
    assert len(plan.xs) == 4
    for b in range(20):
        assert covered_from(plan.xs[plan.assignment[b]], sy, ACROSS, np.vstack([starts[b], targets[b]]))
    # deploying the targets alone (barrels brought by the lead) never takes more stations
    alone = plan_stations(targets[:, None, :], sy, ACROSS, -30.0, 300.0)
    assert len(alone.xs) <= len(plan.xs)


def test_a_per_barrel_lower_bound_moves_or_splits_the_stations():
    """barrel_x_min (the lead must have passed a barrel's drop spot): a barrel's station lies at or beyond its bound;
    a bound beyond every station that sees the barrel is refused, naming it."""
    pts = np.array([[[0.0, 2.0], [0.0, 4.0]], [[3.0, 2.0], [3.0, 4.0]]])       # two barrels 3 m apart
    both = plan_stations(pts, 0.0, math.pi / 2, -50.0, 50.0, usable_range_m=10.0)
    assert len(both.xs) == 1
    bounded = plan_stations(pts, 0.0, math.pi / 2, -50.0, 50.0, usable_range_m=10.0, barrel_x_min=[1.0, 3.0])
    for b, bound in enumerate((1.0, 3.0)):
        assert bounded.xs[bounded.assignment[b]] >= bound
        assert covered(bounded.poses[bounded.assignment[b]], pts[b], 10.0).all()
    far = plan_stations(pts, 0.0, math.pi / 2, -50.0, 50.0, usable_range_m=10.0, barrel_x_min=[-50.0, 11.0])
    assert len(far.xs) == 2 and far.xs[far.assignment[1]] >= 11.0
    with pytest.raises(ValueError, match="barrel 1: no station at x >= 40.00"):
        plan_stations(pts, 0.0, math.pi / 2, -50.0, 50.0, usable_range_m=10.0, barrel_x_min=[0.0, 40.0])
    with pytest.raises(ValueError, match="barrel_x_min must be 2 finite numbers"):
        plan_stations(pts, 0.0, math.pi / 2, -50.0, 50.0, barrel_x_min=[0.0])


def test_one_per_barrel_gives_each_barrel_its_own_station_inside_its_interval():
    """A lead that drives through (station_plan mode "drive"): each barrel is its own step, at the x of its interval
    nearest the middle of its points, the steps ordered by where their intervals begin."""
    pts = np.array([[[x, -2.0], [x, -6.0]] for x in (0.0, 14.0, 27.0, 41.0)])
    st = plan_stations(pts, -8.0, ACROSS, -40.0, 80.0)
    mine = one_per_barrel(st, pts[..., 0].mean(axis=1))
    assert len(mine.xs) == 4 and [tuple(b) for b in mine.barrels] == [(0,), (1,), (2,), (3,)]
    assert np.all(np.diff(mine.xs) > 0)
    for b in range(4):
        lo, hi = mine.intervals[b]
        assert lo <= mine.xs[mine.assignment[b]] <= hi
        assert covered_from(mine.xs[mine.assignment[b]], -8.0, ACROSS, pts[b])
    with pytest.raises(ValueError, match="near must be 4 finite numbers"):
        one_per_barrel(st, [0.0, 1.0])
