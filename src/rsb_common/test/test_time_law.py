"""The segment time laws (rsb_common.time_law): boundary conditions, the thesis's cubic (eq. 4-8), the trapezoid."""
from __future__ import annotations

import numpy as np
import pytest

from rsb_common import time_law

LAWS = sorted(time_law.NAMES)


@pytest.mark.parametrize("law", LAWS, ids=[time_law.NAMES[v] for v in LAWS])
def test_laws_start_and_end_at_rest_and_reach_the_end(law):
    tau = np.linspace(0.0, 1.0, 100_001)
    f = time_law.fraction(law, tau)
    v = np.gradient(f, tau)
    assert f[0] == 0.0 and f[-1] == pytest.approx(1.0, abs=1e-12)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3                   # at rest at both ends
    assert np.all(np.diff(f) >= -1e-15)                             # never backwards
    assert v.max() == pytest.approx(time_law.peak_factor(law), rel=1e-3)
    assert time_law.fraction(law, [-1.0, 2.0]).tolist() == [0.0, 1.0]   # clipped outside the segment


def test_the_cubic_is_eq_4_8_and_the_trapezoid_cruises_at_1_11_times_the_mean():
    tau = np.array([0.05, 0.25, 0.5, 0.9])
    assert time_law.fraction(time_law.CUBIC, tau) == pytest.approx(3 * tau**2 - 2 * tau**3)
    f = time_law.ACCEL_FRACTION
    t = np.array([0.0, f / 2, f, 0.5, 1.0 - f, 1.0])
    assert time_law.fraction(time_law.TRAPEZOID, t) == pytest.approx(
        [0.0, f / (8 * (1 - f)), f / (2 * (1 - f)), 0.5, 1.0 - f / (2 * (1 - f)), 1.0])
    assert time_law.peak_factor(time_law.TRAPEZOID) == pytest.approx(1.0 / 0.9)


def test_unknown_law_is_a_clear_error():
    with pytest.raises(ValueError, match="time law 5 unknown"):
        time_law.fraction(5, 0.5)
    with pytest.raises(ValueError, match="time law must be one of cubic, trapezoid, got 'linear'"):
        time_law.law_from_name("linear")
    assert time_law.law_from_name("trapezoid") == time_law.TRAPEZOID
