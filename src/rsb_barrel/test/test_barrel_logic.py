"""ROS-free barrel modules: command acceptance, heartbeat watchdog, wheel PID, dead reckoning."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_barrel import command_check as cc
from rsb_barrel.dead_reckoning import DeadReckoning
from rsb_barrel.heartbeat import BOOT, CAUSE_RUN_DISABLED, CAUSE_TIMEOUT, ENABLED, TRIPPED, HeartbeatWatchdog
from rsb_barrel.pid import WheelPID
from rsb_common.integrity import seal_command
from rsb_msgs.msg import BarrelCommand, BarrelStatus


def cmd(**kw):
    """A valid MOVE to (1, 1), with fields overridden by kw ('waypoint.x': ...), sealed after the changes."""
    c = cc.command_record(1, 5, BarrelCommand.MODE_MOVE, (0.0, 0.0, 0.0), (1.0, 1.0, 0.0), 5.0, stamp=(1, 0))
    for k, v in kw.items():
        obj, _, attr = k.rpartition(".")
        setattr(getattr(c, obj) if obj else c, attr, v)
    return seal_command(c)


def verdict(c, last=4, enabled=True, **kw):
    return cc.check_command(c, 1, last, enabled, cc.CommandLimits(**kw))


# -- command acceptance ---------------------------------------------------------------------

def test_valid_command_accepted():
    assert verdict(cmd()) == cc.Verdict(True)


def test_tampered_command_rejected_for_integrity():
    c = cmd()
    c.waypoint.x = 1.01          # changed after sealing
    v = verdict(c)
    assert (v.accepted, v.reason) == (False, BarrelStatus.REJECT_INTEGRITY)


@pytest.mark.parametrize("kw,reason,text", [
    ({"barrel_id": 2}, BarrelStatus.REJECT_WRONG_ID, "addressed to barrel 2"),
    ({"seq": 4}, BarrelStatus.REJECT_DUPLICATE_SEQ, "already accepted"),
    ({"seq": 3}, BarrelStatus.REJECT_STALE_SEQ, "older than last accepted 4"),
    ({"waypoint.x": math.nan}, BarrelStatus.REJECT_NOT_FINITE, "waypoint.x"),
    ({"measured_pose.yaw": math.inf}, BarrelStatus.REJECT_NOT_FINITE, "measured_pose.yaw"),
    ({"duration": -math.inf}, BarrelStatus.REJECT_NOT_FINITE, "duration"),
    ({"mode": 9}, BarrelStatus.REJECT_OUT_OF_RANGE, "mode 9 unknown"),
    ({"time_law": 2}, BarrelStatus.REJECT_OUT_OF_RANGE, "time_law 2 unknown (known: 0 cubic, 1 trapezoid)"),
    ({"duration": 0.0}, BarrelStatus.REJECT_OUT_OF_RANGE, "duration 0 s outside"),
    ({"duration": 61.0}, BarrelStatus.REJECT_OUT_OF_RANGE, "duration 61 s outside"),
    ({"waypoint.x": 3.0, "waypoint.y": 3.0}, BarrelStatus.REJECT_OUT_OF_RANGE, "4.24 m away"),
    ({"measured_pose.x": 2e4, "waypoint.x": 2e4}, BarrelStatus.REJECT_OUT_OF_RANGE, "measured_pose.x, waypoint.x beyond"),
    ({"mode": BarrelCommand.MODE_HOLD, "duration": -1.0}, BarrelStatus.REJECT_OUT_OF_RANGE, "negative"),
])
def test_bad_commands_rejected_with_reason(kw, reason, text):
    v = verdict(cmd(**kw))
    assert not v.accepted and v.reason == reason and text in v.detail, v


def test_motion_needs_run_enable_but_stop_and_hold_do_not():
    assert verdict(cmd(), enabled=False).reason == BarrelStatus.REJECT_NOT_ENABLED
    assert verdict(cmd(mode=BarrelCommand.MODE_TURN_IN_PLACE), enabled=False).reason == BarrelStatus.REJECT_NOT_ENABLED
    assert verdict(cmd(mode=BarrelCommand.MODE_STOP), enabled=False).accepted
    assert verdict(cmd(mode=BarrelCommand.MODE_HOLD), enabled=False).accepted


def test_unsupported_mode_rejected():
    v = verdict(cmd(), supported_modes=frozenset({BarrelCommand.MODE_STOP, BarrelCommand.MODE_HOLD}))
    assert v.reason == BarrelStatus.REJECT_OUT_OF_RANGE and "MOVE not supported" in v.detail


def test_first_command_after_boot_is_accepted_from_seq_1():
    assert cc.check_command(cmd(seq=1), 1, 0, True).accepted
    assert cc.check_command(cmd(seq=0), 1, 0, True).reason == BarrelStatus.REJECT_DUPLICATE_SEQ


# -- heartbeat watchdog ----------------------------------------------------------------------

def test_boot_enable_timeout_latch_and_rearm():
    w = HeartbeatWatchdog(0.5)
    assert w.state == BOOT and not w.check(0.0)
    assert w.feed(0.1, 1, True, True) and w.check(0.2) and w.state == ENABLED
    assert w.check(0.6)                       # 0.5 s after the last heartbeat: still fine
    assert not w.check(0.61)                  # timeout
    assert (w.state, w.cause) == (TRIPPED, CAUSE_TIMEOUT)
    w.feed(0.7, 2, True, True)                # heartbeats come back: still latched
    assert not w.check(0.7)
    w.feed(0.8, 3, False, True)               # lead re-arms: off ...
    assert not w.check(0.8)
    w.feed(0.9, 4, True, True)                # ... then on
    assert w.check(0.9) and w.state == ENABLED
    assert w.arm_count == 2                   # boot enable + the re-arm


def test_run_enable_off_trips_and_rising_edge_clears():
    w = HeartbeatWatchdog(0.5)
    w.feed(0.0, 1, True, True)
    w.feed(0.1, 2, False, True)
    assert (w.state, w.cause) == (TRIPPED, CAUSE_RUN_DISABLED) and not w.check(0.1)
    w.feed(0.2, 3, True, True)
    assert w.check(0.2)


def test_corrupt_and_repeated_heartbeats_do_not_count():
    w = HeartbeatWatchdog(0.5)
    w.feed(0.0, 1, True, True)
    assert not w.feed(0.3, 1, True, True)     # same counter: a repeat
    assert not w.feed(0.4, 2, True, False)    # CRC failed
    assert not w.check(0.51) and w.rejected == 2


def test_invalid_timeout():
    with pytest.raises(ValueError, match="timeout"):
        HeartbeatWatchdog(0.0)


# -- PID --------------------------------------------------------------------------------------

def test_pid_proportional_then_derivative_per_second():
    pid = WheelPID(20.0, 0.0, 5.0, 0.05, form="per_second")
    assert pid.update([0.5, -0.5], [0.0, 0.0]).tolist() == [10, -10]          # 20*0.5
    # ch 0: error 0.5 -> 0.25: P 5 + D 5*(-0.25/0.05) = -20 -> clipped to -15
    # ch 1: error -0.5 -> 0:   P 0 + D 5*(0.5/0.05) = 50 -> clipped to 15
    assert pid.update([0.5, 0.0], [0.25, 0.0]).tolist() == [-15, 15]
    # ch 0: error 0.25 -> 0.24: P 4.8 + D 5*(-0.01/0.05) = 3.8 -> 4
    assert pid.update([0.5, 0.0], [0.26, 0.0]).tolist() == [4, 0]


def test_pid_per_cycle_form():
    """Default form: Kd times the change over one cycle, Ki times the sum of the errors."""
    pid = WheelPID(20.0, 0.8, 5.0, 0.05)
    assert pid.form == "per_cycle"
    assert pid.update([0.5, -0.5], [0.0, 0.0]).tolist() == [10, -10]           # P 10 + I 0.4 + D 0 (first)
    # ch 0: error 0.5 -> 0.25: P 5 + I 0.8*0.75 + D 5*(-0.25) = 4.35 -> 4
    # ch 1: error -0.5 -> 0:   P 0 + I 0.8*(-0.5) + D 5*0.5 = 2.1 -> 2
    assert pid.update([0.5, 0.0], [0.25, 0.0]).tolist() == [4, 2]
    with pytest.raises(ValueError, match="form"):
        WheelPID(form="per_minute")


def test_pid_deadband_holds_at_rest():
    pid = WheelPID(20.0, 0.8, 5.0, 0.05)
    pid.update([0.2, 0.2], [0.0, 0.0])
    assert pid.update([0.04, 0.2], [0.0, 0.0], deadband=0.05).tolist()[0] == 0 and pid.integral[0] == 0.0


def test_pid_output_rounded_and_clipped_to_h_bridge():
    pid = WheelPID(20.0, 0.8, 5.0, 0.05)
    out = pid.update([100.0, -100.0], [0.0, 0.0])
    assert out.tolist() == [15, -15] and out.dtype.kind == "i"
    pid = WheelPID(1.0, 0.0, 0.0, 0.05)
    assert pid.update([2.4, 2.6], [0.0, 0.0]).tolist() == [2, 3]


def test_pid_anti_windup_holds_integrator_in_saturation():
    pid = WheelPID(20.0, 0.8, 0.0, 0.05, form="per_second")
    for _ in range(200):                      # 10 s saturated
        pid.update([10.0, 0.1], [0.0, 0.0])
    assert pid.integral[0] == pytest.approx(0.0)            # saturated: no wind-up
    assert pid.integral[1] == pytest.approx(200 * 0.1 * 0.05)  # unsaturated channel integrates
    # Without anti-windup the integral of channel 0 would be 100 rad*s and keep the motor saturated
    # long after the error reverses; here the output follows the error at once.
    assert pid.update([-0.2, 0.1], [0.0, 0.0])[0] == -4


# -- dead reckoning ---------------------------------------------------------------------------

@pytest.mark.parametrize("radius", [0.5, 1.0, -2.0, 5.0])
def test_dead_reckoning_follows_exact_arc(radius):
    r, D = 0.1, 0.4
    dr = DeadReckoning(r, D, (1.0, 2.0, 0.3))
    turn = math.pi / 2 * np.sign(radius)      # quarter circle of the given signed radius (left > 0)
    arc = abs(radius) * abs(turn)
    # wheel arc lengths of a circle of radius R: (R -+ D/2) * turn
    tl, tr = (radius - D / 2) * turn / r, (radius + D / 2) * turn / r
    dr.update(0.0, 0.0)
    for k in range(1, 201):
        dr.update(tl * k / 200, tr * k / 200)
    cx, cy = 1.0 - radius * math.sin(0.3), 2.0 + radius * math.cos(0.3)   # circle centre
    yaw_end = 0.3 + turn
    ex, ey = cx + radius * math.sin(yaw_end), cy - radius * math.cos(yaw_end)
    assert dr.x == pytest.approx(ex, abs=1e-9) and dr.y == pytest.approx(ey, abs=1e-9)
    assert dr.yaw == pytest.approx(math.atan2(math.sin(yaw_end), math.cos(yaw_end)), abs=1e-12)
    assert arc > 0


def test_dead_reckoning_straight_and_turn_in_place():
    dr = DeadReckoning(0.1, 0.4)
    dr.update(0.0, 0.0)
    dr.update(10.0, 10.0)                     # 1 m straight along +x
    assert dr.pose == pytest.approx((1.0, 0.0, 0.0))
    dr.update(10.0 - math.pi, 10.0 + math.pi)  # in place: dpsi = 0.1*2pi/0.4 = pi/2
    assert dr.pose == pytest.approx((1.0, 0.0, math.pi / 2))


def test_dead_reckoning_reset_keeps_wheel_history():
    dr = DeadReckoning(0.1, 0.4)
    dr.update(5.0, 5.0)
    dr.reset((3.0, 4.0, 0.0))
    dr.update(6.0, 6.0)                       # only the 1 rad increment since the reset counts
    assert dr.pose == pytest.approx((3.1, 4.0, 0.0))


# -- inverse dead reckoning (eq. 4-16) ----------------------------------------------------------

ROUND_TRIP_MOTIONS = [(0.3, 0.1), (-0.3, 0.1), (-0.2, -0.4), (0.5, -0.05),      # the four quadrants
                      (0.0, 0.7), (0.0, -0.7), (1.5, 0.0), (-1.5, 0.0),         # the axes
                      (2.5, 3.0), (-4.0, 1.0), (0.05, -2.0), (-1e-12, 1.0),     # large, and near abeam
                      (1e-7, 3e-8), (-2e-9, -5e-10)]                            # tiny


@pytest.mark.parametrize("dx,dy", ROUND_TRIP_MOTIONS)
@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), (1.0, -2.0, 2.5)])
def test_inverse_increments_round_trip(dx, dy, start):
    """DeadReckoning.update(inverse_increments(dx, dy)) moves the robot by exactly (dx, dy) in {R} (eq. 4-15 rotates it)."""
    from rsb_barrel.dead_reckoning import inverse_increments
    r, D = 0.1, 0.4
    d_l, d_r = inverse_increments(dx, dy, r, D)
    dr = DeadReckoning(r, D, start)
    dr.update(3.0, -1.0)
    dr.update(3.0 + d_l, -1.0 + d_r)
    x0, y0, yaw = start
    c, s = math.cos(yaw), math.sin(yaw)
    rx, ry = c * (dr.x - x0) + s * (dr.y - y0), -s * (dr.x - x0) + c * (dr.y - y0)
    assert rx == pytest.approx(dx, abs=1e-12) and ry == pytest.approx(dy, abs=1e-12)
    half = math.pi / 2 if dx == 0 else math.atan(dy / dx)          # yaw change is twice the chord angle
    assert math.remainder(dr.yaw - yaw - 2 * half, math.tau) == pytest.approx(0.0, abs=1e-12)
    assert (d_l + d_r) * dx >= 0                                    # dx < 0: the wheels turn backwards


def test_inverse_increments_zero_straight_and_abeam():
    from rsb_barrel.dead_reckoning import inverse_increments

    assert inverse_increments(0.0, 0.0, 0.1, 0.4) == (0.0, 0.0)
    assert inverse_increments(1.0, 0.0, 0.1, 0.4) == pytest.approx((10.0, 10.0))
    assert inverse_increments(-1.0, 0.0, 0.1, 0.4) == pytest.approx((-10.0, -10.0))
    # abeam: chord angle +90 deg, a semicircle of radius 0.5 m to the left (forwards) or the right (backwards)
    arc = math.pi / 2                                # centre's arc length for dy = +-1 m
    assert inverse_increments(0.0, 1.0, 0.1, 0.4) == pytest.approx(((arc - 0.4 * arc) / 0.1, (arc + 0.4 * arc) / 0.1))
    assert inverse_increments(0.0, -1.0, 0.1, 0.4) == pytest.approx(((-arc - 0.4 * arc) / 0.1, (-arc + 0.4 * arc) / 0.1))


def test_inverse_increments_is_the_thesis_formula_for_small_motions():
    """First quadrant, small motion: (sqrt(dx^2 + dy^2) -+ D atan(dy/dx)) / r of eq. 4-16, to second order in the angle."""
    from rsb_barrel.dead_reckoning import inverse_increments

    r, D = 0.1, 0.4
    for dx, dy in [(0.01, 0.0005), (0.02, 0.001), (0.005, 0.0)]:
        half = math.atan(dy / dx)
        thesis = ((math.hypot(dx, dy) - D * half) / r, (math.hypot(dx, dy) + D * half) / r)
        got = inverse_increments(dx, dy, r, D)
        assert got[1] - got[0] == pytest.approx(thesis[1] - thesis[0], rel=1e-14, abs=1e-15)   # the turn: same
        # the travel: the exact arc is longer than the thesis's chord by the factor a / sin(a) ~ 1 + a^2 / 6
        assert sum(got) / sum(thesis) - 1.0 == pytest.approx(half**2 / 6, rel=0.01, abs=1e-15)


def test_inverse_increments_invalid():
    from rsb_barrel.dead_reckoning import inverse_increments

    with pytest.raises(ValueError, match="must be > 0"):
        inverse_increments(1.0, 0.0, 0.0, 0.4)
    with pytest.raises(ValueError, match="not finite"):
        inverse_increments(math.nan, 0.0, 0.1, 0.4)


@pytest.mark.parametrize("v, w", [(0.3, 0.0), (0.3, 1.1), (-0.2, -0.6), (0.0, 1.2)])
def test_odometry_twist_inverts_dead_reckoning(v, w):
    """A robot driven at (v, omega) for 0.1 s by wheel increments: odometry_twist of the poses before and after gives
    (v, omega) back, forwards, backwards and turning in place."""
    from rsb_barrel.dead_reckoning import odometry_twist
    r, D, dt = 0.1, 0.4, 0.1
    dr = DeadReckoning(r, D, pose=(1.0, 2.0, 0.7))
    dr.update(0.0, 0.0)
    before = dr.pose
    ds, dpsi = v * dt, w * dt
    dr.update((ds - 0.5 * D * dpsi) / r, (ds + 0.5 * D * dpsi) / r)
    assert odometry_twist(before, dr.pose, dt) == pytest.approx((v, w), abs=1e-9)
    with pytest.raises(ValueError, match="dt must be > 0"):
        odometry_twist(before, dr.pose, 0.0)
