"""The stationed plan (rsb_lead.station_plan): a full-size closure deployed and retrieved from the lead's stations,
each step validated with the laser where the lead stands, and the barrels standing elsewhere checked."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsb_common.lead_motion import profile_time
from rsb_common.scenario import load_scenario, load_scenario_dict
from rsb_lead.planner import config_for
from rsb_lead.station_plan import plan_with_stations
from rsb_lead.stations import covered

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


@pytest.fixture(scope="module")
def highway45():
    sc = load_scenario(SCENARIOS / "highway_45mph.yaml")
    return sc, plan_with_stations(sc)


def test_the_45_mph_closure_is_planned_valid_from_stations(highway45):
    sc, p = highway45
    assert p.report["ok"], p.report["problems"]
    ids = [i for st in p.steps for i in st.barrels]
    assert sorted(ids) == sc.barrel_ids()                               # every barrel in exactly one step
    assert len(p.steps) == len(p.stations.xs) > 1                       # one laser pose cannot see it
    for st in p.steps:                                                  # each barrel seen from its station
        pts = np.array([[p.starts[i][:2], p.targets[i]] for i in st.barrels]).reshape(-1, 2)
        assert covered(st.laser_pose, pts, sc.lead.usable_range).all()
        assert st.result.validation["ok"] and st.result.validation["min_beams_on_moving"] >= config_for(sc).min_beams
    assert p.report["min_separation_m"] >= sc.robot.safety_distance


def test_no_barrel_moves_while_the_lead_drives(highway45):
    """The steps follow one another: the lead drives (its profile time), then stands while the step's barrels move."""
    sc, p = highway45
    x, end = sc.lead.start_x, 0.0
    for st in p.steps:
        assert st.drive_s == pytest.approx(profile_time(abs(st.vehicle_x - x), sc.lead.max_speed, sc.lead.max_accel))
        assert st.start_s == pytest.approx(end + st.drive_s)
        x, end = st.vehicle_x, st.end_s
    assert np.all(np.diff([st.laser_pose[0] for st in p.steps]) > 0)        # heading 0: stations ascending
    assert p.duration_s == pytest.approx(p.lead_drive_s + sum(p.report["dwell_s"]))


def test_every_barrel_is_deployed_from_beyond_its_drop_spot(highway45):
    """The lead drops a barrel as it passes the barrel's spot: the station it is deployed from lies beyond it."""
    from rsb_lead.station_plan import DROP_PASS_MARGIN
    sc, p = highway45
    for st in p.steps:
        assert all(st.vehicle_x >= p.starts[i][0] + DROP_PASS_MARGIN - 1e-9 for i in st.barrels), st


def test_retrieval_runs_in_reverse_back_to_the_drop_spots(highway45):
    sc, p = highway45
    back = plan_with_stations(sc, retrieve=True)
    assert back.report["ok"], back.report["problems"]
    xs = [st.laser_pose[0] for st in back.steps]
    assert xs == sorted(xs, reverse=True)               # the lead drives back: the last section first
    for st in back.steps:
        for i, track in st.result.plan.sample(0.1).items():
            assert track[-1, 1:3] == pytest.approx(p.starts[i][:2], abs=1e-6)     # ends at its drop spot
            assert track[0, 1:3] == pytest.approx(p.targets[i], abs=1e-6)


def test_a_standing_barrel_in_the_way_is_reported():
    """Barrel 2 waits (its station comes later) right on barrel 1's straight way: the plan is refused, naming both."""
    doc = {"name": "in-the-way", "seed": 1,
           "world": {"work_area": [[-20, -6], [30, -6], [30, 2], [-20, 2]]},
           "laser": {"resolution_deg": 0.25, "max_range": 80.0},
           "lead": {"start_x": -5.0, "shoulder_y": -5.0, "usable_range": 6.0},
           "barrels": [{"id": 1, "pose": [0.0, -3.6, 1.5708]}, {"id": 2, "pose": [0.0, -2.0, 0.0]}],
           "goal": {"targets": [{"id": 1, "position": [0.0, -0.5]}, {"id": 2, "position": [10.0, -2.0]}]}}
    p = plan_with_stations(load_scenario_dict(doc))
    assert [st.barrels for st in p.steps] == [(1,), (2,)]
    assert not p.report["ok"]
    assert any("barrel 1 passes" in m and "standing barrel 2" in m for m in p.report["problems"]), p.report


def test_a_scenario_without_a_lead_is_refused():
    with pytest.raises(ValueError, match="no lead block"):
        plan_with_stations(load_scenario(SCENARIOS / "lane_closure_field_test.yaml"))


