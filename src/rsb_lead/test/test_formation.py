"""Tests of rsb_lead.formation: MUTCD taper lengths and spacing, the taper targets of the scenarios, errors, and the bottleneck assignment."""
from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from rsb_common.geometry import point_in_polygon
from rsb_common.scenario import LaneClosure, load_scenario
from rsb_lead.formation import (
    FOOT,
    bottleneck_assignment,
    device_spacing_m,
    merging_taper,
    scale_to_fit,
    taper_for_scenario,
    taper_length_m,
    taper_positions,
)

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
DEFAULT = load_scenario(SCENARIOS / "default.yaml")
FIELD = load_scenario(SCENARIOS / "lane_closure_field_test.yaml")


def closure(**changes) -> LaneClosure:
    return dataclasses.replace(DEFAULT.lane_closure, **changes)


def far_y(c: LaneClosure) -> float:
    return c.edge_y + c.lane_width if c.side == "right" else c.edge_y - c.lane_width


def assert_on_taper_line(points, c: LaneClosure) -> None:
    """Every point lies on the taper line (start_x, edge_y) -> (start_x + L, far line), or on the far line beyond it."""
    length = (c.scale or 1.0) * taper_length_m(c.lane_width, c.speed_mph)
    for x, y in points:
        t = min(1.0, (x - c.start_x) / length)
        assert t >= 0
        assert y == pytest.approx(c.edge_y + (far_y(c) - c.edge_y) * t, abs=1e-12)


def min_distance(points) -> float:
    return min(math.dist(a, b) for a, b in itertools.combinations(points, 2))


# --------------------------------------------------------------------------- MUTCD


@pytest.mark.parametrize(
    "width_ft, speed_mph, length_ft",
    [
        (12, 25, 125.0),  # 12 * 25^2 / 60
        (12, 40, 320.0),  # 12 * 40^2 / 60: the last speed of the low-speed formula in Table 6C-4
        (12, 45, 540.0),  # 12 * 45
        (12, 55, 660.0),  # 12 * 55
        (10, 30, 150.0),  # 10 * 900 / 60
        (11, 65, 715.0),
        (12, 42, 352.8),  # between 40 and 45: still W S^2 / 60 (12 * 1764 / 60), not W S = 504
        (12, 44.9, 12 * 44.9**2 / 60),
    ],
)
def test_taper_length_matches_mutcd(width_ft, speed_mph, length_ft):
    assert taper_length_m(width_ft * FOOT, speed_mph) / FOOT == pytest.approx(length_ft, rel=1e-12)


def test_taper_length_in_si_of_the_scenarios():
    assert taper_length_m(3.6, 25) == pytest.approx(37.5)  # 3.6 m * 625 / 60: the feet cancel
    assert taper_length_m(3.0, 25) == pytest.approx(31.25)
    assert taper_length_m(3.6, 55) == pytest.approx(3.6 * 55)


@pytest.mark.parametrize("speed_mph, spacing_ft", [(25, 25), (45, 45), (55, 55), (70, 70)])
def test_device_spacing_is_speed_in_feet(speed_mph, spacing_ft):
    assert device_spacing_m(speed_mph) == pytest.approx(spacing_ft * 0.3048)
    assert device_spacing_m(25) == pytest.approx(7.62)


@pytest.mark.parametrize("bad", [0, -1, float("nan"), float("inf"), "25", True, None])
def test_mutcd_functions_reject_bad_numbers(bad):
    with pytest.raises(ValueError, match="speed_mph"):
        taper_length_m(3.6, bad)
    with pytest.raises(ValueError, match="speed_mph"):
        device_spacing_m(bad)
    with pytest.raises(ValueError, match="lane_width_m"):
        taper_length_m(bad, 25)


