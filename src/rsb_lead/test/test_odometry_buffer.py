"""The lead pairs each laser fix with the barrel's odometry of the same instant (rsb_common/odometry_buffer.py), so
the heading it sends is the barrel's at the scan although the odometry crosses the radio 0.1-0.5 s late."""
import math

import numpy as np
import pytest

from rsb_common.odometry_buffer import OdometryBuffer
from rsb_lead.deployment import CORRECT, Deployment
from rsb_lead.localization.circle_fit import Detection


def test_the_buffer_interpolates_carries_by_its_twist_for_a_bounded_time_and_refuses_reordered_poses():
    b = OdometryBuffer(horizon_s=1.0, max_extrapolation_s=0.5)
    assert b.at(3.0) is None and b.newest is None
    assert b.add(1.0, (0.0, 0.0, math.pi - 0.1), (1.0, 0.2))
    assert b.add(1.1, (0.1, 0.0, -math.pi + 0.1), (1.0, 0.2))          # across +-pi
    assert b.at(1.05) == pytest.approx((0.05, 0.0, math.pi))           # the short way round, not through 0
    assert b.covers(1.05, 0.11) and b.covers(1.1, 0.0) and not b.covers(1.05, 0.05) and not b.covers(1.2, 1.0)
    assert b.at(0.5) == pytest.approx((0.0, 0.0, math.pi - 0.1))       # before the history: its oldest pose
    x, y, yaw = b.at(1.4)                                              # 0.3 s past the newest, on an arc
    assert yaw == pytest.approx(-math.pi + 0.1 + 0.06)
    assert math.hypot(x - 0.1, y) == pytest.approx(0.3, abs=1e-3)
    assert b.at(5.0) == pytest.approx(b.at(1.6))                       # carried for 0.5 s at most
    assert not b.add(1.05, (9.0, 9.0, 0.0)) and not b.add(1.1, (9.0, 9.0, 0.0))   # reordered, or a repeat
    assert b.newest[0] == 1.1
    for k in range(2, 40):
        b.add(1.0 + 0.1 * k, (0.1 * k, 0.0, 0.0))
    assert len(b) <= 12 and b.newest[0] == pytest.approx(4.9)          # the horizon: 1 s and the pose before it
    with pytest.raises(ValueError, match="finite"):
        b.add(9.0, (math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="horizon_s"):
        OdometryBuffer(horizon_s=0.0)


def _detection(x, y):
    return Detection(x=x, y=y, beams=20, residual=0.002, sigma=0.004, radius_free=0.3, radius_sigma=0.01,
                     first_beam=0, last_beam=19)


def _drive(w_of_t, v_of_t, lag, t_end, scan_rate=37.5, odom_rate=10.0, seed=0):
    """One barrel driven by (v(t), w(t)) from the origin heading 0; the lead sees every scan at once and the
    odometry (exact, in the barrel's own frame turned by 0.7 rad) `lag` s late. Returns the sent heading at each scan
    after 2 s, and the true one at the instant it is of (the barrel carries it on from there)."""
    rng = np.random.default_rng(seed)
    dep = Deployment([1])
    dep.phase = CORRECT
    tr = dep.tracks[1]
    dt = 1e-3
    n = int(round(t_end / dt))
    pose = np.zeros((n + 1, 3))
    for k in range(n):
        v, w = v_of_t(k * dt), w_of_t(k * dt)
        th = pose[k, 2]
        pose[k + 1] = pose[k] + (v * math.cos(th + 0.5 * w * dt) * dt, v * math.sin(th + 0.5 * w * dt) * dt, w * dt)
    off = 0.7                                                   # the odometry's frame is the barrel's start, turned

    def odom(k):
        c, s = math.cos(off), math.sin(off)
        x, y, th = pose[k]
        return (c * x - s * y, s * x + c * y, th + off)

    tr.fix, tr.fix_time = (0.0, 0.0), 0.0
    tr.heading.heading, tr.heading.variance = 0.0, (0.005 / 0.15) ** 2 * 2
    tr.heading.update((0.0, 0.0), odom(0)[2])
    tr.odom_history.add(0.0, odom(0))
    next_scan, next_odom, pending, out = 1 / scan_rate, 1 / odom_rate, [], []
    for k in range(1, n + 1):
        t = k * dt
        if t >= next_odom - 1e-9:
            next_odom += 1 / odom_rate
            pending.append((t + lag, k))
        while pending and pending[0][0] <= t + 1e-9:
            _, j = pending.pop(0)
            dep.on_odom(1, odom(j), j * dt, (v_of_t(j * dt), w_of_t(j * dt)))
        if t >= next_scan - 1e-9:
            next_scan += 1 / scan_rate
            dep.on_scan(t, [_detection(*(pose[k, :2] + rng.normal(0, 0.005, 2)))])
            if t > 2.0:
                (x, y, yaw), when = dep._measured(1)
                assert t - lag - 0.1 - 1e-9 <= when <= t + 1e-9        # of the newest odometry at the latest
                true = pose[round(when / dt)]
                out.append((yaw, true[2], math.hypot(x - true[0], y - true[1])))
    return np.array(out)


def _errors_deg(out):
    return np.degrees(np.abs(np.remainder(out[:, 0] - out[:, 1] + np.pi, 2 * np.pi) - np.pi))


@pytest.mark.parametrize("lag", [0.0, 0.2, 0.3, 0.4])     # 0.4: the newest pose up to 0.5 s old (MAX_ODOM_LAG)
def test_on_an_arc_the_heading_sent_is_the_barrels_at_the_scan(lag):
    """0.5 rad/s at 0.35 m/s; within the chords' own noise at any lag. Carrying a chord-fused heading over the odometry's whole age counted the turn twice:
    8.4 deg off at 0.3 s, the failure of a lossy-radio run (81 deg sent against a true 72)."""
    out = _drive(lambda t: 0.5, lambda t: 0.35, lag, 6.0)
    err = _errors_deg(out)
    on_time = _errors_deg(_drive(lambda t: 0.5, lambda t: 0.35, 0.0, 6.0))     # the chords' own noise (5-mm fixes)
    assert err.max() < 2.5 and np.median(err) < np.median(on_time) + 0.3, (lag, err.max(), np.median(err))
    assert out[:, 2].max() < 0.02, out[:, 2].max()         # the fix of that instant: its own noise (5 mm a side)


@pytest.mark.parametrize("lag", [0.2, 0.4])
def test_turning_in_place_the_heading_sent_follows_the_late_odometry_to_the_scan(lag):
    """1.1 rad/s in place: no chord, the heading follows the odometry alone (before, 20 deg old at 0.3 s)."""
    err = _errors_deg(_drive(lambda t: 1.1, lambda t: 0.0, lag, 5.0))
    assert err.max() < 1.0, (lag, err.max())                      # no chord, no chord noise


@pytest.mark.parametrize("v", [0.35, 0.0])
def test_when_a_turn_starts_or_ends_the_heading_sent_is_no_forecast(v):
    """A step in the turn rate the lead cannot know until the odometry of that instant arrives. The pose sent is of the
    newest odometry's instant, never carried past it by an old twist: a turn that ends is not forecast on (before, up
    to w * lag: 24 deg sent against a barrel that had stopped turning, 45 % loss, 0.3 s). On the move the chords'
    noise remain, the same as with no lag (each fix waits for the odometry of its instant); turning in place, none."""
    lag, w = 0.3, 1.1
    out = _drive(lambda t: w if 3.0 <= t < 4.5 else 0.0, lambda t: v, lag, 7.0)
    on_time = _errors_deg(_drive(lambda t: w if 3.0 <= t < 4.5 else 0.0, lambda t: v, 0.0, 7.0))
    err = _errors_deg(out)
    assert err.max() < (3.0 if v else 0.5) and err.max() <= on_time.max() + 0.3, (err.max(), on_time.max())
    assert np.median(err) <= np.median(on_time) + 0.3
    assert out[:, 2].max() < 0.02, out[:, 2].max()


def test_an_unseen_barrel_is_carried_by_its_odometry_beyond_its_last_fix():
    dep = Deployment([1])
    tr = dep.tracks[1]
    tr.fix, tr.fix_time = (2.0, 1.0), 10.0
    tr.heading.heading = 0.5
    tr.heading.update((2.0, 1.0), 0.0)                            # odometry yaw 0 is map heading 0.5
    dep.on_odom(1, (0.0, 0.0, 0.0), 10.0, (0.4, 0.0))
    dep.on_odom(1, (0.4, 0.0, 0.0), 11.0, (0.4, 0.0))
    dep._scan_time = 11.5                                          # no fix since 10.0; odometry 0.5 s old
    (x, y, yaw), when = dep._measured(1)
    assert yaw == pytest.approx(0.5) and when == 11.0              # of the newest odometry: the barrel carries it on
    assert (x, y) == pytest.approx((2.0 + 0.4 * math.cos(0.5), 1.0 + 0.4 * math.sin(0.5)))
    dep._scan_time = 10.5                                          # a scan before the newest odometry: of the scan
    assert dep._measured(1)[1] == 10.5
    assert dep._measured(1)[0][:2] == pytest.approx((2.0 + 0.2 * math.cos(0.5), 1.0 + 0.2 * math.sin(0.5)))
    tr.fix_time = 12.0                                             # a fix past the newest odometry by 1 s: of the fix,
    dep._scan_time = 12.0                                          # carried by the newest twist for MAX_ODOM_LAG
    assert dep._measured(1) == (pytest.approx((2.0, 1.0, 0.5)), 12.0)
