"""Prioritized planning in coordination space: the spatial filters are exact supersets, and the scalable mode plans what the exhaustive search plans, and more."""
from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rsb_common.scenario import load_scenario
from rsb_lead import coordination_space as cs
from rsb_lead.coordination_space import Infeasible, PlannerConfig, obstacle_regions, plan_velocities
from rsb_lead.global_paths import plan_global_path
from rsb_lead.planner import config_for, plan_scenario
from rsb_lead.prioritized_planning import conflict_order

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
FIELD = SCENARIOS / "lane_closure_field_test.yaml"


def _all_pairs(paths, cfg, pts, apart):
    return list(itertools.combinations(sorted(paths), 2))


def _all_neighbours(ids, here, cfg, apart, wide):
    return {i: [j for j in ids if j != i] for i in ids}


def _field_paths(mode="exhaustive"):
    sc = load_scenario(FIELD)
    cfg = config_for(sc, mode=mode)
    res = plan_scenario(sc, cfg)
    return {i: b.path for i, b in res.plan.barrels.items()}, cfg, res


def test_interacting_pairs_filter_loses_no_obstacle(monkeypatch):
    """The k-d tree and bearing sweep keep every pair whose coordination space has an obstacle: the regions are
    those of all pairs, on the field test and a crowded random scene."""
    from rsb_experiments.scenes import random_scene, scenario_of
    paths, cfg, _ = _field_paths()
    sc = scenario_of(random_scene(12, seed=3))
    rcfg = config_for(sc)
    rpaths = {b.id: plan_global_path(b.id, b.pose, t.position, sc.world.work_area, track_width=rcfg.track_width)
              for b, t in zip(sc.barrels, sc.targets, strict=True)}
    for p, c in ((paths, cfg), (rpaths, rcfg)):
        filtered = obstacle_regions(p, c)
        monkeypatch.setattr(cs, "interacting_pairs", _all_pairs)
        full = obstacle_regions(p, c)
        monkeypatch.undo()
        assert filtered == full and full
    assert len(cs.interacting_pairs(rpaths, rcfg, {i: q.points(cs._grid(q, 0.1)) for i, q in rpaths.items()}, 1.1)) \
        < math.comb(12, 2)                        # it does filter


def test_neighbour_filter_gives_the_same_plan(monkeypatch):
    """The simulation's per-period neighbour filter is exact: with every barrel as a neighbour the exhaustive plan
    of the field test is the same, period by period."""
    paths, cfg, res = _field_paths()
    monkeypatch.setattr(cs, "_neighbours", _all_neighbours)
    again = plan_velocities(paths, cfg)
    assert {i: b.segments for i, b in again.barrels.items()} == {i: b.segments for i, b in res.plan.barrels.items()}


def test_prioritized_matches_the_exhaustive_search_on_the_field_test():
    """Five barrels: the scalable mode's plan validates and is no slower than the thesis's exhaustive search."""
    _, _, exhaustive = _field_paths("exhaustive")
    _, _, prioritized = _field_paths("prioritized")
    assert prioritized.validation["ok"], prioritized.validation["problems"]
    assert prioritized.plan.makespan <= exhaustive.plan.makespan
    assert prioritized.plan.combinations_tried <= 5        # simulations, not 2^k combinations


def test_conflict_order_lets_the_barrel_in_the_way_go_first():
    """1's way passes 2's start: 2 leaves first; 1's target is on 3's way: 3 passes before 1 arrives."""
    cfg = PlannerConfig(laser_pose=(0.0, -10.0, math.pi / 2), lead_clearance=0.0)
    area = [(-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)]
    paths = {1: plan_global_path(1, (0.0, 0.0, 0.0), (6.0, 0.0), area),
             2: plan_global_path(2, (3.0, 0.3, math.pi / 2), (3.0, 4.0), area),
             3: plan_global_path(3, (6.0, -3.0, math.pi / 2), (6.0, 3.0), area)}
    order = conflict_order(sorted(paths), [(1, 2), (1, 3), (2, 3)], paths, cfg)
    assert order.index(2) < order.index(1) and order.index(3) < order.index(1)


