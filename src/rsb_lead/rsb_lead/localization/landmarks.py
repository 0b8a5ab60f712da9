"""The lead's own pose from barrels it placed (known map positions) seen again by its laser: weighted 2-D Kabsch fit, fused with the GPS/odometry prior."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from rsb_common.geometry import to_map_frame, wrap_angle

__all__ = [
    "LandmarkCorrection",
    "LandmarkFit",
    "correct_pose",
    "fit_landmark_pose",
    "fuse_pose",
    "match_landmarks",
]

_PERP = np.array([[0.0, -1.0], [1.0, 0.0]])     # J: rotation by +90 degrees, d R(yaw) / d yaw = J R(yaw)


@dataclass(frozen=True)
class LandmarkFit:
    """The pose of the observing frame from matched landmarks, its covariance and the fit's residuals."""

    pose: np.ndarray            # (3,) x m, y m, yaw rad of the frame the observations are in, map frame
    covariance: np.ndarray      # (3, 3) of (x, y, yaw), from the per-point sigma (see fit_landmark_pose)
    rms_m: float                # weighted RMS distance of to_map_frame(pose, O_i) from M_i
    chi2: float                 # sum w_i |residual_i|^2 / sigma_m^2: about 2 n - 3 when the model holds
    n: int                      # landmarks with a positive weight


@dataclass(frozen=True)
class LandmarkCorrection:
    """correct_pose's result: the fused pose, its covariance, the landmark fit and the matches it used."""

    pose: np.ndarray            # (3,) fused x, y, yaw
    covariance: np.ndarray      # (3, 3)
    fit: LandmarkFit
    observed: np.ndarray        # (m,) int, indices into the observations
    placed: np.ndarray          # (m,) int, the placed barrels they matched


def fit_landmark_pose(map_points, observed, *, sigma_m: float, weights=None) -> LandmarkFit:
    """Weighted 2-D rigid fit (Kabsch / Umeyama without scale): the pose with to_map_frame(pose, O_i) ~ M_i.

    map_points M (n, 2): the landmarks' known map positions; observed O (n, 2): the same landmarks in
    the frame whose pose is wanted (the lead's laser or body frame). Minimizes sum w_i |R O_i + t - M_i|^2
    in closed form: with centroids Mbar, Obar (weights w) and a_i = O_i - Obar, b_i = M_i - Mbar,
    yaw = atan2(sum w (a x b), sum w (a . b)) and t = Mbar - R(yaw) Obar.

    Covariance: each O_i has isotropic noise of 1-sigma sigma_m / sqrt(w_i) per axis (weights default 1;
    pass weights = 1 / s_i^2 and sigma_m = 1 for per-point sigmas s_i). With W = sum w, S = sum w |a_i|^2
    and q = R(yaw) Obar (the centroid's offset from the frame's origin, in map axes), the Gauss-Newton
    covariance is exact for this linear-in-t model:
    var(yaw) = sigma^2 / S; cov(t) = sigma^2 / W I + var(yaw) (J q)(J q)^T; cov(t, yaw) = -var(yaw) J q
    (J the +90 degree rotation). At the centroid this is sigma^2 / n per axis and sigma^2 / sum |O_i -
    Obar|^2 in yaw; the frame's origin, |q| away, gets the lever arm |q| sigma_yaw besides.

    Needs at least 2 landmarks with positive weight whose observed (and map) points do not all coincide;
    fewer raise ValueError.
    """
    m = _points(map_points, "map_points")
    o = _points(observed, "observed")
    if m.shape != o.shape:
        raise ValueError(f"map_points and observed must pair up, got shapes {m.shape} and {o.shape}")
    sigma = _positive(sigma_m, "sigma_m")
    w = _weights(weights, len(o))
    use = w > 0
    n = int(np.count_nonzero(use))
    if n < 2:
        raise ValueError(f"a landmark pose needs at least 2 landmarks with positive weight, got {n}")
    m, o, w = m[use], o[use], w[use]
    big_w = w.sum()
    m_bar = (w[:, None] * m).sum(axis=0) / big_w
    o_bar = (w[:, None] * o).sum(axis=0) / big_w
    a, b = o - o_bar, m - m_bar
    spread_o = math.sqrt((w * (a * a).sum(axis=1)).sum() / big_w)
    spread_m = math.sqrt((w * (b * b).sum(axis=1)).sum() / big_w)
    for name, spread, pts in (("observed", spread_o, o), ("map_points", spread_m, m)):
        if spread <= 1e-9 * (1.0 + np.abs(pts).max()):
            raise ValueError(f"{name}: the {n} landmarks coincide (RMS spread {spread:.3g} m), their yaw is undefined; "
                             "need at least 2 distinct landmarks")
    cross = (w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])).sum()
    dot = (w * (a * b).sum(axis=1)).sum()
    yaw = wrap_angle(math.atan2(cross, dot))     # atan2 gives -pi for a -0.0 cross term
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    t = m_bar - rot @ o_bar
    pose = np.array([t[0], t[1], yaw])
    resid = to_map_frame(pose, o) - m
    wss = float((w * (resid * resid).sum(axis=1)).sum())
    big_s = float((w * (a * a).sum(axis=1)).sum())
    var_yaw = sigma * sigma / big_s
    jq = _PERP @ (rot @ o_bar)
    cov = np.empty((3, 3))
    cov[:2, :2] = sigma * sigma / big_w * np.eye(2) + var_yaw * np.outer(jq, jq)
    cov[:2, 2] = cov[2, :2] = -var_yaw * jq
    cov[2, 2] = var_yaw
    return LandmarkFit(_frozen(pose), _frozen(cov), math.sqrt(wss / big_w), wss / (sigma * sigma), n)


