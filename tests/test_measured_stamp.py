"""The lead's measured pose is of its measured_stamp, and the barrel carries it to the command's arrival by its own
odometry (BarrelCommand.measured_stamp): the radio's delay and the lead's resends cost no heading error."""
from __future__ import annotations

import math

import pytest

from rsb_barrel.command_check import command_record
from rsb_barrel.local_controller import MEASUREMENT_HORIZON, ControllerConfig, LocalController
from rsb_experiments.harness import Harness
from rsb_msgs.msg import BarrelCommand, BarrelStatus


def _turning():
    """One barrel turning in place at about 1 rad/s, 1 s into a 3-s turn of 3 rad."""
    h = Harness([(2.0, -1.0, 0.3)], [LocalController(ControllerConfig(barrel_id=1))])
    h.run(0.1)
    turn = command_record(1, 1, BarrelCommand.MODE_TURN_IN_PLACE, (2.0, -1.0, 0.3), (2.0, -1.0, 3.3), 3.0)
    assert h.controllers[0].on_command(h.t, turn).accepted
    h.run(1.0)
    return h


def _yaw_error(ctl, truth) -> float:
    return abs(math.degrees(math.remainder(ctl.odom.pose[2] - truth[2], 2 * math.pi)))


def _run_logged(h, duration) -> dict:
    """Run, and the plant's pose at each control tick (the instant of that tick's encoder reading)."""
    log = {}
    h.run(duration, each_period=lambda hh: log.__setitem__(round(hh.t, 6), tuple(hh.plant.pose[0])))
    return log


@pytest.mark.parametrize("delay", [0.2, 0.5, 2.0])
def test_a_late_measured_pose_is_carried_to_the_arrival_by_the_barrels_odometry(delay):
    h = _turning()
    t_meas, truth_then = h.t, tuple(h.plant.pose[0])    # the pose at the next tick's reading
    log = _run_logged(h, delay)                         # the radio's delay, or the lead's resends
    ctl = h.controllers[0]
    hold = command_record(1, 2, BarrelCommand.MODE_HOLD, truth_then, measured_stamp=t_meas)
    v = ctl.on_command(h.t, hold)
    truth_now = log[round(ctl.wheels_time, 6)]          # the newest odometry's instant: the pose is carried to it
    turned = abs(math.degrees(math.remainder(truth_now[2] - truth_then[2], 2 * math.pi)))
    assert turned > 40 * (delay - 0.05)                 # it kept turning: the pose of t_meas is stale by that much
    assert v.accepted and ctl.fault_flags == 0, v
    assert _yaw_error(ctl, truth_now) < 0.2 and math.dist(ctl.odom.pose[:2], truth_now[:2]) < 0.002
    # unstamped, the same pose is taken as of now: the whole turn since is an error
    h2 = _turning()
    h2.run(delay)
    assert h2.controllers[0].on_command(h2.t, command_record(1, 2, BarrelCommand.MODE_HOLD, truth_then)).accepted
    assert _yaw_error(h2.controllers[0], truth_now) == pytest.approx(turned, abs=0.5)


@pytest.mark.parametrize("offset,text", [(0.2, "after the command's arrival"),
                                         (-(MEASUREMENT_HORIZON + 1.0), "older than the")])
def test_a_measured_stamp_in_the_future_or_before_the_odometry_kept_is_refused_and_moves_nothing(offset, text):
    h = _turning()
    h.run(MEASUREMENT_HORIZON)                          # the turn is over: the barrel holds its end
    ctl = h.controllers[0]
    before, odom, segment = h.plant.pose.copy(), ctl.odom.pose, ctl.segment
    move = command_record(1, 2, BarrelCommand.MODE_MOVE, tuple(before[0]), (3.0, -1.0, 0.0), 5.0,
                          measured_stamp=h.t + offset)
    v = ctl.on_command(h.t, move)
    assert not v.accepted and v.reason == BarrelStatus.REJECT_OUT_OF_RANGE and text in v.detail, v
    assert ctl.last_accepted_seq == 1 and ctl.odom.pose == odom and ctl.segment is segment
    h.run(1.0)                                          # it holds the turn's end (the PID's hunt: under 0.5 deg)
    assert ctl.state == BarrelStatus.STATE_HOLDING and ctl.segment is segment
    assert math.dist(h.plant.pose[0, :2], before[0, :2]) < 1e-3 and abs(h.plant.pose[0, 2] - before[0, 2]) < 0.01