@pytest.mark.parametrize("n", [5, 7, 10, 20])
def test_generated_closures_are_planned_and_validated(n):
    """Generated closures of 5 to 20 barrels staged in a row on the shoulder (the exhaustive search refuses 10 and
    20) plan in the prioritized mode and pass the independent validator."""
    from rsb_experiments.scenes import closure_scene, scenario_of
    sc = scenario_of(closure_scene(n))
    res = plan_scenario(sc)
    assert res.validation["ok"], res.validation["problems"]
    assert len(res.targets) == n and res.plan.makespan > 0


def test_refusal_names_the_constraint_and_the_barrels():
    """Two barrels that must swap places along a strip too narrow to pass: refused, naming both and the rules."""
    strip = [(-1.0, -0.5), (8.0, -0.5), (8.0, 0.5), (-1.0, 0.5)]
    cfg = PlannerConfig(laser_pose=(3.5, -6.0, math.pi / 2), lead_clearance=0.0, max_periods=12)
    paths = {1: plan_global_path(1, (0.0, 0.0, 0.0), (6.0, 0.0), strip),
             2: plan_global_path(2, (6.0, 0.0, math.pi), (0.0, 0.0), strip)}
    with pytest.raises(Infeasible, match=r"no motion for barrel [12] .*blocked by barrels [12]; constraints: 0.8 m "
                                         r"apart, 3 beams on every moving barrel"):
        plan_velocities(paths, cfg)
    with pytest.raises(Infeasible, match="1-2"):
        plan_velocities(paths, replace(cfg, mode="exhaustive"))


def test_unknown_mode_is_refused():
    paths, cfg, _ = _field_paths()
    with pytest.raises(ValueError, match="planner mode must be one of prioritized, exhaustive, got 'fast'"):
        plan_velocities(paths, replace(cfg, mode="fast"))


def test_target_abeam_of_its_barrel_plans_and_validates():
    """The thesis's singular parabola (3.3): a target straight abeam of the barrel's start. Its plan (a turn in place
    and the straight line, or a parabola after a turn) keeps the outer wheel within the maximum speed, by the
    validator's finite differences, and so passes the validator."""
    from rsb_lead.global_paths import fastest_path
    from rsb_lead.plan_validation import validate
    area = [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)]
    cfg = PlannerConfig(laser_pose=(0.0, -8.0, math.pi / 2), lead_clearance=0.0)
    for side in (1.0, -1.0):
        path = fastest_path(1, (0.0, 0.0, 0.0), (0.0, 3.0 * side), area, cfg.max_advance)
        plan = plan_velocities({1: path}, cfg)
        report = validate(plan, area)
        assert report["ok"], report["problems"]
        assert report["max_speed_mps"] <= cfg.max_speed * cfg.peak_speed_fraction + 1e-3
    # the thesis's own parabola after the smallest valid turn: its hairpin moves are shortened, not too fast
    tight = plan_global_path(1, (0.0, 0.0, 0.0), (0.4, 3.0), area)
    report = validate(plan_velocities({1: tight}, cfg), area)
    assert report["speed_ok"], report["problems"]


def test_a_move_is_bounded_by_the_outer_wheels_peak():
    """move_end: the time law spreads arc length over the period, so where the path curves the outer wheel runs
    faster than the centre; the move's length times its steepest wheel travel per metre stays within max_advance."""
    area = [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)]
    straight = plan_global_path(1, (0.0, 0.0, 0.0), (5.0, 0.0), area)
    assert straight.move_end(0.0, 1.5) == pytest.approx(1.5)
    curved = plan_global_path(1, (0.0, 0.0, 0.0), (0.8, 2.0), area)
    e = curved.move_end(0.0, 1.5)
    k = curved.table_s <= e
    slope = max(float(np.max(np.diff(curved.table_wheel[k]) / np.diff(curved.table_s[k]))), 1.0)
    assert e * slope <= 1.5 + 1e-6 and e < 1.5


