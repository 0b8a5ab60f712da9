"""The lead's rest-to-rest trapezoid (rsb_common.lead_motion): its duration and its position over time."""
from __future__ import annotations

import numpy as np
import pytest

from rsb_common.lead_motion import profile_position, profile_time


@pytest.mark.parametrize("d", [0.0, 0.5, 2.0, 8.0, 20.0, 250.0])
def test_position_runs_from_rest_to_rest_within_the_limits(d):
    v, a = 2.0, 0.5
    T = profile_time(d, v, a)
    t = np.linspace(0.0, T, 4001)
    s = profile_position(t, d, v, a)
    assert s[0] == 0.0 and s[-1] == pytest.approx(d, abs=1e-12)
    assert profile_position(T + 5.0, d, v, a) == pytest.approx(d) and profile_position(-1.0, d, v, a) == 0.0
    if d > 0:
        speed = np.diff(s) / np.diff(t)
        assert speed.min() >= -1e-9 and speed.max() <= v * (1 + 1e-9)
        accel = np.diff(speed) / np.diff(t)[1:]
        assert np.abs(accel).max() <= a * (1 + 1e-6) + 1e-6          # no jump in speed: continuous at the corners
        assert speed[0] < 0.01 and speed[-1] < 0.01                   # from rest, to rest


def test_a_long_drive_cruises_at_max_speed():
    s = profile_position(np.array([5.0, 6.0]), 100.0, 2.0, 0.5)      # accelerating until 4 s
    assert s[1] - s[0] == pytest.approx(2.0)
