"""Circle fit of known radius to every run that could be a barrel (thesis 3.4.4), vectorized Gauss-Newton, and the rejection of runs that are not barrels."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsb_common.geometry import wrap_angle

from .params import (
    DEFAULTS,
    REJECT_BAD_FIT,
    REJECT_CENTRE_HIDDEN,
    REJECT_RADIUS,
    REJECT_RESIDUAL,
    REJECT_TOO_CLOSE,
    REJECT_TOO_FEW_BEAMS,
    REJECT_TOO_NARROW,
    REJECT_TOO_WIDE,
    DetectorParams,
)
from .scan_filter import FilteredScan
from .segmentation import Segments


@dataclass(frozen=True)
class Detection:
    """A barrel found in a scan: centre in the map frame and the quality of its fit."""

    x: float                    # m, map frame
    y: float                    # m
    beams: int                  # beams on the barrel
    residual: float             # m, RMS point-to-circle distance of the known-radius fit
    sigma: float                # m, 1-sigma position uncertainty of the fit (major axis), at range_sigma_m per beam
    radius_free: float          # m, radius of the free-radius fit
    radius_sigma: float         # m, its 1-sigma uncertainty
    first_beam: int             # index of the run's first beam in the scan
    last_beam: int              # index of its last beam
    occluded: bool = False      # something nearer (or unknown, or the scan's edge) borders the run: maybe part hidden

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)


@dataclass(frozen=True)
class Rejected:
    """A run of beams that is not a barrel; (x, y) is the run's middle point pushed out by R (the fit's start)."""

    x: float
    y: float
    beams: int
    first_beam: int
    reason: str


def _seg_sums(values: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return np.add.reduceat(values, offsets, axis=0)


def _gauss_newton(px, py, ux, uy, offsets, seg_of, cx, cy, r, free_radius, iterations, cos_floor):
    """Weighted Gauss-Newton for circles, one per run (points contiguous per run), vectorized over the runs.

    Minimizes sum w_i (|p_i - c| - r)^2 with w_i = 1 / max(|u_i . n_i|, cos_floor)^2, u_i the beam's
    direction and n_i the circle's normal at p_i: a range error moves a point along its beam, so its
    distance from the circle changes by the range error times |u . n| (maximum likelihood for range
    noise; the floor bounds the weight of grazing beams). With free_radius, r is a third unknown and
    the best iterate is kept (a straight run drives r without bound, its sum of squares still falls).
    Returns cx, cy, r, the unscaled covariance (J^T W J)^-1 (S, k, k), the RMS distance, the weighted
    sum of squares (m^2) and ok.
    """
    k = 3 if free_radius else 2
    n = np.diff(np.append(offsets, px.shape[0])).astype(float)
    eye = 1e-12 * np.eye(k)
    minus_one = np.full(px.shape[0], -1.0)
    best = None
    done = False
    for it in range(iterations + 1):
        dx, dy = px - cx[seg_of], py - cy[seg_of]
        d = np.maximum(np.hypot(dx, dy), 1e-12)
        jx, jy, e = -dx / d, -dy / d, d - r[seg_of]
        w = 1.0 / np.maximum(np.abs(jx * ux + jy * uy), cos_floor) ** 2
        # rows [J, e] (J = [-(p - c) / |p - c|, -1 for a free radius]); their weighted outer products summed per
        # run give J^T W J, J^T W e and e^T W e at once
        g = np.stack([jx, jy, minus_one, e] if free_radius else [jx, jy, e], axis=1)
        s = np.add.reduceat((w[:, None, None] * g[:, :, None]) * g[:, None, :], offsets, axis=0)
        a = s[:, :k, :k] + eye
        b = -s[:, :k, k]
        wss = s[:, k, k]
        if best is None or not free_radius:
            best = [cx, cy, r, wss, a]
        else:                  # keep the iterate with the smallest weighted sum of squares
            take = wss < best[3]
            best = [np.where(take, cx, best[0]), np.where(take, cy, best[1]), np.where(take, r, best[2]),
                    np.where(take, wss, best[3]), np.where(take[:, None, None], a, best[4])]
        if done or it == iterations:
            break
        try:
            step = np.linalg.solve(a, b[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:          # a degenerate run: least squares one by one
            step = np.stack([np.linalg.lstsq(ak, bk, rcond=None)[0] for ak, bk in zip(a, b, strict=True)])
        step = np.where(np.isfinite(step), step, 0.0)
        cx, cy = cx + step[:, 0], cy + step[:, 1]
        if free_radius:
            r = r + step[:, 2]
        done = np.max(np.abs(step), initial=0.0) < 1e-6
    cx, cy, r, wss, a = best
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        try:
            cov = np.linalg.inv(a)
        except np.linalg.LinAlgError:
            cov = np.stack([np.linalg.pinv(ak) for ak in a])
    d = np.hypot(px - cx[seg_of], py - cy[seg_of])
    rms = np.sqrt(_seg_sums((d - r[seg_of]) ** 2, offsets) / n)
    ok = np.isfinite(cx) & np.isfinite(cy) & np.isfinite(r) & np.all(np.isfinite(cov.reshape(len(cx), -1)), axis=1)
    return cx, cy, r, cov, rms, wss, ok


def fit_barrels(fs: FilteredScan, segments: Segments, params: DetectorParams = DEFAULTS):
    """Fit a circle of radius params.radius to every run that could be a barrel; return (detections, rejected)."""
    R = params.radius
    inc = abs(fs.angle_increment)
    n = segments.beams
    start, stop = segments.start, segments.stop
    lx, ly, _ = fs.laser_pose
    mid = (start + stop - 1) // 2
    r_mid = fs.ranges[mid] if len(mid) else np.zeros(0)
    guess_x = lx + (r_mid + R) * np.cos(fs.angles[mid])
    guess_y = ly + (r_mid + R) * np.sin(fs.angles[mid])
    reason = np.full(len(segments), "", dtype=object)
    reason[n < params.min_beams] = REJECT_TOO_FEW_BEAMS
    # Before fitting: a barrel whose nearest beam has range rmin has its centre at >= rmin + R, so it spans
    # at most 2 asin(R / (rmin + R)). Longer runs (walls, curbs, car sides) are not fitted.
    if len(segments):
        rmin = np.minimum.reduceat(np.where(fs.valid, fs.ranges, np.inf), start)
    else:
        rmin = np.zeros(0)
    widest = 2.0 * np.arcsin(np.minimum(1.0, R / (rmin + R))) + params.width_tol * inc
    reason[(reason == "") & ((n - 1) * inc > widest)] = REJECT_TOO_WIDE
    cand = np.flatnonzero(reason == "")
    detections: list[Detection] = []
    if len(cand):
        lengths = n[cand]
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        seg_of = np.repeat(np.arange(len(cand)), lengths)
        beam = np.arange(lengths.sum()) - offsets[seg_of] + start[cand][seg_of]
        px, py = fs.points[beam, 0], fs.points[beam, 1]
        ux, uy = np.cos(fs.angles[beam]), np.sin(fs.angles[beam])
        cx, cy, _, cov_c, rms, wss, ok = _gauss_newton(px, py, ux, uy, offsets, seg_of, guess_x[cand], guess_y[cand],
                                                  np.full(len(cand), R), False, params.max_iterations,
                                                  params.cos_floor)
        with np.errstate(invalid="ignore"):    # 1-sigma along the covariance's major axis
            tr, det = cov_c[:, 0, 0] + cov_c[:, 1, 1], cov_c[:, 0, 0] * cov_c[:, 1, 1] - cov_c[:, 0, 1] ** 2
            pos_sigma = params.range_sigma_m * np.sqrt(np.abs(0.5 * tr + np.sqrt(np.maximum(0.25 * tr * tr - det, 0))))
        dist = np.hypot(cx - lx, cy - ly)
        ok &= np.isfinite(cx) & np.isfinite(cy) & (dist > r_mid[cand]) & (dist > R)
        too_close = dist < params.min_centre_range_m
        alpha = np.arcsin(np.minimum(1.0, R / np.maximum(dist, R)))
        bearing = np.arctan2(cy - ly, cx - lx)
        # angular offsets of the run's end beams from the fitted centre's direction (positive outward)
        sign = 1.0 if fs.angle_increment > 0 else -1.0
        left = sign * wrap_angle(bearing - fs.angles[start[cand]])
        right = sign * wrap_angle(fs.angles[stop[cand] - 1] - bearing)
        too_wide = (lengths - 1) * inc > 2.0 * alpha + params.width_tol * inc
        slack = (2.0 + params.width_tol) * inc
        too_narrow = ((segments.free_left[cand] & (left < alpha - slack))
                      | (segments.free_right[cand] & (right < alpha - slack)))
        why = np.full(len(cand), "", dtype=object)
        why[~ok] = REJECT_BAD_FIT
        why[(why == "") & too_close] = REJECT_TOO_CLOSE
        why[(why == "") & too_wide] = REJECT_TOO_WIDE
        why[(why == "") & too_narrow] = REJECT_TOO_NARROW
        # the beam toward the centre meets the barrel's nearest point: it must be in the run (within a beam)
        why[(why == "") & ((left < -inc) | (right < -inc))] = REJECT_CENTRE_HIDDEN
        why[(why == "") & (rms > params.max_rms_m)] = REJECT_RESIDUAL
        keep = np.flatnonzero(why == "")
        r_free = np.full(len(cand), np.nan)
        sigma_r = np.full(len(cand), np.nan)
        if len(keep):
            # the free-radius fit on the survivors only (their points are contiguous per run again)
            sub_len = lengths[keep]
            sub_off = np.concatenate([[0], np.cumsum(sub_len)[:-1]])
            sub_of = np.repeat(np.arange(len(keep)), sub_len)
            take = np.arange(sub_len.sum()) - sub_off[sub_of] + offsets[keep][sub_of]
            _, _, rf, cov, _, wss_free, okf = _gauss_newton(px[take], py[take], ux[take], uy[take], sub_off, sub_of, cx[keep],
                                                  cy[keep], np.full(len(keep), R), True, params.max_iterations,
                                                  params.cos_floor)
            with np.errstate(invalid="ignore"):
                sig = params.range_sigma_m * np.sqrt(np.where(okf, np.abs(cov[:, 2, 2]), np.inf))
            r_free[keep], sigma_r[keep] = rf, sig
            # likelihood ratio of the free radius against R, in units of the range noise (chi-square, 1 dof)
            lr = (wss[keep] - wss_free) / params.range_sigma_m ** 2
            bad = (np.abs(rf - R) > params.radius_tol_m) & (lr > params.radius_k ** 2)
            bad |= ~np.isfinite(rf)
            why[keep[bad]] = REJECT_RADIUS
        reason[cand] = why
        for k in np.flatnonzero(why == ""):
            s = cand[k]
            detections.append(Detection(float(cx[k]), float(cy[k]), int(lengths[k]), float(rms[k]),
                                        float(pos_sigma[k]), float(r_free[k]), float(sigma_r[k]), int(start[s]),
                                        int(stop[s] - 1),
                                        not (segments.free_left[s] and segments.free_right[s])))
    rejected = [Rejected(float(guess_x[s]), float(guess_y[s]), int(n[s]), int(start[s]), str(reason[s]))
                for s in np.flatnonzero(reason != "")]
    return detections, rejected
