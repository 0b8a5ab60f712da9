"""The MOVE / TURN_IN_PLACE segments of the barrel's local controller on the simulated plant (combines rsb_barrel and
the rsb_sim harness), and the error statistics of the repeat experiment."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_barrel.command_check import command_record
from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_experiments.harness import Harness
from rsb_msgs.msg import BarrelCommand, BarrelStatus


def _move(mode, waypoint, duration=5.0, scheme="revised", use_waypoint_yaw=False):
    h = Harness([(0.0, 0.0, 0.0)], [LocalController(ControllerConfig(barrel_id=1, scheme=scheme))])
    h.run(0.1)
    cmd = command_record(1, 1, mode, (0.0, 0.0, 0.0), waypoint, duration, use_waypoint_yaw=use_waypoint_yaw)
    return h, h.controllers[0].on_command(h.t, cmd)


# Final error bound of each scheme on the ideal plant (measured: 2.1, 1.3 and 0.5 cm). The revised
# scheme has no pose feedback, so how the wheels lag on the way shows in the end point (thesis 4.3.4).
@pytest.mark.parametrize("scheme, bound", [("revised", 0.03), ("original", 0.02), ("tracking", 0.01)])
def test_move_reaches_the_target_on_the_ideal_plant(scheme, bound):
    h, v = _move(BarrelCommand.MODE_MOVE, (1.0, 1.0, 0.0), scheme=scheme)
    assert v.accepted and h.controllers[0].state == BarrelStatus.STATE_MOVING
    h.run(6.0)
    ctl = h.controllers[0]
    assert ctl.state == BarrelStatus.STATE_HOLDING
    assert math.hypot(h.plant.pose[0, 0] - 1, h.plant.pose[0, 1] - 1) < bound
    assert math.hypot(ctl.odom.x - 1, ctl.odom.y - 1) < bound
    if scheme != "original":        # the original regulates a point; its heading is free (thesis 5.2.1)
        assert math.degrees(h.plant.pose[0, 2]) == pytest.approx(63.4, abs=3.0)    # the parabola's final heading


def test_schemes_differ_only_in_execution():
    """The tracking scheme on a plant whose wheels are 5 % smaller than the controller believes: the
    dead-reckoned pose sees the same wheels, so its on-board error stays small; a revised run drifts the same
    way on-board as it does really. Shows the feedback acts on the dead-reckoned pose."""
    from rsb_sim.dynamics import OdometryErrors
    out = {}
    for scheme in ("revised", "tracking"):
        ctl = LocalController(ControllerConfig(barrel_id=1, scheme=scheme))
        h = Harness([(0.0, 0.0, 0.0)], [ctl], errors=OdometryErrors(radius_scale=-0.05))
        h.run(0.1)
        assert ctl.on_command(h.t, command_record(1, 1, BarrelCommand.MODE_MOVE, (0, 0, 0), (1.0, 1.0, 0.0), 5.0)).accepted
        h.run(6.0)
        out[scheme] = (math.hypot(ctl.odom.x - 1, ctl.odom.y - 1), math.hypot(*(h.plant.pose[0, :2] - 1)))
    assert out["tracking"][0] < 0.01 < out["revised"][0]
    assert out["tracking"][1] > 0.03                      # the real error of the smaller wheels remains


@pytest.mark.parametrize("scheme", ["revised", "original", "tracking"])
@pytest.mark.parametrize("target", [(1.0, -1.0), (-1.0, 0.8), (-0.8, -1.0), (0.0, 1.0), (0.03, -1.0)])
def test_every_quadrant_and_abeam_on_the_ideal_plant(scheme, target):
    """Targets to either side, behind, and abeam (the arc path, 1.6 m of travel and a half turn: 8 s) are reached."""
    h, v = _move(BarrelCommand.MODE_MOVE, (*target, 0.0), duration=8.0, scheme=scheme)
    assert v.accepted, v.detail
    h.run(9.0)
    assert math.hypot(*(h.plant.pose[0, :2] - target)) < 0.05


def test_order3_move_reaches_the_final_heading():
    h, v = _move(BarrelCommand.MODE_MOVE, (1.5, 0.5, math.radians(-30)), use_waypoint_yaw=True)
    assert v.accepted, v.detail
    h.run(6.0)
    assert math.hypot(*(h.plant.pose[0, :2] - (1.5, 0.5))) < 0.05
    assert math.degrees(h.plant.pose[0, 2]) == pytest.approx(-30.0, abs=3.0)


def test_turn_in_place():
    h, v = _move(BarrelCommand.MODE_TURN_IN_PLACE, (0.0, 0.0, math.pi / 2), duration=3.0)
    assert v.accepted
    h.run(4.0)
    assert h.plant.pose[0, :2] == pytest.approx((0.0, 0.0), abs=0.01)
    assert h.plant.pose[0, 2] == pytest.approx(math.pi / 2, abs=0.05)


@pytest.mark.parametrize("waypoint, yaw_given, text", [((0.0, 1.0, 0.3), True, "abeam"),
                                                       ((1.0, 0.0, math.radians(100)), True, "heading"),
                                                       ((0.0005, 0.0, 0.0), False, "1 mm")])
def test_move_without_a_path_is_rejected_without_moving(waypoint, yaw_given, text):
    h, v = _move(BarrelCommand.MODE_MOVE, waypoint, use_waypoint_yaw=yaw_given)
    assert not v.accepted and v.reason == BarrelStatus.REJECT_OUT_OF_RANGE and text in v.detail, v.detail
    h.run(2.0)
    assert h.plant.pose[0].tolist() == [0.0, 0.0, 0.0]
    assert h.controllers[0].state == BarrelStatus.STATE_IDLE


def test_error_statistics_of_known_samples():
    """error_stats recovers a known correlation, major axis and Gamma shape (the thesis's 6.2.2 figures)."""
    from scipy import stats

    from rsb_experiments.repeat_experiment import TARGET, error_stats
    rng = np.random.default_rng(0)
    n = 20000
    angle = math.radians(54.0)
    major, minor = rng.normal(0, 0.03, n), rng.normal(0, 0.008, n)
    ext = np.column_stack([major * math.cos(angle) - minor * math.sin(angle),
                           major * math.sin(angle) + minor * math.cos(angle)]) + np.array(TARGET)
    mags = stats.gamma.rvs(6.1, scale=0.042 / 6.1, size=n, random_state=1)
    onb = np.column_stack([mags, np.zeros(n)]) + np.array(TARGET)
    s = error_stats(ext, onb)
    assert s["major_axis_deg"] == pytest.approx(54.0, abs=1.0)
    cov = np.cov((ext - np.array(TARGET)).T)
    assert s["rho"] == pytest.approx(cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1]))
    assert s["onboard"]["gamma_shape"] == pytest.approx(6.1, rel=0.05)
    assert s["onboard"]["mean_m"] == pytest.approx(0.042, rel=0.02)
    assert s["final_heading_deg"] == pytest.approx(63.43, abs=0.01)