@pytest.mark.parametrize(
    "width_m, speed, expected",
    [
        (3.6, 25, 6),  # L / spacing = 3.6 / 0.3048 * 25 / 60 = 4.92 -> 5 intervals
        (3.0, 25, 6),  # 4.10 -> 5 intervals
        (12 * FOOT, 25, 6),  # exactly 5 intervals of 25 ft: no sixth from rounding
        (12 * FOOT, 55, 13),  # W S / S = 12 intervals
        (1.0, 5, 2),  # a taper shorter than one spacing still has a device at each end
    ],
)
def test_taper_positions(width_m, speed, expected):
    assert taper_positions(closure(lane_width=width_m, speed_mph=speed)) == expected


# --------------------------------------------------------------------------- the scenarios' tapers


def test_default_scenario_taper():
    c = DEFAULT.lane_closure
    points = taper_for_scenario(DEFAULT)
    # L = 0.1 * 37.5 m = 3.75 m has 6 positions at 0.75 m; 5 barrels spread over the whole taper: 4 x 0.9375 m
    xs = [8.0, 8.9375, 9.875, 10.8125, 11.75]
    ys = [-2.1, -1.2, -0.3, 0.6, 1.5]
    assert np.allclose(points, list(zip(xs, ys, strict=True)), atol=1e-12)
    assert points[0] == (c.start_x, c.edge_y)
    assert points[-1] == (c.start_x + 3.75, 1.5)  # the far line of the right lane, exactly
    assert_on_taper_line(points, c)
    assert all(point_in_polygon(x, y, DEFAULT.world.work_area) for x, y in points)
    assert min_distance(points) >= DEFAULT.robot.safety_distance


def test_field_test_taper():
    c = FIELD.lane_closure
    points = taper_for_scenario(FIELD)
    # L = 0.25 * 31.25 m = 7.8125 m, spacing 0.25 * 7.62 m = 1.905 m: 6 positions, 5 barrels over the whole taper
    assert np.allclose(points, [(6 + 7.8125 * i / 4, -3.0 + 0.75 * i) for i in range(5)], atol=1e-12)
    assert points[0] == (6.0, -3.0) and points[-1] == (13.8125, 0.0)
    assert_on_taper_line(points, c)
    xs, ys = zip(*points, strict=True)
    assert all(np.diff(xs) > 0) and all(np.diff(ys) > 0)  # downstream and across the lane, towards +y
    assert all(point_in_polygon(x, y, FIELD.world.work_area) for x, y in points)
    assert min_distance(points) >= FIELD.robot.safety_distance
    assert max(math.dist(a, b) for a, b in itertools.pairwise(points)) <= device_spacing_m(25) * c.scale * 1.1


def test_exactly_the_taper_positions_use_at_most_the_spacing():
    c = DEFAULT.lane_closure
    points = merging_taper(c, 6, DEFAULT.world.work_area)
    steps = np.diff([x for x, _ in points])
    assert np.allclose(steps, 0.75)  # 3.75 m / 5: not more than the 0.762 m scaled spacing
    assert points[-1] == (11.75, 1.5)


def test_more_barrels_continue_along_the_far_line():
    c = DEFAULT.lane_closure
    points = merging_taper(c, 9, DEFAULT.world.work_area)
    taper, tangent = points[:6], points[6:]
    assert np.allclose([x for x, _ in taper], 8.0 + 0.75 * np.arange(6))
    assert_on_taper_line(points, c)
    assert [y for _, y in tangent] == [1.5, 1.5, 1.5]
    assert np.allclose([x for x, _ in tangent], 11.75 + 0.762 * np.arange(1, 4))
    xs = [x for x, _ in points]
    assert all(np.diff(xs) > 0)


def test_fewer_barrels_spread_over_the_whole_taper():
    c = DEFAULT.lane_closure
    three = merging_taper(c, 3, DEFAULT.world.work_area, 0.8)
    assert np.allclose(three, [(8.0, -2.1), (9.875, -0.3), (11.75, 1.5)])
    two = merging_taper(c, 2)
    assert two == [(8.0, -2.1), (11.75, 1.5)]  # still closed end to end
    assert merging_taper(c, 1) == [(8.0, -2.1)]  # one barrel marks where the taper begins