def test_path_through_an_intermediate_point():
    """Two tangent parabolas through a point beside the straight way: the path passes the point, its heading is
    continuous there, it is driven forwards and stays in the work area; path_options offers such paths."""
    from rsb_lead.global_paths import _build_via, path_options, via_points
    area = [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)]
    start, target = (0.0, 0.0, 0.3), (6.0, 0.0)
    vias = via_points(start, target)
    assert vias[0] == pytest.approx((3.0, 1.2)) and vias[3] == pytest.approx((3.0, -2.4))   # 0.2, -0.4 x 6 m
    path = _build_via(1, start, vias[0], target, 0.6, 0.3, 0.01, 0.4)
    k = int(np.argmin(np.linalg.norm(path.table_xy - vias[0], axis=1)))
    assert np.linalg.norm(path.table_xy[k] - vias[0]) < 1e-9 and path.via == pytest.approx(vias[0])
    assert np.max(np.abs(np.diff(path.table_yaw))) < 0.02                # no kink: tangent at the point
    assert path.points(path.length) == pytest.approx(target, abs=1e-9) and path.parabola.direction > 0
    opts = path_options(1, start, target, area)
    assert any(p.via is not None for p in opts)
    assert not any(p.via is not None for p in path_options(1, start, target, area, vias=False))
    narrow = [(-1.0, -0.5), (8.0, -0.5), (8.0, 0.5), (-1.0, 0.5)]          # no room beside the way
    assert not any(p.via is not None for p in path_options(1, (0.0, 0.0, 0.0), target, narrow))


def test_a_plan_through_an_intermediate_point_validates():
    """On the field test's shoulder placement of seed 22 one barrel's fastest way in the team goes through an
    intermediate point (chosen by completion time among the path options); the plan passes the validator."""
    from rsb_lead.placement import random_shoulder
    sc = random_shoulder(load_scenario(FIELD), 22)
    res = plan_scenario(sc)
    assert res.validation["ok"], res.validation["problems"]
    assert [i for i, b in res.plan.barrels.items() if b.path.via is not None]


def test_line_of_sight_assignment_fills_a_long_closure_from_its_ends():
    """The 50-device closure packed at 0.9 m, seen at a grazing angle from one laser: the bottleneck assignment is
    refused, so the assignment in line-of-sight order is tried next. Its farthest targets at each end go to the
    barrels staged at that end of the row by the lane (nothing stands between them and the target)."""
    from rsb_experiments.scenes import closure_scene, scenario_of
    from rsb_lead.planner import target_assignments
    sc = scenario_of(closure_scene(50, spacing=0.9))
    cfg = config_for(sc)
    sight = list(target_assignments(sc, cfg))[1]
    lx, ly, _ = cfg.laser_pose
    start = {b.id: b.pose for b in sc.barrels}
    near_row = max(p[1] for p in start.values())
    for end in (min, max):
        far = end(sight, key=lambda i: sight[i][0])                    # the target at that end of the formation
        row = [i for i in start if abs(start[i][1] - near_row) < 1e-9]
        assert far == end(row, key=lambda i: start[i][0]), (far, sight[far])


@pytest.mark.parametrize("n,spacing", [(50, 0.9)])
def test_the_packed_50_device_closure_plans_and_validates(n, spacing):
    """One fixed laser at 0.25 deg in the middle: the 50-device closure packed at 0.9 m plans and passes the
    independent validator (the goal of the benchmark; `rsb plan` on it is tested in test_plan_cli)."""
    from rsb_experiments.scenes import closure_scene, scenario_of
    sc = scenario_of(closure_scene(n, spacing=spacing))
    res = plan_scenario(sc)
    assert res.validation["ok"], res.validation["problems"]
    assert len(res.targets) == n


def test_order3_path_with_a_chosen_final_heading():
    """The order-3 curve (eq. 4-7) as a path option: from the start without a turn, forwards, through the target
    with the final heading chosen (the parabola's is fixed by its start), inside the work area, its wheels within
    the inner wheel at rest."""
    from rsb_lead.global_paths import _build_order3, path_options
    area = [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)]
    start, target = (0.0, 0.0, 0.3), (4.0, 1.0)
    for final in (0.0, math.atan2(1.0, 4.0), -0.4):
        path = _build_order3(1, start, target, start[2], 0.0, final, 0.01, 0.4)
        assert path.parabola is None and path.order3 is not None and path.direction > 0
        assert path.points(path.length) == pytest.approx(target, abs=1e-9)
        assert float(path.yaw(path.length)) == pytest.approx(final, abs=1e-9)
        assert float(path.yaw(0.0)) == pytest.approx(start[2], abs=1e-12)
    opts = path_options(1, start, target, area)
    assert sum(p.order3 is not None for p in opts) == 3
    assert not any(p.order3 is not None for p in path_options(1, start, target, area, order3=False))


