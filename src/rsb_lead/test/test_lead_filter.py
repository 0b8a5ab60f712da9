"""The lead's pose filter while it drives (rsb_lead.localization.lead_filter): a constant-velocity Kalman filter per
axis over its pose fixes, with its base's wheel speed and gyro as rate measurements."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_lead.localization.lead_filter import LeadPoseFilter

RTK = np.diag([0.02 ** 2, 0.02 ** 2, math.radians(0.1) ** 2])


def drive(filt, speed, seconds, rng, twist_sigma=None, x0=0.0, rate=10.0):
    """Fixes of a lead at constant speed along +x at `rate` Hz; returns the errors of pose_at half a period later."""
    errs = []
    for k in range(int(seconds * rate)):
        t = k / rate
        x = x0 + speed * t
        z = (x + 0.02 * rng.standard_normal(), 1.0 + 0.02 * rng.standard_normal(),
             math.radians(0.1) * rng.standard_normal())
        filt.update(t, z, RTK)
        if twist_sigma is not None:
            filt.update_rates(t, (speed + twist_sigma[0] * rng.standard_normal(), math.nan,
                                  twist_sigma[1] * rng.standard_normal()),
                              (twist_sigma[0] ** 2, math.nan, twist_sigma[1] ** 2))
        t_scan = t + 0.5 / rate
        p = filt.pose_at(t_scan)
        errs.append((p[0] - (x0 + speed * t_scan), p[1] - 1.0, p[2]))
    return np.array(errs)


def test_it_follows_a_lead_at_speed_between_its_fixes():
    """At 2 m/s a fix is 5 cm old half a period later; the filter's prediction to then is within the fix's noise."""
    rng = np.random.default_rng(1)
    f = LeadPoseFilter((0.5, 0.02, 0.005))
    e = drive(f, 2.0, 30.0, rng)[50:]
    assert np.sqrt(np.mean(e[:, 0] ** 2)) < 0.02           # not the 5 cm the newest fix is behind
    assert abs(np.mean(e[:, 0])) < 0.005
    assert np.sqrt(np.mean(e[:, 1] ** 2)) < 0.01            # across the line it averages
    assert np.sqrt(np.mean(e[:, 2] ** 2)) < math.radians(0.1)


def test_the_bases_twist_makes_it_better():
    rng = np.random.default_rng(2)
    plain = drive(LeadPoseFilter((0.5, 0.02, 0.005)), 2.0, 30.0, rng)[50:]
    rng = np.random.default_rng(2)
    fused = drive(LeadPoseFilter((0.5, 0.02, 0.005)), 2.0, 30.0, rng, twist_sigma=(0.02, 0.001))[50:]
    rms = lambda a: float(np.sqrt(np.mean(a ** 2)))     # noqa: E731
    assert rms(fused[:, 0]) < 0.8 * rms(plain[:, 0])
    assert rms(fused[:, 2]) < 0.8 * rms(plain[:, 2])


def test_pose_at_before_any_fix_is_none_and_an_older_fix_is_ignored():
    f = LeadPoseFilter((0.5, 0.02, 0.005))
    assert f.pose_at(0.0) is None and np.all(np.isnan(f.covariance_at(0.0)))
    f.update(1.0, (3.0, 1.0, 0.0), RTK)
    f.update(0.5, (99.0, 1.0, 0.0), RTK)
    assert f.pose_at(1.0)[0] == pytest.approx(3.0)
    assert f.covariance_at(2.0)[0, 0] > f.covariance_at(1.0)[0, 0]


def test_yaw_wraps():
    f = LeadPoseFilter((0.5, 0.02, 0.005))
    for k in range(20):
        f.update(k * 0.1, (0.0, 0.0, math.pi - 0.001 if k % 2 else -math.pi + 0.001), RTK)
    yaw = f.pose_at(2.0)[2]
    assert abs(abs(yaw) - math.pi) < 0.002


@pytest.mark.parametrize("kwargs, what", [({"accel_sigma": (0.5, 0.0, 0.1)}, "accel_sigma"),
                                          ({"accel_sigma": (0.5, 0.1)}, "accel_sigma"),
                                          ({"accel_sigma": (0.5, 0.1, 0.1), "period": 0.0}, "period")])
def test_bad_parameters_name_the_field(kwargs, what):
    with pytest.raises(ValueError, match=what):
        LeadPoseFilter(**kwargs)


def test_a_bad_fix_is_refused_by_name():
    f = LeadPoseFilter((0.5, 0.02, 0.005))
    with pytest.raises(ValueError, match="pose and covariance"):
        f.update(0.0, (math.nan, 0.0, 0.0), RTK)
