"""The lead's global planner (thesis chapter 3): paths, coordination spaces, validation."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rsb_common import time_law
from rsb_common.scenario import load_scenario
from rsb_lead.coordination_space import BarrelPlan, Plan, PlannerConfig, interval_visible_beams, plan_velocities
from rsb_lead.global_paths import NoPath, plan_global_path
from rsb_lead.plan_validation import PlanInvalid, validate

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
WIDE = [(-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)]


def test_parabola_coefficient_eq_3_3_and_implicit_form_eq_3_9():
    """Start (1, 2) heading 30 deg, target (4, 5): X_f' and Y_f' by eq. 3-1/3-2, c = Y_f'/X_f'^2 (eq. 3-3)."""
    start, target = (1.0, 2.0, math.radians(30)), (4.0, 5.0)
    p = plan_global_path(1, start, target, WIDE)
    c30, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))
    xf = 3.0 * c30 + 3.0 * s30                           # eq. 3-1
    yf = 3.0 * math.sin(-math.radians(30)) + 3.0 * c30    # eq. 3-2
    assert p.turn == 0.0 and p.parabola.c == pytest.approx(yf / xf**2, rel=1e-12)
    assert p.points(0.0) == pytest.approx(start[:2]) and p.points(p.length) == pytest.approx(target, abs=1e-9)
    k = p.coefficients()
    for x, y in p.table_xy[::50]:                        # eq. 3-9 holds along the path (exact table points)
        assert k["A"] * x * x + k["B"] * y * y + k["C"] * x * y + k["D"] * x + k["E"] * y + k["F"] == pytest.approx(
            0.0, abs=1e-9)


def test_path_leaving_the_work_area_turns_in_place_first():
    """Heading +y at the top edge of a narrow strip: the parabola would bulge out; a turn in place fixes it."""
    strip = [(0.0, 0.0), (10.0, 0.0), (10.0, 1.0), (0.0, 1.0)]
    p = plan_global_path(1, (1.0, 0.8, math.pi / 2), (6.0, 0.5), strip)
    assert p.turn != 0.0
    assert all(0.0 <= y <= 1.0 for _, y in p.points(np.linspace(0, p.length, 50)))
    straight = plan_global_path(1, (1.0, 0.5, 0.0), (6.0, 0.5), strip)
    assert straight.turn == 0.0 and straight.length == pytest.approx(5.0)


def test_singular_target_abeam_turns_in_place():
    p = plan_global_path(1, (0.0, 0.0, 0.0), (0.0, 3.0), WIDE)          # X_f' = 0: no parabola (thesis 3.3.2)
    assert abs(p.turn) > 0 and p.points(p.length) == pytest.approx((0.0, 3.0), abs=1e-9)


def test_no_path_is_a_clear_error():
    box = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
    with pytest.raises(NoPath, match="barrel 4: no parabola from"):
        plan_global_path(4, (1.0, 1.0, 0.0), (5.0, 1.0), box)           # target outside the area


def _cfg(**kw):
    return PlannerConfig(laser_pose=(0.0, -10.0, math.pi / 2), lead_clearance=0.0, **kw)


def test_crossing_paths_one_barrel_yields():
    """Two barrels whose straight paths cross at the same time: the plan keeps them apart; one waits. (The laser
    looks at the crossing from the side, so neither hides the other on the way: with the thesis's cubic law at the
    full speed. Other timings let barrel 1 hide barrel 2 near its end.)"""
    paths = {1: plan_global_path(1, (-3.0, 0.0, 0.0), (3.0, 0.0), WIDE), 2: plan_global_path(2, (0.0, -3.0, math.pi / 2), (0.0, 3.0), WIDE)}
    cfg = PlannerConfig(laser_pose=(10.0, -8.0, 3 * math.pi / 4), lead_clearance=0.0, time_law=time_law.CUBIC,
                        peak_speed_fraction=1.0)
    plan = plan_velocities(paths, cfg)
    report = validate(plan, WIDE)
    assert report["ok"], report["problems"]
    assert report["min_separation_m"] >= cfg.safety_distance
    solo = [math.ceil(p.table_wheel[-1] / cfg.max_advance) for p in paths.values()]
    done = sorted(b.completion_periods for b in plan.barrels.values())
    assert done[0] == min(solo) and done[1] > max(solo)          # the yielding barrel arrives later
    assert len(plan.priorities) == 1


def test_barrel_passing_behind_another_waits_to_stay_visible():
    """Barrel 2 stands between the scanner and barrel 1's path: barrel 1 may not move while hidden, so the plan
    either routes it while visible or waits; the validator's ray casting confirms every moving barrel is seen."""
    cfg = _cfg()
    paths = {1: plan_global_path(1, (-4.0, 2.0, 0.0), (4.0, 2.0), WIDE), 2: plan_global_path(2, (0.0, -2.0, 0.0), (0.0, -2.0), WIDE)}
    hidden = interval_visible_beams(cfg, np.array([0.0, 2.0]), [np.array([0.0, -2.0])])
    assert hidden < cfg.min_beams                                 # the middle of 1's path is behind 2
    with pytest.raises(ValueError, match="no priority combination|no motion for barrel"):
        plan_velocities(paths, cfg)                              # 2 never moves: 1 can never pass
    paths[2] = plan_global_path(2, (0.0, -2.0, -0.9), (2.5, -5.0), WIDE)  # 2 moves out of the line of sight
    plan = plan_velocities(paths, cfg)
    report = validate(plan, WIDE)
    assert report["ok"] and report["visibility_ok"], report["problems"]
    assert report["min_beams_on_moving"] >= cfg.min_beams