def test_left_side_taper_runs_towards_minus_y():
    c = closure(side="left", edge_y=5.1, lane_width=3.6)  # the left lane's left edge; it spans 1.5 .. 5.1
    points = merging_taper(c, 5, [(-2, 1.5), (30, 1.5), (30, 5.1), (-2, 5.1)], 0.8)
    assert points[0] == (8.0, 5.1) and points[-1] == pytest.approx((11.75, 1.5), abs=1e-12)
    assert_on_taper_line(points, c)
    assert all(np.diff([y for _, y in points]) < 0)
    more = merging_taper(c, 7)
    assert [y for _, y in more[6:]] == pytest.approx([1.5], abs=1e-12)


def test_right_and_left_mirror_each_other():
    right = merging_taper(closure(edge_y=-1.0), 8)
    left = merging_taper(closure(side="left", edge_y=1.0), 8)
    assert np.allclose(right, [(x, -y) for x, y in left])


def test_full_scale_taper_at_highway_speed():
    c = closure(lane_width=12 * FOOT, speed_mph=55, scale=None, start_x=0.0, edge_y=0.0)
    points = merging_taper(c, 13)
    assert points[-1][0] / FOOT == pytest.approx(660.0)  # 13 devices 55 ft apart over the 660 ft taper
    assert np.allclose(np.diff([x for x, _ in points]) / FOOT, 55.0)


# --------------------------------------------------------------------------- errors


def test_taper_outside_the_work_area():
    c = dataclasses.replace(FIELD.lane_closure, scale=1.0)  # the full 31.25 m taper ends at x = 37.25 > 25
    with pytest.raises(ValueError) as info:
        merging_taper(c, 5, FIELD.world.work_area)
    text = str(info.value)
    assert "work area" in text and "(37.250, 0.000)" in text and "scale_to_fit" in text and "scale 1" in text
    fitted = scale_to_fit(c, 25.0 - c.start_x)
    points = merging_taper(fitted, 5, FIELD.world.work_area, FIELD.robot.safety_distance)
    assert max(x for x, _ in points) <= 25.0


def test_taper_on_the_wrong_side_is_outside():
    c = dataclasses.replace(FIELD.lane_closure, side="left")  # from -3 towards -6: beyond the curb at -5
    with pytest.raises(ValueError, match=r"work area: targets 3 \(11.859, -5.250\), 4 \(13.812, -6.000\) of 5 lie outside"):
        merging_taper(c, 5, FIELD.world.work_area)


def test_targets_too_close():
    c = DEFAULT.lane_closure
    with pytest.raises(ValueError) as info:
        merging_taper(c, 8, DEFAULT.world.work_area, DEFAULT.robot.safety_distance)
    text = str(info.value)
    assert "minimum separation" in text
    assert "targets 5 (11.750, 1.500) and 6 (12.512, 1.500) are 0.762 m apart, closer than 0.800 m" in text
    assert "scale >= 0.105" in text
    # the suggested scale is enough, and not much more than needed
    merging_taper(closure(scale=0.105), 8, DEFAULT.world.work_area, 0.8)
    with pytest.raises(ValueError, match="minimum separation"):
        merging_taper(closure(scale=0.104), 8, DEFAULT.world.work_area, 0.8)


def test_separation_unreachable_even_at_full_scale():
    with pytest.raises(ValueError, match="even scale 1 is not enough.*fewer barrels"):
        merging_taper(closure(scale=1.0), 12, min_separation_m=8.0)  # tangent spacing 7.62 m < 8 m


@pytest.mark.parametrize(
    "kwargs, n, fragment",
    [
        ({"side": "middle"}, 5, "side"),
        ({"lanes": 1}, 5, "at least 2 lanes"),
        ({"scale": 0.0}, 5, "scale must be > 0"),
        ({"scale": 1.5}, 5, "scale must be <= 1"),
        ({"lane_width": -3.6}, 5, "lane_width"),
        ({"edge_y": float("nan")}, 5, "edge_y"),
        ({}, 0, "n_barrels must be an integer >= 1, got 0"),
        ({}, 2.0, "n_barrels"),
        ({}, True, "n_barrels"),
    ],
)
def test_impossible_parameters(kwargs, n, fragment):
    with pytest.raises(ValueError, match=fragment):
        merging_taper(closure(**kwargs), n)