def fuse_pose(prior_pose, prior_cov, landmark_pose, landmark_cov) -> tuple[np.ndarray, np.ndarray]:
    """Inverse-covariance fusion of two (x, y, yaw) estimates, yaw by its wrapped difference: (pose, covariance).

    Equal to (P^-1 + L^-1)^-1 (P^-1 prior + L^-1 landmark), computed as prior + K d with K = P (P + L)^-1
    and d = landmark - prior (d_yaw wrapped to (-pi, pi]), so either covariance may be singular (a perfect
    estimate) as long as P + L is not. The fused covariance is (I - K) P; the fused yaw is wrapped.
    """
    p0 = _pose(prior_pose, "prior_pose")
    p1 = _pose(landmark_pose, "landmark_pose")
    cp = _covariance(prior_cov, "prior_cov")
    cl = _covariance(landmark_cov, "landmark_cov")
    total = cp + cl
    try:
        np.linalg.cholesky(total)
    except np.linalg.LinAlgError:
        raise ValueError("prior_cov + landmark_cov must be positive definite (at most one estimate may be "
                         "exact in any direction)") from None
    gain = np.linalg.solve(total, cp).T            # P (P + L)^-1, both symmetric
    d = p1 - p0
    d[2] = wrap_angle(float(d[2]))
    fused = p0 + gain @ d
    fused[2] = wrap_angle(float(fused[2]))
    cov = cp - gain @ cp
    return fused, 0.5 * (cov + cov.T)