def test_the_whole_plan_is_one_motion_with_the_laser_driving(highway45):
    """timeline: the laser on the lead drives between the stations and stands during each step, and no barrel moves
    while it drives; the whole motion passes the validator with the laser's pose at every sample."""
    from rsb_lead.station_plan import TIMELINE_DT, timeline
    sc, p = highway45
    samples, laser = timeline(p, sc.lead)
    t = samples[1][:, 0]
    assert laser.shape == (len(t), 3) and np.all(np.diff(laser[:, 0]) >= -1e-9)
    driving = np.abs(np.diff(laser[:, 0])) > 1e-9
    xy = np.stack([samples[i][:, 1:3] for i in sorted(samples)], axis=1)
    moved = np.linalg.norm(np.diff(xy, axis=0), axis=-1).max(axis=1) > 1e-9
    assert driving.any() and moved.any()
    edges = np.array([e for st in p.steps for e in (st.start_s, st.end_s)])
    for k in np.flatnonzero(driving & moved):       # only a sample interval in which a step begins or ends
        assert np.any((t[k] - 1e-9 <= edges) & (edges <= t[k + 1] + 1e-9)), t[k]
    for st in p.steps:
        during = (t >= st.start_s) & (t <= st.end_s)
        assert laser[during, 0] == pytest.approx(np.full(during.sum(), st.laser_pose[0]))
    whole = p.report["timeline"]
    assert whole["ok"] and whole["dt_s"] == TIMELINE_DT and whole["min_beams_on_moving"] >= config_for(sc).min_beams


def test_the_lead_driving_past_a_placed_barrel_too_close_is_reported():
    """Barrel 1 is placed 0.5 m from the lead's line, on its way to the next station: only the whole plan, with the
    laser driving, sees the lead pass it (the lead's clearance is 0.65 m)."""
    doc = {"name": "drive-by", "seed": 1,
           "world": {"work_area": [[-20, -6], [30, -6], [30, 2], [-20, 2]]},
           "laser": {"resolution_deg": 0.25, "max_range": 80.0},
           "lead": {"start_x": -5.0, "shoulder_y": -5.0, "usable_range": 6.0},
           "barrels": [{"id": 1, "pose": [-1.0, -3.6, 0.0]}, {"id": 2, "pose": [14.0, -3.6, 1.5708]}],
           "goal": {"targets": [{"id": 1, "position": [3.0, -4.5]}, {"id": 2, "position": [14.0, -0.5]}]}}
    p = plan_with_stations(load_scenario_dict(doc))
    assert [st.barrels for st in p.steps] == [(1,), (2,)]
    assert all(st.result.validation["ok"] for st in p.steps)          # each step alone is fine
    assert not p.report["ok"]
    assert any(m.startswith("the whole plan: lead clearance: barrel 1") for m in p.report["problems"]), p.report


def test_a_lead_that_stops_only_where_it_must(highway45):
    """mode 'drive': each step begins once the laser is inside its common interval, the laser never leaves it while
    the step runs, the lead keeps its speed and acceleration limits, and the whole motion is valid and shorter."""
    sc, stop = highway45
    p = plan_with_stations(sc, mode="drive")
    assert p.report["ok"], p.report["problems"]
    assert p.report["timeline"]["ok"] and p.duration_s < stop.duration_s
    ts, xs = p.track
    v = np.diff(xs) / np.diff(ts)
    assert v.min() >= 0.0 and v.max() <= sc.lead.max_speed + 1e-9
    assert np.abs(np.diff(v) / np.diff(ts)[1:]).max() <= sc.lead.max_accel * (1 + 1e-6)
    offset = sc.lead.laser_pose_at(0.0)[0]
    index = {i: b for b, i in enumerate(sorted(p.targets))}
    for st in p.steps:
        lo = max(p.stations.intervals[index[i], 0] for i in st.barrels)
        hi = min(p.stations.intervals[index[i], 1] for i in st.barrels)
        during = (ts >= st.start_s) & (ts <= st.end_s)
        laser_x = xs[during] + offset
        assert laser_x.min() >= lo - 1e-6 and laser_x.max() <= hi + 1e-6, st.station
    starts = [st.start_s for st in p.steps]
    assert starts == sorted(starts)
    # one step per barrel, each begun as soon as the laser covers its points: 9.5 s per device planned at 45 mph,
    # within the serial cone machine's 10 s (a step per station, 2 barrels each, needed 12.1 s)
    assert len(p.steps) == len(p.targets) and all(len(st.barrels) == 1 for st in p.steps)
    for st in p.steps:
        b = index[st.barrels[0]]
        assert st.interval == pytest.approx(tuple(p.stations.intervals[b]))
    assert p.duration_s / len(p.targets) <= 10.0
    with pytest.raises(ValueError, match="deployment along"):
        plan_with_stations(sc, mode="drive", retrieve=True)
    with pytest.raises(ValueError, match="mode must be one of stop, drive"):
        plan_with_stations(sc, mode="fly")


def test_a_drive_through_runs_only_a_drive_plan(highway45):
    from rsb_lead.deployment import DeployConfig
    from rsb_lead.drive_through import DriveThroughDeployment
    sc, stop = highway45
    with pytest.raises(ValueError, match="planned with mode 'drive' \\(got mode 'stop'\\)"):
        DriveThroughDeployment(sc, stop, DeployConfig(), planner_for=None)
    d = DriveThroughDeployment(sc, plan_with_stations(sc, mode="drive"), DeployConfig(), planner_for=None)
    assert d.cfg.rest_average and d.phase == "idle" and d.drive_goal is None
    d.on_lead_pose(0.0, sc.lead.start_pose, np.eye(3) * 1e-4)
    d.start(0.0)
    # before the first step begins, the lead may drive to the far end of every step's interval, the nearest first
    first = min(st.interval[1] for st in d.stationed.steps) - sc.lead.laser_pose_at(0.0)[0]
    assert d.k == -1 and d.drive_goal == pytest.approx(first)
