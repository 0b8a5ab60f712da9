"""The moving work zone's geometry and schedule (rsb_lead.moving_zone) and the plans of a shift (station_plan.plan_moves)."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rsb_common.scenario import MovingZone, load_scenario
from rsb_lead.formation import merging_taper
from rsb_lead.moving_zone import plan_moving_zone, taper_out_time, zone_lattice
from rsb_lead.station_plan import closure_targets, plan_moves

REPO = Path(__file__).resolve().parents[3]
ZONE = REPO / "scenarios" / "highway_45mph_moving_zone.yaml"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(ZONE)


@pytest.fixture(scope="module")
def zone(scenario):
    return plan_moving_zone(scenario, closure_targets(scenario, {b.id: tuple(b.pose) for b in scenario.barrels}))


def test_the_closure_of_a_moving_zone_is_one_lattice(scenario):
    lat = zone_lattice(scenario)
    pts = np.asarray(merging_taper(scenario.lane_closure, 20, uniform=True))
    assert lat.taper == 13 and lat.n == 20
    assert np.allclose(np.diff(pts[:, 0]), 13.5)                 # 162 m / 12 intervals, the tangent too
    assert lat.spacing == pytest.approx(13.5) and lat.spacing <= 45 * 0.3048     # at most S ft (MUTCD 6F.63)
    assert np.allclose(lat.layout(0), pts)
    assert lat.slot(2, 0) == pytest.approx((27.0, -3.0))         # layout 2 begins two columns on


def test_a_shift_steps_the_taper_across_and_leapfrogs_the_rearmost_device(zone):
    lat, h = zone.lattice, zone.holders
    sh = zone.shift(1, h)
    assert sh.freed == h[0] and sh.due_s == 0.0
    assert set(sh.across) == set(h[1:13])                       # every taper device but the last
    for j, i in enumerate(h[1:13]):
        old, new = lat.slot(0, j + 1), sh.across[i]
        assert new[0] == pytest.approx(old[0])                   # within its own column
        assert old[1] - new[1] == pytest.approx(3.6 / 12)        # one step of the ramp, 0.30 m
    assert sh.slot == pytest.approx(lat.slot(1, 19)) and sh.slot[0] == pytest.approx(lat.front_x(0) + 13.5)
    assert sh.drop[:2] == pytest.approx((sh.slot[0], zone.drop_y)) and sh.pickup == pytest.approx((0.0, -3.6))
    assert sh.holders == tuple(h[1:]) + (h[0],)
    assert zone.shift(2, sh.holders).due_s == pytest.approx(13.5 / (1 / 60))          # 13.5 min at 1 m/min
    # the activity area: equal margins upstream (buffer) and downstream (cover) just before a shift
    a0, a1 = zone.area(0.0)
    assert a0 - lat.taper_end_x(1) == pytest.approx(lat.front_x(0) - a1) and a1 - a0 == 30.0


def test_a_zone_needs_a_tangent_that_holds_its_activity_area(scenario):
    long = replace(scenario, moving_zone=MovingZone(speed=1 / 60, length=90.0))
    with pytest.raises(ValueError, match=r"activity area of 90 m needs a tangent of at least 8 devices .* has 7"):
        plan_moving_zone(long, closure_targets(long, {b.id: tuple(b.pose) for b in long.barrels}))


def test_a_shift_is_planned_valid_from_stations_with_the_rest_standing(scenario, zone):
    current = {i: (*zone.lattice.slot(0, j), math.pi / 2) for j, i in enumerate(zone.holders)}
    sh = zone.shift(1, zone.holders)
    plan = plan_moves(scenario, current, sh.across, lead_x=-20.0)
    assert plan.report["ok"], plan.report["problems"]
    assert sorted(i for st in plan.steps for i in st.barrels) == sorted(sh.across)
    assert plan.targets[zone.holders[15]] == pytest.approx(current[zone.holders[15]][:2])   # the tangent stands
    assert plan.report["min_separation_m"] >= scenario.robot.safety_distance
    # the leapfrogged device from its drop beside the front column: a station beyond the drop
    current[sh.freed] = sh.drop
    plan = plan_moves(scenario, current, {sh.freed: sh.slot}, lead_x=sh.drop[0], dropped=(sh.freed,))
    assert plan.report["ok"], plan.report["problems"]
    assert len(plan.steps) == 1 and plan.steps[0].laser_pose[0] >= sh.drop[0] + 1.0


def test_plan_moves_refuses_a_move_through_a_standing_device(scenario, zone):
    current = {i: (*zone.lattice.slot(0, j), math.pi / 2) for j, i in enumerate(zone.holders)}
    a, b = zone.holders[15], zone.holders[16]
    plan = plan_moves(scenario, current, {a: current[b][:2]}, lead_x=150.0)   # onto its neighbour's slot
    assert not plan.report["ok"]
    assert any(f"standing barrel {b}" in p or "separation" in p for p in plan.report["problems"])


def test_taper_out_time_is_the_longest_stretch_away_from_every_slot():
    t = np.arange(0.0, 10.0, 0.5)
    pos = np.zeros((len(t), 2))
    pos[4:10, 1] = 0.15                     # 3 s halfway between its two slots, 0.15 m from each
    slots = np.full((len(t), 2, 2), np.nan)
    slots[:, 0] = (0.0, 0.0)
    slots[:, 1] = (0.0, 0.3)
    assert taper_out_time(t, {7: pos}, {7: slots}, 0.10) == (pytest.approx(3.0), 7)
    assert taper_out_time(t, {7: pos}, {7: slots}, 0.20) == (0.0, None)
    slots[:, :] = np.nan                    # not on the taper: never out of place
    assert taper_out_time(t, {7: pos}, {7: slots}, 0.10) == (0.0, None)