def test_negative_separation_rejected():
    with pytest.raises(ValueError, match="min_separation_m must be >= 0"):
        merging_taper(DEFAULT.lane_closure, 5, min_separation_m=-1)


def test_scenario_without_lane_closure():
    with pytest.raises(ValueError, match="no lane_closure"):
        taper_for_scenario(load_scenario(SCENARIOS / "targets_small.yaml"))


# --------------------------------------------------------------------------- scale_to_fit


def test_scale_to_fit_shrinks_the_taper():
    c = dataclasses.replace(FIELD.lane_closure, scale=None)
    fitted = scale_to_fit(c, 5.0)
    assert fitted.scale == pytest.approx(5.0 / 31.25)
    assert fitted.scale * taper_length_m(c.lane_width, c.speed_mph) <= 5.0
    assert dataclasses.replace(fitted, scale=None) == c  # nothing else changes


def test_scale_to_fit_never_enlarges():
    c = FIELD.lane_closure  # 0.25 * 31.25 = 7.8 m
    assert scale_to_fit(c, 100.0) is c
    assert scale_to_fit(c, 7.8125) is c
    assert scale_to_fit(c, 7.0).scale == pytest.approx(7.0 / 31.25)


def test_scale_to_fit_whole_formation_within_laser_range():
    c = closure(scale=1.0)  # 37.5 m taper from x = 8: the LMS200 sees 32 m
    room = DEFAULT.laser.max_range - c.start_x
    fitted = scale_to_fit(c, room, n_barrels=9)
    points = merging_taper(fitted, 9)
    assert points[-1][0] - c.start_x == pytest.approx(room) and points[-1][0] - c.start_x <= room
    assert scale_to_fit(c, room).scale == pytest.approx(room / 37.5)
    with pytest.raises(ValueError, match="max_length_m"):
        scale_to_fit(c, 0.0)


# --------------------------------------------------------------------------- bottleneck assignment


def brute_force(cost: np.ndarray) -> tuple[float, float] | None:
    """(bottleneck, total) of the best assignment over all injective maps of targets to barrels, or None."""
    n_barrels, n_targets = cost.shape
    best = None
    for barrels in itertools.permutations(range(n_barrels), n_targets):
        values = cost[list(barrels), range(n_targets)]
        if np.isfinite(values).all():
            key = (float(values.max()), float(sum(values.tolist())))
            best = key if best is None or key < best else best
    return best


def score(cost: np.ndarray, assignment: np.ndarray) -> tuple[float, float]:
    values = cost[assignment, range(cost.shape[1])]
    return float(values.max()), float(sum(values.tolist()))


@pytest.mark.parametrize("seed", range(300))
def test_bottleneck_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n_targets = int(rng.integers(1, 6))
    n_barrels = int(rng.integers(n_targets, 7))
    if seed % 2:  # small integers: many ties in the bottleneck and in the total
        cost = rng.integers(0, 6, size=(n_barrels, n_targets)).astype(float)
    else:
        cost = rng.uniform(0, 100, size=(n_barrels, n_targets))
    cost[rng.random(cost.shape) < (0.35 if seed % 3 == 0 else 0.1)] = np.inf
    expected = brute_force(cost)
    if expected is None:
        with pytest.raises(ValueError, match="no finite assignment"):
            bottleneck_assignment(cost)
        return
    assignment = bottleneck_assignment(cost)
    assert assignment.shape == (n_targets,)
    assert len(set(assignment.tolist())) == n_targets  # one barrel per target
    assert score(cost, assignment) == expected


def test_bottleneck_ties_broken_by_least_total():
    # (barrel for target 0, barrel for target 1): (0, 2) and (1, 2) both have the bottleneck 9.5; totals 10.5, 11.5
    cost = np.array([[1.0, 10.0], [2.0, 100.0], [9.0, 9.5]])
    assert bottleneck_assignment(cost).tolist() == [0, 2]
    # (1, 0) and (2, 0) both have the bottleneck 3; totals 6 and 5
    cost = np.array([[0.0, 3.0], [3.0, 10.0], [2.0, 100.0]])
    assert bottleneck_assignment(cost).tolist() == [2, 0]


