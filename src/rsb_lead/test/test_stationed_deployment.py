"""The lead's station sequence (rsb_lead.stationed_deployment): drive, settle and localize, deploy; a drive that never
arrives fails naming where the lead is; placed barrels seen again correct the lead's own pose."""
import math
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rsb_common.geometry import to_map_frame, to_robot_frame
from rsb_common.scenario import PoseNoiseSpec, load_scenario
from rsb_lead.deployment import FAILED, DeployConfig, dropped_track
from rsb_lead.localization.circle_fit import Detection
from rsb_lead.station_plan import plan_with_stations
from rsb_lead.stationed_deployment import (
    DEPLOY,
    DRIVE,
    SETTLE,
    StationConfig,
    StationedDeployment,
    laser_from_vehicle,
    vehicle_from_laser,
)

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def highway():
    sc = load_scenario(REPO / "scenarios" / "highway_45mph.yaml")
    return sc, plan_with_stations(sc)


def _recording_planner(calls: list):
    def planner_for(laser_pose, targets, standing):
        calls.append((laser_pose, targets, standing))
        return lambda starts: Future()          # never resolves: the sub-deployment waits in PLAN
    return planner_for


TIGHT = np.eye(3) * 1e-4


def _stand(sd, t0: float, t1: float, pose, cov=TIGHT, rate: float = 10.0) -> float:
    """Pose fixes at `rate` from t0 to t1 with a tick each; returns t1."""
    t = t0
    while t < t1:
        sd.on_lead_pose(t, pose, cov)
        sd.tick(t)
        t += 1.0 / rate
    return t


def test_mount_round_trip():
    for vehicle in [(3.0, -6.0, 0.0), (-2.0, 1.0, math.pi), (10.0, 2.0, 0.3)]:
        for mount in [(0.0, 0.5, math.pi / 2), (0.4, -0.2, -1.0)]:
            back = vehicle_from_laser(laser_from_vehicle(vehicle, mount), mount)
            assert np.allclose(back, vehicle, atol=1e-12)


def test_the_lead_drives_to_its_first_station_settles_and_deploys_its_barrels_with_the_laser_there(highway):
    sc, plan = highway
    calls = []
    sd = StationedDeployment(sc, plan, DeployConfig(), _recording_planner(calls))
    sd.on_lead_pose(0.0, sc.lead.start_pose, np.eye(3) * 1e-4)
    sd.start(0.0)
    st = plan.steps[0]
    assert sd.stage == DRIVE and sd.drive_goal == pytest.approx(st.vehicle_x)
    at = (st.vehicle_x, sc.lead.shoulder_y, sc.lead.heading)
    t = _stand(sd, 0.1, st.drive_s, at)                         # arrived early by its pose: still the drive's time
    assert sd.stage == DRIVE
    t = _stand(sd, t, st.drive_s + StationConfig().arrive_margin_s + 0.2, at)
    assert sd.stage == SETTLE and sd.drive_goal is None
    t = _stand(sd, t, t + StationConfig().settle_s + 0.2, at)
    assert sd.stage == DEPLOY and len(calls) == 1
    laser_pose, targets, standing = calls[0]
    assert np.allclose(laser_pose, sc.lead.laser_pose_at(st.vehicle_x), atol=1e-9)
    assert sorted(targets) == sorted(st.barrels)
    assert sorted(standing) == sorted(set(sc.barrel_ids()) - set(st.barrels))   # the others occlude, at their drops
    assert sd.localized[-1][1] == 0 and sd.localized[-1][4] == 0              # no placed barrel to use yet
    assert "localizing" not in sd.limiting(t)[1]


def test_a_lead_that_never_reaches_its_station_fails_naming_where_it_is(highway):
    sc, plan = highway
    sd = StationedDeployment(sc, plan, DeployConfig(), _recording_planner([]))
    sd.start(0.0)
    c = StationConfig()
    _stand(sd, 0.0, plan.steps[0].drive_s + c.arrive_margin_s + c.drive_timeout_s + 0.5, sc.lead.start_pose)
    assert sd.phase == FAILED
    assert "did not reach station 1" in sd.reason and f"at x = {sc.lead.start_x:.1f} m" in sd.reason


def test_placed_barrels_seen_again_correct_the_lead_pose_at_the_next_station(highway):
    """At station 2 the pose source reads 0.3 m ahead and 0.5 deg off; three barrels placed before are seen where they
    truly are: the laser pose the station plans with is the true one within 2 cm, and the correction is kept."""
    sc, plan = highway
    sc = replace(sc, lead=replace(sc.lead, pose_noise=PoseNoiseSpec()))   # an uncorrected GNSS: a loose prior
    sd = StationedDeployment(sc, plan, DeployConfig(), _recording_planner([]), StationConfig(landmark_gate=1.0))
    st = plan.steps[1]
    placed = {i: tuple(plan.targets[i]) for i in plan.steps[0].barrels}
    third = plan.steps[2].barrels[0]
    placed[third] = tuple(plan.targets[third])      # a third one (a test's liberty: any placed fix)
    for i, xy in placed.items():
        sd.tracks[i] = dropped_track(xy, 0.0)
    sd.landmark_ids |= set(placed)
    sd._phase, sd.k, sd._x_from = "execute", 0, plan.steps[0].vehicle_x
    sd._next_station(0.0)
    assert sd.k == 1
    true_vehicle = (st.vehicle_x, sc.lead.shoulder_y, sc.lead.heading)
    true_laser = laser_from_vehicle(true_vehicle, sc.lead.laser_mount)
    wrong = (true_vehicle[0] + 0.3, true_vehicle[1] - 0.1, true_vehicle[2] + math.radians(0.5))
    t = _stand(sd, 0.0, st.drive_s + 1.2, wrong, cov=np.diag([0.25, 0.25, math.radians(0.5) ** 2]))
    assert sd.stage == SETTLE
    # the laser sees the placed barrels where they are; the lead reads them by its wrong pose
    obs = to_robot_frame(true_laser, np.array(list(placed.values())))
    seen = to_map_frame(sd.scan_pose, obs)
    dets = [Detection(float(x), float(y), 6, 0.002, 0.01, 0.25, 0.01, 0, 5) for x, y in seen[:, :2]]
    while sd.stage == SETTLE:
        sd.on_lead_pose(t, wrong, np.diag([0.25, 0.25, math.radians(0.5) ** 2]))
        sd.on_scan(t, dets)
        sd.tick(t)
        t += 0.1
    assert sd.stage == DEPLOY
    assert sd.localized[-1][4] == 3
    err = math.hypot(sd.laser_pose[0] - true_laser[0], sd.laser_pose[1] - true_laser[1])
    assert err <= 0.02 and abs(sd.laser_pose[2] - true_laser[2]) <= math.radians(0.05), (sd.laser_pose, true_laser)
    assert abs(sd._bias[0] + 0.3) <= 0.02                          # kept for the next station's prior