def match_landmarks(observed, placed, prior_pose, gate_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pair observed barrel fixes (k, 2, laser frame) with placed barrels (p, 2, map frame) under the prior pose.

    Each observation goes to the map frame by to_map_frame(prior_pose, .); linear_sum_assignment on the
    map distances, pairs farther than gate_m forbidden, finds the most pairs inside the gate and among
    those the smallest total distance (one-to-one: no placed barrel serves two fixes). Returns (observed
    indices, placed indices, distances m), ascending in the observed index. gate_m should exceed the
    prior's error at the barrels' range (translation plus range times the yaw error) and stay below half
    the barrels' spacing.
    """
    obs = _points(observed, "observed")
    known = _points(placed, "placed")
    pose = _pose(prior_pose, "prior_pose")
    gate = _positive(gate_m, "gate_m")
    empty = np.zeros(0, dtype=int)
    if not len(obs) or not len(known):
        return empty, empty.copy(), np.zeros(0)
    seen = to_map_frame(pose, obs)
    cost = np.hypot(seen[:, None, 0] - known[None, :, 0], seen[:, None, 1] - known[None, :, 1])
    big = gate * (min(cost.shape) + 1) * 10.0      # more than any sum of in-gate distances
    rows, cols = linear_sum_assignment(np.where(cost <= gate, cost, big))
    keep = cost[rows, cols] <= gate
    rows, cols = rows[keep], cols[keep]
    order = np.argsort(rows)
    rows, cols = rows[order], cols[order]
    return rows.astype(int), cols.astype(int), cost[rows, cols]


def correct_pose(observed, placed, prior_pose, prior_cov, *, gate_m: float, sigma_m: float,
                 weights=None, iterations: int = 2) -> LandmarkCorrection | None:
    """Match, fit and fuse: the prior pose corrected by the placed barrels the laser sees; None if fewer than 2 match.

    observed (k, 2): barrel fixes in the lead's laser frame (e.g. to_robot_frame(laser_pose_used,
    detection.xy)); placed (p, 2): where the lead placed its barrels; weights (k,): per observation, as in
    fit_landmark_pose. The matches are made again under the fused pose (at most ``iterations`` times,
    until they stop changing), which picks up fixes the prior's yaw error pushed out of the gate; every
    fusion is with the original prior, never with an earlier fusion. Should a new match leave fewer than 2
    pairs, the last correction stands.
    """
    obs = _points(observed, "observed")
    known = _points(placed, "placed")
    w = _weights(weights, len(obs))
    if not isinstance(iterations, int) or isinstance(iterations, bool) or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    prior = _pose(prior_pose, "prior_pose")
    cp = _covariance(prior_cov, "prior_cov")
    usable = np.flatnonzero(w > 0)                 # a weightless fix takes no placed barrel from another
    pose, result, pairs = prior, None, None
    for _ in range(iterations):
        rows, cols, _ = match_landmarks(obs[usable], known, pose, gate_m)
        rows = usable[rows]
        if pairs is not None and np.array_equal(rows, pairs[0]) and np.array_equal(cols, pairs[1]):
            break
        if len(rows) < 2:
            return result
        fit = fit_landmark_pose(known[cols], obs[rows], sigma_m=sigma_m, weights=w[rows])
        fused, cov = fuse_pose(prior, cp, fit.pose, fit.covariance)
        pose, pairs = fused, (rows, cols)
        result = LandmarkCorrection(_frozen(fused), _frozen(cov), fit, _frozen(rows), _frozen(cols))
    return result


# --------------------------------------------------------------------------- argument checks


def _points(value, name: str) -> np.ndarray:
    """A finite (k, 2) float array, or ValueError naming the input."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (k, 2) numbers, got {value!r}") from None
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (k, 2), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _pose(value, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (x, y, yaw), got {value!r}") from None
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be 3 finite numbers (x m, y m, yaw rad), got {value!r}")
    return arr


def _covariance(value, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 3 x 3 covariance of (x, y, yaw), got {value!r}") from None
    if arr.shape != (3, 3) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be a finite 3 x 3 covariance of (x, y, yaw), got shape {arr.shape}")
    scale = max(1.0, float(np.abs(arr).max()))
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * scale):
        raise ValueError(f"{name} must be symmetric, got {arr.tolist()}")
    if np.linalg.eigvalsh(arr).min() < -1e-12 * scale:
        raise ValueError(f"{name} must be positive semi-definite, got eigenvalues {np.linalg.eigvalsh(arr).tolist()}")
    return arr


def _weights(value, n: int) -> np.ndarray:
    if value is None:
        return np.ones(n)
    try:
        w = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"weights must be {n} numbers, got {value!r}") from None
    if w.shape != (n,):
        raise ValueError(f"weights must be one per landmark ({n}), got {w.shape[0]}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise ValueError(f"weights must be finite and >= 0, got {w.tolist()}")
    return w


def _positive(value: object, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(x) or x <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return x


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a