def test_visible_beams_agree_with_the_ray_caster():
    from rsb_common.raycast import cast
    cfg = _cfg()
    rng = np.random.default_rng(1)
    angles = math.pi / 2 - math.pi / 2 + cfg.laser_resolution * np.arange(361)
    for _ in range(40):
        pts = rng.uniform((-4, -6), (4, 6), (3, 2))
        if min(np.linalg.norm(pts[a] - pts[b]) for a in range(3) for b in range(a + 1, 3)) < 0.6:
            continue
        circles = np.column_stack([pts, np.full(3, cfg.radius)])
        ranges = cast(0.0, -10.0, angles, circles, np.zeros((0, 4)))
        ranges[~np.isfinite(ranges)] = 1e6
        hit = np.hypot(np.cos(angles) * ranges - pts[0, 0], -10 + np.sin(angles) * ranges - pts[0, 1]) - cfg.radius
        exact = int((np.abs(hit) < 1e-6).sum())
        assert abs(int(interval_visible_beams(cfg, pts[0], [pts[1], pts[2]])) - exact) <= 1


def test_validator_catches_a_colliding_plan():
    """A hand-made plan that drives two barrels head-on into each other."""
    cfg = _cfg()
    a = plan_global_path(1, (-2.0, 0.0, 0.0), (2.0, 0.0), WIDE)
    b = plan_global_path(2, (2.0, 0.3, math.pi), (-2.0, 0.3), WIDE)
    plan = Plan(cfg, {1: BarrelPlan(a, [("move", 0.0, 1.6), ("move", 1.6, 3.2), ("move", 3.2, 4.0)], cfg.period),
                      2: BarrelPlan(b, [("move", 0.0, 1.6), ("move", 1.6, 3.2), ("move", 3.2, 4.0)], cfg.period)}, [])
    report = validate(plan, WIDE)
    assert not report["ok"] and report["min_separation_m"] < 0.5
    assert any(p.startswith("separation: barrels 1 and 2") for p in report["problems"])
    with pytest.raises(PlanInvalid, match="separation"):
        validate(plan, WIDE, raise_on_error=True)
    fast = Plan(cfg, {1: BarrelPlan(a, [("move", 0.0, 4.0)], cfg.period)}, [])    # 4 m in 5 s: 1.2 m/s peak
    assert not validate(fast, WIDE)["speed_ok"]


def test_plan_samples_interpolate_within_1_cm():
    from rsb_lead.planner import plan_scenario
    res = plan_scenario(load_scenario(SCENARIOS / "lane_closure_field_test.yaml"))
    coarse, fine = res.plan.sample(0.1), res.plan.sample(0.01)
    for i in coarse:
        x = np.interp(fine[i][:, 0], coarse[i][:, 0], coarse[i][:, 1])
        y = np.interp(fine[i][:, 0], coarse[i][:, 0], coarse[i][:, 2])
        assert np.hypot(x - fine[i][:, 1], y - fine[i][:, 2]).max() < 0.01


def test_one_priority_per_separated_obstacle():
    """Thesis 3.4.5: each separated obstacle of a coordination space gets its own priority; the one in force is that
    of the pair's first obstacle not yet passed."""
    from rsb_lead.coordination_space import Region, _active, obstacle_regions
    first, second = Region(1, 2, (0.0, 1.0), (0.0, 1.0)), Region(1, 2, (3.0, 4.0), (3.0, 4.0))
    prio = [(first, 1), (second, 2)]                           # 1 passes first through the first, 2 through the second
    assert _active(prio, {1: 0.0, 2: 0.0}) == [(1, 2)]
    assert _active(prio, {1: 1.5, 2: 0.2}) == [(2, 1)]        # barrel 1 is beyond the first obstacle
    assert _active(prio, {1: 4.5, 2: 0.2}) == []              # both passed: no constraint left
    sc = load_scenario(SCENARIOS / "default.yaml")
    from rsb_lead.planner import config_for, plan_scenario
    res = plan_scenario(sc, config_for(sc, mode="exhaustive"))
    regions = obstacle_regions({i: b.path for i, b in res.plan.barrels.items()}, config_for(sc))
    assert len(res.plan.priorities) == len(regions) >= len({(r.i, r.j) for r in regions})   # one per obstacle
