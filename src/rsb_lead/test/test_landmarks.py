"""Tests of rsb_lead.localization.landmarks: exact Kabsch recovery, the covariance against Monte Carlo, fusion, matching, degenerate input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_common.geometry import to_map_frame, to_robot_frame, wrap_angle
from rsb_lead.localization.landmarks import correct_pose, fit_landmark_pose, fuse_pose, match_landmarks

SIGMA = 0.02        # m, per axis of every barrel fix


def random_pose(rng) -> np.ndarray:
    return np.array([rng.uniform(-200, 200), rng.uniform(-50, 50), rng.uniform(-math.pi, math.pi)])


def landmarks_ahead(rng, pose, n: int, near: float = 5.0, far: float = 25.0) -> np.ndarray:
    """n map points at near..far m in front of the laser at pose (bearing within +-80 deg)."""
    r, b = rng.uniform(near, far, n), rng.uniform(-1.4, 1.4, n)
    return to_map_frame(pose, np.column_stack([r * np.cos(b), r * np.sin(b)]))


def pose_error(est, truth) -> np.ndarray:
    return np.array([est[0] - truth[0], est[1] - truth[1], wrap_angle(float(est[2] - truth[2]))])


# --------------------------------------------------------------------------- the fit


def test_noise_free_points_give_the_pose_exactly():
    rng = np.random.default_rng(1)
    for _ in range(300):
        truth = random_pose(rng)
        n = int(rng.integers(2, 9))
        m = rng.uniform(-30, 30, (n, 2)) + truth[:2]
        fit = fit_landmark_pose(m, to_robot_frame(tuple(truth), m), sigma_m=SIGMA)
        assert np.abs(pose_error(fit.pose, truth)) == pytest.approx(np.zeros(3), abs=1e-9)
        assert fit.rms_m < 1e-9 and fit.n == n
        assert to_map_frame(fit.pose, to_robot_frame(tuple(truth), m)) == pytest.approx(m, abs=1e-9)


def test_the_yaw_covers_the_full_circle():
    rng = np.random.default_rng(2)
    m = np.array([(3.0, 4.0), (10.0, -2.0), (-5.0, 7.0)])
    for yaw in np.linspace(-math.pi, math.pi, 73):
        truth = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), yaw])
        fit = fit_landmark_pose(m, to_robot_frame(tuple(truth), m), sigma_m=SIGMA)
        assert abs(wrap_angle(float(fit.pose[2] - yaw))) < 1e-12
        assert -math.pi < fit.pose[2] <= math.pi


def test_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    truth = np.array([120.0, -6.5, 1.3])
    m = landmarks_ahead(rng, truth, 5)
    clean = to_robot_frame(tuple(truth), m)
    errors, covs, chi2 = [], [], []
    for _ in range(500):
        fit = fit_landmark_pose(m, clean + rng.normal(0, SIGMA, clean.shape), sigma_m=SIGMA)
        errors.append(pose_error(fit.pose, truth))
        covs.append(fit.covariance)
        chi2.append(fit.chi2)
    errors = np.asarray(errors)
    predicted = np.mean(covs, axis=0)
    empirical = np.cov(errors.T)
    ratio = np.sqrt(np.diag(empirical) / np.diag(predicted))
    assert ratio == pytest.approx(np.ones(3), abs=0.2)
    # the cross terms too (the lever arm couples the position to the yaw)
    corr = lambda c: c / np.sqrt(np.outer(np.diag(c), np.diag(c)))        # noqa: E731
    assert corr(empirical) == pytest.approx(corr(predicted), abs=0.15)
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * np.sqrt(np.diag(predicted) / 500))
    assert np.mean(chi2) == pytest.approx(2 * 5 - 3, rel=0.15)


def test_covariance_at_the_centroid_is_sigma_squared_over_n():
    o = np.array([(5.0, 1.0), (5.0, -1.0), (7.0, 1.0), (7.0, -1.0)])      # centroid (6, 0), spread 2 m^2 each
    fit = fit_landmark_pose(o, o, sigma_m=SIGMA)
    var_yaw = SIGMA**2 / 8.0
    assert fit.covariance[2, 2] == pytest.approx(var_yaw)
    assert fit.covariance[0, 0] == pytest.approx(SIGMA**2 / 4)                  # along the lever arm
    assert fit.covariance[1, 1] == pytest.approx(SIGMA**2 / 4 + 36.0 * var_yaw)  # across it
    assert fit.covariance[1, 2] == pytest.approx(-6.0 * var_yaw)


def test_weights():
    rng = np.random.default_rng(4)
    truth = np.array([1.0, 2.0, 0.4])
    m = landmarks_ahead(rng, truth, 4)
    o = to_robot_frame(tuple(truth), m)
    bad = o.copy()
    bad[3] += (3.0, -2.0)                                      # a wrong fix, weightless: ignored
    fit = fit_landmark_pose(m, bad, sigma_m=SIGMA, weights=[1.0, 2.0, 0.5, 0.0])
    assert np.abs(pose_error(fit.pose, truth)) == pytest.approx(np.zeros(3), abs=1e-9)
    assert fit.n == 3
    # weights scaled together leave the pose alone; sigma_m = 1 with w = 1/s^2 is the same as sigma_m = s
    noisy = o + rng.normal(0, SIGMA, o.shape)
    a = fit_landmark_pose(m, noisy, sigma_m=SIGMA)
    b = fit_landmark_pose(m, noisy, sigma_m=1.0, weights=np.full(4, 1.0 / SIGMA**2))
    assert b.pose == pytest.approx(a.pose, abs=1e-12)
    assert b.covariance == pytest.approx(a.covariance, rel=1e-9)


@pytest.mark.parametrize("m, o, kwargs, match", [
    ([(1.0, 2.0)], [(1.0, 2.0)], {}, "at least 2 landmarks with positive weight, got 1"),
    ([(1.0, 2.0), (3.0, 4.0)], [(1.0, 2.0), (3.0, 4.0)], dict(weights=[1.0, 0.0]), "got 1"),
    ([(1.0, 2.0), (3.0, 4.0)], [(5.0, 5.0), (5.0, 5.0)], {}, "observed: the 2 landmarks coincide"),
    ([(1.0, 2.0), (1.0, 2.0)], [(5.0, 5.0), (6.0, 5.0)], {}, "map_points: the 2 landmarks coincide"),
    ([(1.0, 2.0), (3.0, 4.0)], [(1.0, 2.0)], {}, "must pair up"),
    ([(1.0, 2.0), (3.0, 4.0)], [(1.0, 2.0), (3.0, math.nan)], {}, "observed must be finite"),
    ([(1.0, 2.0), (3.0, 4.0)], [(1.0, 2.0), (3.0, 4.0)], dict(weights=[1.0, -1.0]), "weights must be finite and >= 0"),
    ([(1.0, 2.0), (3.0, 4.0)], [(1.0, 2.0), (3.0, 4.0)], dict(sigma_m=0.0), "sigma_m must be a finite number > 0"),
    ([], [], {}, "got 0"),
])
def test_degenerate_input_raises(m, o, kwargs, match):
    with pytest.raises(ValueError, match=match):
        fit_landmark_pose(m, o, **({"sigma_m": SIGMA} | kwargs))


# --------------------------------------------------------------------------- fusion


def test_fusion_pulls_a_gps_error_to_centimetres():
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(100):
        truth = random_pose(rng)
        m = landmarks_ahead(rng, truth, 5)
        o = to_robot_frame(tuple(truth), m) + rng.normal(0, SIGMA, (5, 2))
        prior = truth + np.array([0.8, -0.6, 0.03])                  # a 1 m GPS error, 1.7 deg in yaw
        prior_cov = np.diag([1.0, 1.0, 0.05**2])
        fit = fit_landmark_pose(m, o, sigma_m=SIGMA)
        pose, cov = fuse_pose(prior, prior_cov, fit.pose, fit.covariance)
        err = pose_error(pose, truth)
        worst = max(worst, math.hypot(err[0], err[1]))
        assert abs(err[2]) < 0.01
        assert np.all(np.linalg.eigvalsh(fit.covariance - cov) > -1e-15)   # never less sure than either
        assert np.all(np.linalg.eigvalsh(prior_cov - cov) > -1e-15)
    assert worst < 0.08


def test_fusion_is_inverse_covariance_weighting():
    p, q = np.diag([0.04, 0.09, 0.01]), np.diag([0.01, 0.09, 0.03])
    pose, cov = fuse_pose([1.0, 2.0, 0.1], p, [2.0, 4.0, 0.3], q)
    info = np.linalg.inv(p) + np.linalg.inv(q)
    assert cov == pytest.approx(np.linalg.inv(info))
    expected = np.linalg.solve(info, np.linalg.inv(p) @ [1.0, 2.0, 0.1] + np.linalg.inv(q) @ [2.0, 4.0, 0.3])
    assert pose == pytest.approx(expected)


def test_fusion_wraps_the_yaw():
    c = np.diag([0.01, 0.01, 0.01])
    pose, _ = fuse_pose([0.0, 0.0, math.pi - 0.1], c, [0.0, 0.0, -math.pi + 0.1], c)
    assert abs(wrap_angle(float(pose[2] - math.pi))) < 1e-12
    pose, _ = fuse_pose([0.0, 0.0, math.pi - 0.1], c, [0.0, 0.0, -math.pi + 0.3], c)   # mean pi + 0.1
    assert pose[2] == pytest.approx(-math.pi + 0.1)


def test_fusion_with_an_exact_estimate_takes_it():
    pose, cov = fuse_pose([0.0, 0.0, 0.0], np.diag([1.0, 1.0, 0.1]), [1.0, 2.0, 0.5], np.zeros((3, 3)))
    assert pose == pytest.approx([1.0, 2.0, 0.5])
    assert cov == pytest.approx(np.zeros((3, 3)), abs=1e-15)


@pytest.mark.parametrize("args, match", [
    (([0, 0], np.eye(3), [0, 0, 0], np.eye(3)), "prior_pose must be 3 finite numbers"),
    (([0, 0, 0], np.eye(2), [0, 0, 0], np.eye(3)), "prior_cov must be a finite 3 x 3"),
    (([0, 0, 0], np.eye(3), [0, 0, 0], [[1, 1, 0], [0, 1, 0], [0, 0, 1]]), "landmark_cov must be symmetric"),
    (([0, 0, 0], np.eye(3), [0, 0, 0], -np.eye(3)), "landmark_cov must be positive semi-definite"),
    (([0, 0, 0], np.zeros((3, 3)), [0, 0, 0], np.diag([1, 1, 0])), "must be positive definite"),
])
def test_bad_fusion_input_raises(args, match):
    with pytest.raises(ValueError, match=match):
        fuse_pose(*args)


# --------------------------------------------------------------------------- matching


def test_matching_under_the_prior_pose():
    truth = np.array([50.0, -7.0, math.pi / 2])
    placed = np.array([(x, y) for x in (40.0, 53.7, 67.4) for y in (-3.0, 0.0)])
    seen = [5, 0, 2, 3]                                         # placed barrels the laser sees, in scan order
    obs = to_robot_frame(tuple(truth), placed[seen])
    obs = np.vstack([obs, [(8.0, 30.0)]])                        # and a worker, far from any barrel
    prior = truth + np.array([0.3, -0.2, 0.005])
    rows, cols, dist = match_landmarks(obs, placed, prior, gate_m=1.0)
    assert rows.tolist() == [0, 1, 2, 3] and cols.tolist() == seen
    assert np.all(dist <= 1.0)
    rows, cols, _ = match_landmarks(obs, placed, prior, gate_m=0.1)       # the prior's error is outside this gate
    assert len(rows) == 0
    empty = match_landmarks(np.zeros((0, 2)), placed, prior, gate_m=1.0)
    assert all(len(a) == 0 for a in empty)


def test_matching_is_one_to_one():
    placed = np.array([(0.0, 0.0), (10.0, 0.0)])
    obs = np.array([(0.1, 0.0), (-0.2, 0.0)])                   # two fixes near one barrel: the nearer wins
    rows, cols, _ = match_landmarks(obs, placed, (0.0, 0.0, 0.0), gate_m=1.0)
    assert rows.tolist() == [0] and cols.tolist() == [0]


def test_correct_pose_end_to_end():
    rng = np.random.default_rng(6)
    truth = np.array([80.0, -7.2, math.pi / 2])
    placed = np.column_stack([np.arange(60.0, 110.0, 13.7), np.linspace(-3.6, 0.0, 4)])
    obs = to_robot_frame(tuple(truth), placed) + rng.normal(0, SIGMA, placed.shape)
    prior = truth + np.array([0.7, 0.7, 0.02])
    got = correct_pose(obs, placed, prior, np.diag([1.0, 1.0, 0.05**2]), gate_m=2.0, sigma_m=SIGMA)
    assert got is not None and got.placed.tolist() == [0, 1, 2, 3]
    err = pose_error(got.pose, truth)
    assert math.hypot(err[0], err[1]) < 0.08 and abs(err[2]) < 0.01
    # one barrel in sight: no correction
    assert correct_pose(obs[:1], placed, prior, np.eye(3), gate_m=2.0, sigma_m=SIGMA) is None
