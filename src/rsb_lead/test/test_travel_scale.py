"""The travel scale (rsb_lead/travel_scale.py): a barrel's true travel over its dead-reckoned travel."""
import math

import numpy as np
import pytest

from rsb_lead.travel_scale import MAX_STRETCH, TravelScale


def test_a_creeping_barrel_is_measured_from_its_period_samples_and_its_waypoints_are_stretched():
    rng = np.random.default_rng(3)
    ts, r = TravelScale(), 0.835                      # creep -16.5 %: it covers 0.835 m per metre it believes
    odom, fix = np.zeros(2), np.array([3.0, -4.0])
    ts.sample(fix, odom)
    for step in ([1.0, 0.2], [1.8, 0.1], [1.5, -0.3]):
        odom = odom + step
        fix = fix + r * np.array(step)
        ts.sample(fix + rng.normal(0, 0.005, 2), odom)   # the laser's ~5 mm
    assert ts.pairs == 3 and ts.scale == pytest.approx(r, abs=0.01)
    measured, want = (2.0, 1.0, 0.0), (3.0, 1.0)
    assert ts.waypoint(measured, want) == pytest.approx((2.0 + MAX_STRETCH, 1.0))   # 1/0.835 = 1.2: capped
    slight = TravelScale()
    assert slight.step(0.95, 1.0)
    x, y = slight.waypoint(measured, want)
    assert (x, y) == pytest.approx((2.0 + 1.0 / 0.95, 1.0))
    assert 2.0 + slight.scale * (x - 2.0) == pytest.approx(3.0)     # where the barrel really ends
    long = TravelScale()
    assert long.step(1.1, 1.0) and long.waypoint(measured, want) == pytest.approx((2.0 + 1 / 1.1, 1.0))


def test_short_and_implausible_steps_do_not_count():
    ts = TravelScale()
    assert ts.scale == 1.0                                     # nothing measured: no correction
    ts.sample((0.0, 0.0), (0.0, 0.0))
    ts.sample((0.05, 0.0), (0.05, 0.0))                        # barely moved: the older sample stays the start
    ts.sample((0.3, 0.0), (0.3, 0.0))
    assert ts.pairs == 1 and ts.scale == pytest.approx(1.0)
    ts.sample((5.3, 0.0), (0.6, 0.0))                          # odometry reset, or a mix-up: 16x is no barrel
    assert ts.pairs == 1
    assert not ts.step(0.1, 0.12) and ts.step(0.14, 0.15, min_step=0.09)   # a nudge counts above its own minimum
    assert ts.pairs == 2 and math.isfinite(ts.scale)
    ts.sample(None, (1.0, 1.0))                                # no fix: ignored
    assert ts.pairs == 2

