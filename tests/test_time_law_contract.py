"""The motion contract around the time laws (combines rsb_barrel, rsb_lead and the rsb_sim harness): the command
names the law, the barrel's set points follow it, the lead's plan and monitor assume the same one."""
from __future__ import annotations

import numpy as np
import pytest

from rsb_barrel import command_check as cc
from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_barrel.trajectory import time_law_s, wheel_setpoints
from rsb_common import time_law
from rsb_common.paths import plan_local_path
from rsb_common.scenario import load_scenario
from rsb_experiments.field_test import _planner_now
from rsb_experiments.harness import Harness
from rsb_lead.deployment import FAILED, BarrelTrack, DeployConfig, Deployment, _motion_starts
from rsb_lead.localization import HeadingEstimator
from rsb_lead.planner import config_for
from rsb_msgs.msg import BarrelCommand

from conftest import REPO

LAWS = sorted(time_law.NAMES)


@pytest.mark.parametrize("law", LAWS, ids=[time_law.NAMES[v] for v in LAWS])
def test_the_barrel_spreads_its_set_points_by_the_commands_law(law):
    """The revised scheme's wheel set points of a MOVE are those of the path under the law the command names."""
    cfg = ControllerConfig(barrel_id=1, scheme="revised")
    ctl = LocalController(cfg)
    h = Harness([(0.0, 0.0, 0.0)], [ctl])            # encoders and heartbeat: the controller can accept a MOVE
    h.run(0.1)
    verdict = ctl.on_command(h.t, cc.command_record(1, 1, BarrelCommand.MODE_MOVE, (0, 0, 0), (1.0, 1.0, 0.0), 5.0, law=law))
    assert verdict.accepted, verdict
    _, segment = ctl.segment
    start = ctl.wheels
    n = round(5.0 / cfg.control_period)
    s = time_law_s(plan_local_path(1.0, 1.0).length, 5.0, np.arange(1, n + 1) * cfg.control_period, law)
    want = wheel_setpoints(plan_local_path(1.0, 1.0), s, cfg.wheel_radius, cfg.track_width)
    for k in (1, 5, 50, 95, n):
        assert segment.setpoint(k, (0, 0, 0), start) == pytest.approx(np.add(start, want[k - 1]))
    other = time_law.TRAPEZOID if law == time_law.CUBIC else time_law.CUBIC
    assert not np.allclose(want[4], wheel_setpoints(plan_local_path(1.0, 1.0), time_law_s(
        plan_local_path(1.0, 1.0).length, 5.0, [5 * cfg.control_period], other), cfg.wheel_radius, cfg.track_width)[0])


def test_motion_starts_mark_each_stretch_of_motion():
    xy = np.array([[0, 0], [0, 0], [0.1, 0], [0.2, 0], [0.2, 0], [0.2, 0], [0.3, 0], [0.3, 0]], float)
    assert _motion_starts(xy).tolist() == [-1, 1, 1, -1, -1, 5, -1, -1]


def _known_tracks(sc):
    tracks = {}
    for b in sc.barrels:
        t = BarrelTrack(fix=tuple(b.pose[:2]), fix_time=0.0, heading=HeadingEstimator(heading=b.pose[2]))
        t.odom, t.odom_yaw = tuple(b.pose), b.pose[2]
        tracks[b.id] = t
    return tracks


def test_a_plan_of_another_time_law_is_refused():
    """The barrels move by the commands' law; a plan checked under another law would not hold: the deployment fails
    and names both, and no barrel is sent a MOVE."""
    sc = load_scenario(REPO / "scenarios" / "lane_closure_field_test.yaml")
    plan_cfg = config_for(sc, time_law=time_law.CUBIC)
    dep = Deployment(sc.barrel_ids(), DeployConfig(time_law=time_law.TRAPEZOID), _planner_now(sc, plan_cfg),
                     sc.world.work_area)
    dep.start(0.0, _known_tracks(sc))
    sent = dep.tick(0.0) + dep.tick(0.1)
    assert dep.phase == FAILED and dep.reason == "the plan assumes time law cubic, the commands carry trapezoid"
    assert all(c.mode != BarrelCommand.MODE_MOVE for c in sent)


def test_commands_carry_the_deployments_time_law():
    sc = load_scenario(REPO / "scenarios" / "lane_closure_field_test.yaml")
    for law in LAWS:
        dep = Deployment(sc.barrel_ids(), DeployConfig(time_law=law), _planner_now(sc, config_for(sc, time_law=law)),
                         sc.world.work_area)
        dep.start(0.0, _known_tracks(sc))
        sent = dep.tick(0.0) + dep.tick(0.1)
        assert any(c.mode == BarrelCommand.MODE_MOVE for c in sent), dep.reason
        assert {c.time_law for c in sent} == {law}
        assert {b.time_law for b in dep.plan.plan.barrels.values()} == {law}