def test_bottleneck_is_not_the_least_total():
    cost = np.array([[0.0, 5.0], [4.0, 6.0]])  # least total 0 + 6 (max 6); bottleneck 5 + 4 (max 5)
    assert bottleneck_assignment(cost).tolist() == [1, 0]


def test_bottleneck_errors():
    with pytest.raises(ValueError, match="3 targets but 2 barrels"):
        bottleneck_assignment(np.ones((2, 3)))
    with pytest.raises(ValueError, match=r"no finite assignment: no barrel can reach target\(s\) 1"):
        bottleneck_assignment([[1.0, math.inf], [2.0, math.inf]])
    with pytest.raises(ValueError, match="no finite assignment"):
        bottleneck_assignment([[1.0, 2.0], [math.inf, math.inf]])  # both targets need barrel 0
    with pytest.raises(ValueError, match=r"cost\[0, 1\] is nan"):
        bottleneck_assignment([[1.0, math.nan], [2.0, 3.0]])
    with pytest.raises(ValueError, match="matrix"):
        bottleneck_assignment([1.0, 2.0])
    assert bottleneck_assignment(np.zeros((3, 0))).tolist() == []


def test_full_closure_layout_parts_and_spacing():
    """A closure with a layout (MUTCD 6K.01): the shoulder taper (L/3 for the shoulder's width) from the outer
    shoulder edge, the merging taper, buffer + tangent at most 2 S apart, the downstream taper back to the edge line
    about 20 ft apart; the counts worked by hand for 45 mph and a 3.6 m lane (L = 162 m, S = 13.716 m)."""
    from rsb_common.scenario import ClosureLayout
    from rsb_lead.formation import closure_parts
    layout = ClosureLayout(shoulder_width=2.4, buffer=50.0, tangent=200.0, downstream_taper=30.0)
    c = LaneClosure("right", 3.6, 45.0, 0.0, -3.0, lanes=2, scale=None, layout=layout)
    parts = closure_parts(c)
    # shoulder: 36 m / S -> 3 intervals; merging: 162 / S -> 12 intervals, 13 devices; tangent 250 / 2S -> 10;
    # downstream 30 m / 6.096 m -> 5
    assert parts == {"shoulder taper": 3, "merging taper": 13, "tangent": 10, "downstream taper": 5}
    pts = np.asarray(merging_taper(c, 31))
    assert tuple(pts[0]) == pytest.approx((-36.0, -3.0 - 2.4))           # the outer shoulder edge, L/3 upstream
    assert tuple(pts[3]) == pytest.approx((0.0, -3.0))                   # the merging taper begins at the edge line
    assert tuple(pts[15]) == pytest.approx((162.0, 0.6))                 # and ends at the far line
    gaps = np.diff(pts[:, 0])
    S = device_spacing_m(45.0)
    assert np.all(gaps[:15] <= S + 1e-9)                                 # tapers: at most S
    assert np.all(gaps[15:25] <= 2 * S + 1e-9) and np.all(gaps[15:25] > S)   # tangent: at most 2 S
    assert tuple(pts[-1]) == pytest.approx((162.0 + 250.0 + 30.0, -3.0))  # back at the edge line
    assert np.all(gaps[25:] == pytest.approx(6.0))
    with pytest.raises(ValueError, match=r"exactly 31 devices \(shoulder taper 3, merging taper 13, tangent 10, "
                                         r"downstream taper 5\), the scenario has 30 barrels"):
        merging_taper(c, 30)
    # a tangent without a length takes the barrels the other parts leave, 2 S apart
    open_end = dataclasses.replace(c, layout=ClosureLayout(downstream_taper=30.0))
    pts = np.asarray(merging_taper(open_end, 20))
    assert closure_parts(open_end, 20)["tangent"] == 2
    assert np.diff(pts[12:15, 0]) == pytest.approx([2 * S, 2 * S])
    with pytest.raises(ValueError, match="at least"):
        merging_taper(open_end, 18)