def test_order3_option_is_chosen_by_completion_time_and_validates(monkeypatch):
    """On the seeded random 5-barrel scene 1, the planner chooses the order-3 curve for some barrels, by completion
    time: the plan is valid and finishes a period earlier (60 s) than without the option (65 s)."""
    from rsb_experiments.scenes import random_scene, scenario_of
    from rsb_lead import global_paths
    sc = scenario_of(random_scene(5, 1))
    res = plan_scenario(sc)
    assert res.validation["ok"], res.validation["problems"]
    assert any(b.path.order3 is not None for b in res.plan.barrels.values())
    monkeypatch.setattr(global_paths, "ORDER3_FINAL_RAD", ())
    without = plan_scenario(sc)
    assert res.plan.makespan < without.plan.makespan


def test_periods_alone_equals_the_fastest_paths_periods():
    """periods_alone (the straight line's bounds, the parabola only where it can win) gives fastest_path's periods
    on every pair of a generated closure and on an L-shaped (non-convex) work area."""
    from rsb_experiments.scenes import closure_scene, scenario_of
    from rsb_lead import formation
    from rsb_lead.global_paths import NoPath, fastest_path, path_periods, periods_alone
    sc = scenario_of(closure_scene(10))
    cfg = config_for(sc)
    pts = formation.taper_for_scenario(sc, 10)
    ell = [(0.0, 0.0), (10.0, 0.0), (10.0, 3.0), (3.0, 3.0), (3.0, 10.0), (0.0, 10.0)]
    cases = [(b.pose, p, sc.world.work_area) for b in sc.barrels for p in pts]
    cases += [((1.0, 1.0, a), t, ell) for a in (0.0, 1.5, -2.0) for t in ((8.0, 2.0), (1.5, 8.0), (2.0, 2.5))]
    for start, target, area in cases:
        try:
            want = path_periods(fastest_path(1, start, target, area, cfg.max_advance, table_step=0.05), cfg.max_advance)
        except NoPath:
            with pytest.raises(NoPath):
                periods_alone(1, start, target, area, cfg.max_advance, table_step=0.05)
            continue
        assert periods_alone(1, start, target, area, cfg.max_advance, table_step=0.05) == want, (start, target)


def test_pruned_completion_costs_give_the_same_assignments(monkeypatch):
    """Above 7 barrels only the pairs that can be within two periods of the least bottleneck are costed exactly:
    the assignments tried are those of the full N x N matrix (the 20-barrel closure, the 18-device full layout)."""
    from rsb_experiments.scenes import closure_scene, scenario_of
    from rsb_lead import planner
    from rsb_lead.global_paths import NoPath, fastest_path, path_periods

    def full(scenario, cfg, starts, ids, points, gaps, slack):
        cost = np.full(gaps.shape, np.inf)
        for a, i in enumerate(ids):
            for b, p in enumerate(points):
                try:
                    cost[a, b] = cfg.period * path_periods(fastest_path(i, starts[i], p, scenario.world.work_area,
                                                                        cfg.max_advance, table_step=0.05),
                                                           cfg.max_advance)
                except NoPath:
                    pass
        return cost
    scenes = [closure_scene(20), closure_scene(18, scale=0.15, layout={"tangent": 40, "downstream_taper": 30})]
    for doc in scenes:
        sc = scenario_of(doc)
        cfg = config_for(sc)
        pruned = list(planner.target_assignments(sc, cfg))
        monkeypatch.setattr(planner, "_completion_costs", full)
        assert list(planner.target_assignments(sc, cfg)) == pruned
        monkeypatch.undo()


def test_visible_past_one_is_visible_beams_behind_with_one_occluder():
    """The single-occluder count (used by the line-of-sight assignment and the planner's blame) is
    visible_beams_behind's, on random spans including ones the laser does not hit (lo > hi)."""
    from rsb_lead.coordination_space import visible_beams_behind, visible_past_one
    rng = np.random.default_rng(5)
    lo = rng.integers(0, 40, (50, 6))
    hi = lo + rng.integers(-3, 12, (50, 6))
    olo = rng.integers(0, 40, (50, 6))
    ohi = olo + rng.integers(-3, 12, (50, 6))
    target = (lo, hi, rng.uniform(1, 20, (50, 6)))
    occ = (olo, ohi, rng.uniform(1, 20, (50, 6)))
    assert np.array_equal(visible_past_one(target, occ), visible_beams_behind(target, [occ]))
