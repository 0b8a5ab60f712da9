"""Barrel localization from one LMS200 scan (thesis 2.2 and 3.4.4): filter, segment, fit, reject, associate, identify.

ROS-free (numpy and scipy only). The lead's SICK LMS200 (thesis 2.2) scans 180 degrees in one
plane; every barrel is a circle of known radius R (the scenario's robot.radius) of which the scanner sees only the near
arc. Thesis 3.4.4: "the sensor has a finite angular resolution, and a certain number of beams
should be projected to the barrel robot to find its global position" -- here that number is
``min_beams`` (default 3), and :func:`visible_beams` counts them analytically for the planner's
invisible region.

Pipeline for one scan (``Localizer.process``):

1. :func:`filter_scan` checks the LaserScan fields and turns the valid ranges into map-frame points
   (REP-103 ``map`` frame, x along the road, y to the left; REP-117 ranges: +inf no return, -inf
   too close, NaN unknown). Invalid beams are counted by reason, never raised on.
2. :func:`segment_scan` splits the valid beams into runs at invalid beams and at range jumps
   larger than ``jump_fixed_m + jump_frac * range`` (default 0.05 m + 1 % of the range).
3. :func:`fit_barrels` fits a circle of the known radius to every run that could be a barrel
   (Gauss-Newton, vectorized over all runs, started from the run's middle point pushed out by R
   along its beam), then rejects runs that are not barrels (see :class:`DetectorParams`).
4. :func:`associate` matches detections to predicted barrel positions with
   ``scipy.optimize.linear_sum_assignment`` inside a gate; a prediction left over is reported not
   visible with a reason (no detection in gate / too few beams / occluded).

Identification at start (:func:`moved_detection`, :class:`Identifier`): each barrel in turn is
commanded a distinctive motion; the one detection that moved while the others stayed is that
barrel. Heading (:class:`HeadingEstimator`): the direction of the laser fixes' displacement while
a barrel moves, fused with the relative rotation its odometry reports.

SI units throughout (m, rad). Measured figures: ``scripts/rsbtools/bench_localization.py``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, NamedTuple, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from rsb_common.geometry import wrap_angle
from rsb_common.raycast import angular_extent, ray_circle_ranges
from rsb_common.scenario import RobotParams

__all__ = [
    "BARREL_RADIUS",
    "DEFAULTS",
    "NO_DETECTION",
    "OCCLUDED",
    "RANGE_SIGMA",
    "TOO_FEW_BEAMS",
    "Association",
    "Detection",
    "DetectorParams",
    "FilteredScan",
    "HeadingEstimator",
    "IdentificationError",
    "Identifier",
    "Localizer",
    "Rejected",
    "ScanResult",
    "Segments",
    "Visibility",
    "associate",
    "filter_scan",
    "fit_barrels",
    "moved_detection",
    "scan_visibility",
    "segment_scan",
    "visible_beams",
]

BARREL_RADIUS = RobotParams.radius     # m, the scenario's robot.radius by default
# 1-sigma range error of the simulated LMS200: 5 mm statistical noise and the 10 mm quantization of
# cm mode (uniform, 10 mm / sqrt(12) = 2.9 mm), added in quadrature: 5.8 mm.
RANGE_SIGMA = math.hypot(0.005, 0.01 / math.sqrt(12.0))

# Reasons a predicted barrel has no detection (Association.not_visible values).
NO_DETECTION = "no detection in gate"
TOO_FEW_BEAMS = "too few beams"
OCCLUDED = "occluded"

# Reasons a run of beams is not a barrel (Rejected.reason values).
REJECT_TOO_FEW_BEAMS = "too few beams"
REJECT_TOO_WIDE = "wider than a barrel"
REJECT_TOO_NARROW = "narrower than a barrel"
REJECT_RESIDUAL = "fit residual"
REJECT_RADIUS = "radius"
REJECT_BAD_FIT = "fit did not converge"
REJECT_TOO_CLOSE = "too close to the scanner"
REJECT_CENTRE_HIDDEN = "nearest point hidden"


# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class DetectorParams:
    """Parameters of segmentation, fit and rejection. Defaults suit the simulated LMS200 (5 mm noise, 1 cm steps).

    The tests, in the order fit_barrels applies them (Rejected.reason in brackets):

    radius: barrel radius R (m).
    min_beams: beams a run needs to be fitted at all (thesis 3.4.4); 3 is the least that over-determines
        a known-radius circle (2 unknowns) ["too few beams"].
    jump_fixed_m, jump_frac: a run is split between two neighbouring beams whose ranges differ by more
        than jump_fixed_m + jump_frac * (the smaller range): 0.05 m + 1 %, 0.15 m at 10 m, 0.25 m at
        20 m. A wall facing the scanner just behind a barrel is at least R (plus the gap) farther than
        the barrel's tangent beams, so it splits off out to 20 m (measured: a barrel 5 cm in front of
        a wall tilted up to 45 deg is found in 99 % of scans at 10 m, 93 % at 15 m; with 0.10 m +
        1.5 %, 88 % and 64 %). Two barrels at the safety distance (0.8 m centre to centre) are at
        least 0.49 m apart along any beam, split out to 44 m. Inside a barrel the steepest step, at a
        grazing edge beam, is up to sqrt(2 R D dtheta) (0.15 m at 5 m, 0.21 m at 10 m at 0.5 deg):
        that edge beam may split off, which the width test allows for. At 1 deg (0.30 m at 10 m) it
        often does, and a barrel beyond about 8 m, which has only 3 beams there, drops below
        min_beams: use 0.5 or 0.25 deg.
    width_tol: a barrel's beams span at most its angular diameter 2 asin(R / D) (D its centre's range);
        a run spanning more than that plus width_tol * angle_increment is rejected (walls, curbs, the
        sides of a parked car, a worker seen wider than a barrel) ["wider than a barrel"]. Runs too
        long for any barrel (nearest range r: 2 asin(R / (r + R))) are rejected before fitting. The
        simulated beams are ideal rays and the fitted range is good to mm, hence the small 0.05; on
        the real device set it to about the beam divergence. The other way, an end of the run that is
        not occluded (its neighbour beam is farther, a no-return or beyond range_max) must lie within
        2 increments of the circle's tangent (one for the missed beam, one for a grazing edge beam
        split off by the jump rule) ["narrower than a barrel"].
    min_centre_range_m: centres nearer the scanner are not barrels ["too close to the scanner"]: a short
        run right at the scanner (a curb beside it, at grazing incidence) fits any circle.
    (no parameter) the beam toward the fitted centre meets the barrel's nearest point; a beam within one
        increment of that direction must be in the run ["nearest point hidden"]. A barrel seen only
        by its rim (more than half hidden) is poorly located anyway, and a grazing piece of wall next
        to a nearer one passes every other test. visible_beams(require_centre=True) predicts this.
    max_rms_m: largest RMS of the known-radius fit's point-to-circle distances ["fit residual"]. Pure
        noise gives an RMS below 1.9 sigma (11 mm) in 99.9 % of 3-beam runs and less for longer runs;
        15 mm is 2.6 sigma. A straight piece of wall of chord c deviates from the arc by its sagitta
        R - sqrt(R^2 - c^2/4), 5 cm for a 0.3 m chord.
    radius_tol_m, radius_k: a free-radius circle (3 unknowns) is fitted too. A run is rejected
        ["radius"] when its free radius differs from R by more than radius_tol_m (25 mm, half-way to
        a 0.3 m worker) and the free fit is significantly better: the weighted sums of squares differ
        by more than radius_k^2 range_sigma_m^2 (a likelihood-ratio test, chi-square with 1 degree of
        freedom; 2.5^2 is its 1.2 % point). Near the scanner the radius is measured to a few mm and
        the 25 mm decides; far away, where 3-4 beams cannot tell 0.25 from 0.3 m, the likelihood
        ratio keeps barrels from being rejected on weak evidence. Straight runs (r -> infinity) are
        caught the same way. Measured at 0.5 deg (tests/test_localization.py), lone circle in view:
        worker taken for a barrel 0 % to 6 m, 0.1 % at 10 m, 1 % at 12 m, 7 % at 15 m, 18 % at 18 m,
        37 % at 20 m; barrel (with >= 3 beams) rejected 0 % to 6 m, 0.5-0.9 % at 10-20 m. At
        0.25 deg both stay below 0.3 % out to 20 m.
    range_sigma_m: 1-sigma range error per beam (m), RANGE_SIGMA by default.
    cos_floor: the fits weight each beam by 1 / max(|cos incidence|, cos_floor)^2 (a range error moves a
        point along its beam; grazing beams say more about the circle's edge); the floor bounds that.
    max_iterations: Gauss-Newton iterations (it stops earlier once every step is below 1 um).
    """

    radius: float = BARREL_RADIUS
    min_beams: int = 3
    jump_fixed_m: float = 0.05
    jump_frac: float = 0.01
    max_rms_m: float = 0.015
    width_tol: float = 0.05
    radius_tol_m: float = 0.025
    radius_k: float = 2.5
    range_sigma_m: float = RANGE_SIGMA
    cos_floor: float = 0.5
    min_centre_range_m: float = 0.6
    max_iterations: int = 10

    def __post_init__(self):
        problems = []
        for name in ("radius", "jump_fixed_m", "max_rms_m", "radius_tol_m", "range_sigma_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                problems.append(f"{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.cos_floor, (int, float)) and 0 < self.cos_floor <= 1):
            problems.append(f"cos_floor must be in (0, 1], got {self.cos_floor!r}")
        for name in ("jump_frac", "width_tol", "radius_k", "min_centre_range_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                problems.append(f"{name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.min_beams, int) and self.min_beams >= 3):
            problems.append(f"min_beams must be an integer >= 3 (a known-radius circle has 2 unknowns), got "
                            f"{self.min_beams!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            problems.append(f"max_iterations must be an integer >= 1, got {self.max_iterations!r}")
        if problems:
            raise ValueError("DetectorParams: " + "; ".join(problems))


DEFAULTS = DetectorParams()


# --------------------------------------------------------------------------- 1. filter


@dataclass(frozen=True)
class FilteredScan:
    """One scan in the map frame. Arrays are per beam (N,); points are NaN where a beam is not valid."""

    ranges: np.ndarray          # (N,) m, as received (float64)
    angles: np.ndarray          # (N,) rad, map-frame beam directions
    valid: np.ndarray           # (N,) bool: finite and within [range_min, range_max]
    points: np.ndarray          # (N, 2) m, map frame
    counts: dict                # beams by reason: valid, nan, no_return (+inf), too_close (-inf), out_of_range
    laser_pose: tuple           # (x m, y m, yaw rad) in the map frame
    angle_min: float            # rad, laser frame
    angle_increment: float      # rad
    range_min: float            # m
    range_max: float            # m

    @property
    def index(self) -> np.ndarray:
        """Beam indices of the valid beams."""
        return np.flatnonzero(self.valid)

    @property
    def xy(self) -> np.ndarray:
        """(M, 2) map-frame points of the valid beams."""
        return self.points[self.valid]


def _finite(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _laser_pose(laser_pose) -> tuple[float, float, float]:
    try:
        x, y, yaw = laser_pose
    except (TypeError, ValueError):
        raise ValueError(f"laser_pose must be (x, y, yaw), got {laser_pose!r}") from None
    return _finite("laser_pose x", x), _finite("laser_pose y", y), _finite("laser_pose yaw", yaw)


def filter_scan(ranges, angle_min: float, angle_max: float, angle_increment: float, range_min: float,
                range_max: float, laser_pose=(0.0, 0.0, 0.0)) -> FilteredScan:
    """Check a LaserScan's fields and return its valid beams as map-frame points, with the invalid beams counted.

    The beam count must agree with the angle fields (sensor_msgs/LaserScan: angle_max is the last
    beam's angle, so there are round((angle_max - angle_min) / angle_increment) + 1 beams); any
    disagreement, a non-finite or zero increment, or range_min >= range_max is a ValueError. Ranges
    that are NaN, +inf (no return), -inf (too close) or finite outside [range_min, range_max] are
    filtered and counted in ``counts``.
    """
    r = np.asarray(ranges, dtype=float)
    if r.ndim != 1:
        raise ValueError(f"ranges must be one-dimensional, got shape {r.shape}")
    angle_min = _finite("angle_min", angle_min)
    angle_max = _finite("angle_max", angle_max)
    inc = _finite("angle_increment", angle_increment)
    range_min = _finite("range_min", range_min)
    range_max = _finite("range_max", range_max)
    pose = _laser_pose(laser_pose)
    if inc == 0.0:
        raise ValueError("angle_increment must not be 0")
    if not 0.0 <= range_min < range_max:
        raise ValueError(f"need 0 <= range_min < range_max, got range_min {range_min} and range_max {range_max}")
    steps = (angle_max - angle_min) / inc
    expected = int(round(steps)) + 1
    if abs(steps - round(steps)) > 1e-3 or expected < 1:
        raise ValueError(f"angle fields are inconsistent: (angle_max - angle_min) / angle_increment = {steps:.6g} "
                         f"is not a whole number of increments >= 0 (angle_min {angle_min}, angle_max {angle_max}, "
                         f"angle_increment {inc})")
    if r.shape[0] != expected:
        raise ValueError(f"scan has {r.shape[0]} ranges but its angle fields give {expected} beams (angle_min "
                         f"{angle_min:.6g}, angle_max {angle_max:.6g}, angle_increment {inc:.6g} rad)")
    nan = np.isnan(r)
    pos_inf = r == np.inf
    neg_inf = r == -np.inf
    finite = ~(nan | pos_inf | neg_inf)
    with np.errstate(invalid="ignore"):
        inside = finite & (r >= range_min) & (r <= range_max)
    counts = {"valid": int(inside.sum()), "nan": int(nan.sum()), "no_return": int(pos_inf.sum()),
              "too_close": int(neg_inf.sum()), "out_of_range": int((finite & ~inside).sum())}
    x, y, yaw = pose
    angles = yaw + angle_min + inc * np.arange(expected)
    rr = np.where(inside, r, np.nan)
    points = np.column_stack([x + rr * np.cos(angles), y + rr * np.sin(angles)])
    return FilteredScan(r, angles, inside, points, counts, pose, angle_min, inc, range_min, range_max)


# --------------------------------------------------------------------------- 2. segment


@dataclass(frozen=True)
class Segments:
    """Runs of consecutive valid beams: beams start[k] .. stop[k] - 1."""

    start: np.ndarray           # (S,) int
    stop: np.ndarray            # (S,) int, exclusive
    free_left: np.ndarray       # (S,) bool: the beam before the run is farther, a no-return or beyond range_max
    free_right: np.ndarray      # (S,) bool: the same for the beam after the run

    def __len__(self) -> int:
        return int(self.start.shape[0])

    @property
    def beams(self) -> np.ndarray:
        return self.stop - self.start


def _beyond(fs: FilteredScan, idx: np.ndarray, than: np.ndarray) -> np.ndarray:
    """Whether beam idx shows nothing in front of range `than`: farther, no return, beyond range_max (not the scan's edge)."""
    n = fs.ranges.shape[0]
    inside = (idx >= 0) & (idx < n)
    r = fs.ranges[np.clip(idx, 0, n - 1)]
    with np.errstate(invalid="ignore"):
        free = (r == np.inf) | (r > fs.range_max) | (fs.valid[np.clip(idx, 0, n - 1)] & (r > than))
    return inside & free


def segment_scan(fs: FilteredScan, jump_fixed_m: float = 0.05, jump_frac: float = 0.01) -> Segments:
    """Split the valid beams into runs at invalid beams and at range jumps > jump_fixed_m + jump_frac * range."""
    v = fs.valid
    r = np.where(v, fs.ranges, 0.0)
    threshold = jump_fixed_m + jump_frac * np.minimum(r[1:], r[:-1])
    joined = v[1:] & v[:-1] & (np.abs(r[1:] - r[:-1]) <= threshold)   # beam i+1 continues beam i's run
    begins = v.copy()
    begins[1:] &= ~joined
    ends = v.copy()
    ends[:-1] &= ~joined
    start = np.flatnonzero(begins)
    stop = np.flatnonzero(ends) + 1
    return Segments(start, stop, _beyond(fs, start - 1, r[start]), _beyond(fs, stop, r[stop - 1]))


# --------------------------------------------------------------------------- 3. fit and reject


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


# --------------------------------------------------------------------------- 4. associate and visibility


@dataclass(frozen=True)
class Association:
    """Detections matched to barrel ids."""

    matches: dict               # barrel id -> index into the detections
    distances: dict             # barrel id -> m, detection to prediction
    not_visible: dict           # barrel id -> NO_DETECTION | TOO_FEW_BEAMS | OCCLUDED
    unmatched: list             # indices of detections matched to no prediction


def _xy_array(items) -> np.ndarray:
    rows = [(d.x, d.y) if hasattr(d, "x") else tuple(d) for d in items]
    return np.asarray(rows, dtype=float).reshape(-1, 2)


def associate(detections: Sequence, predictions: Mapping[int, tuple[float, float]], gate_m: float = 0.5, *,
              visibility: Mapping[int, tuple[int, int]] | None = None, min_beams: int = 3) -> Association:
    """Match detections (Detection or (x, y)) to predicted barrel positions {id: (x, y)} within gate_m (m).

    linear_sum_assignment on the centre distances, pairs farther than gate_m forbidden: it finds the
    largest number of pairs inside the gate, and among those the smallest total distance. A prediction
    left without a detection is reported in not_visible with a reason: with ``visibility`` ({id:
    (beams the barrel would get with nothing in front, beams not blocked[, centre beam blocked])},
    e.g. :func:`scan_visibility`, or two calls of :func:`visible_beams`), TOO_FEW_BEAMS when even
    unobstructed it gets fewer than min_beams, OCCLUDED when it does but too many are blocked or the
    beam toward its nearest point is; otherwise NO_DETECTION.
    """
    gate_m = _finite("gate_m", gate_m)
    if gate_m <= 0:
        raise ValueError(f"gate_m must be > 0, got {gate_m}")
    ids = list(predictions)
    det = _xy_array(detections)
    pred = np.asarray([predictions[i] for i in ids], dtype=float).reshape(-1, 2)
    matches, distances = {}, {}
    if len(ids) and len(det):
        cost = np.hypot(pred[:, None, 0] - det[None, :, 0], pred[:, None, 1] - det[None, :, 1])
        cost = np.where(np.isfinite(cost), cost, np.inf)
        big = gate_m * (min(cost.shape) + 1) * 10.0      # more than any sum of in-gate distances
        rows, cols = linear_sum_assignment(np.where(cost <= gate_m, cost, big))
        for i, j in zip(rows, cols, strict=True):
            if cost[i, j] <= gate_m:
                matches[ids[i]] = int(j)
                distances[ids[i]] = float(cost[i, j])
    not_visible = {}
    for i in ids:
        if i in matches:
            continue
        not_visible[i] = _reason(visibility.get(i) if visibility is not None else None, min_beams)
    used = set(matches.values())
    return Association(matches, distances, not_visible, [j for j in range(len(det)) if j not in used])


class Visibility(NamedTuple):
    """Beams a barrel would get: with nothing in front (free), not blocked (unblocked); whether no unblocked beam is within
    one increment of its centre's direction (centre_blocked: the detector cannot find it)."""

    free: int
    unblocked: int
    centre_blocked: bool = False


def _reason(visibility: tuple | None, min_beams: int) -> str:
    if visibility is not None:
        v = Visibility(*visibility)
        if v.free < min_beams:
            return TOO_FEW_BEAMS
        if v.unblocked < min_beams or v.centre_blocked:
            return OCCLUDED
    return NO_DETECTION


def _as_points(xy) -> tuple[np.ndarray, tuple]:
    a = np.asarray(xy, dtype=float)
    if a.shape[-1:] != (2,):
        raise ValueError(f"positions must have a last axis of 2 (x, y), got shape {a.shape}")
    return a.reshape(-1, 2), a.shape[:-1]


def _ray_hits(ox, oy, dx, dy, cx, cy, radius, min_range, max_range):
    """Range along unit rays (dx, dy) from (ox, oy) to circles (cx, cy) as the simulator casts it (inf for a miss), and the hits within [min_range, max_range]."""
    t = ray_circle_ranges(ox, oy, dx, dy, cx, cy, radius)
    return t, np.isfinite(t) & (t >= min_range) & (t <= max_range)


def visible_beams(laser_pose, target_xy, others_xy=(), radius: float = BARREL_RADIUS,
                  resolution: float = math.radians(0.5), *, fov: float = math.pi, min_range: float = 0.1,
                  max_range: float = 32.0, require_centre: bool = False, chunk: int = 2_000_000):
    """Beams of the LMS200 that hit a barrel at target_xy and are not blocked by barrels at others_xy (thesis 3.4.4).

    laser_pose (x, y, yaw) in the map frame; beams at yaw - fov/2 + k * resolution, k = 0 .. round(fov /
    resolution) (resolution in rad: 0.5 deg is 0.00873 rad). target_xy is (2,) or (..., 2): the count
    is returned per position, an int for a single one. others_xy is (K, 2), the same occluders for all
    positions, or (..., K, 2), one set per position. A beam counts when it meets the target's circle
    within [min_range, max_range] and no other circle nearer, exactly as rsb_sim.laser casts it. With
    require_centre, the count is 0 unless a beam within one increment of the target's centre
    direction is seen: the detector (fit_barrels) needs one, so a barrel is detectable when this
    count is at least min_beams. Work is done in chunks of about `chunk` beam-occluder pairs.
    """
    resolution = _finite("resolution", resolution)
    if not 0.0 < resolution <= 0.2:
        raise ValueError(f"resolution is the angle between beams in rad (0 < resolution <= 0.2; 0.5 deg = "
                         f"{math.radians(0.5):.5f} rad), got {resolution}")
    x0, y0, yaw = _laser_pose(laser_pose)
    targets, shape = _as_points(target_xy)
    others = np.asarray(others_xy, dtype=float)
    if others.size == 0:
        others = np.zeros((len(targets), 0, 2))
    elif others.ndim == 2 and others.shape[1] == 2:
        others = np.broadcast_to(others, (len(targets),) + others.shape)
    else:
        if others.shape[-1:] != (2,) or others.shape[:-2] != shape:
            raise ValueError(f"others_xy must be (K, 2) or {shape + ('K', 2)}, got shape {others.shape}")
        others = others.reshape(len(targets), -1, 2)
    n_beams = int(round(fov / resolution)) + 1
    angle_min = -fov / 2.0
    dist, bearing, alpha = angular_extent(x0, y0, yaw, targets, radius)
    lo = np.floor((bearing - alpha - angle_min) / resolution).astype(int) - 1
    hi = np.ceil((bearing + alpha - angle_min) / resolution).astype(int) + 1
    lo, hi = np.clip(lo, 0, n_beams - 1), np.clip(hi, 0, n_beams - 1)
    counts = np.zeros(len(targets), dtype=int)
    width = int(np.max(hi - lo, initial=-1)) + 1
    if width <= 0:
        return _shape_counts(counts, shape)
    k_occ = others.shape[1]
    step = max(1, chunk // max(1, width * max(1, k_occ)))
    for a in range(0, len(targets), step):
        b = min(len(targets), a + step)
        beam = lo[a:b, None] + np.arange(width)[None, :]
        inside = beam <= hi[a:b, None]
        ang = yaw + angle_min + resolution * beam
        dx, dy = np.cos(ang), np.sin(ang)
        t, hit = _ray_hits(x0, y0, dx, dy, targets[a:b, 0, None], targets[a:b, 1, None], radius, min_range,
                           max_range)
        hit &= inside
        seen = hit.copy()
        if k_occ:
            occ = others[a:b]
            t_occ, _ = _ray_hits(x0, y0, dx[:, :, None], dy[:, :, None], occ[:, None, :, 0], occ[:, None, :, 1],
                                 radius, 0.0, np.inf)
            seen &= ~np.any(t_occ < t[:, :, None], axis=2)
        counts[a:b] = seen.sum(axis=1)
        if require_centre:     # a beam within one increment of the centre's direction must be seen (as fit_barrels)
            centre = (bearing[a:b, None] - angle_min) / resolution
            counts[a:b] *= np.any(seen & (np.abs(beam - centre) <= 1.0), axis=1)
    return _shape_counts(counts, shape)


def _shape_counts(counts, shape):
    return int(counts[0]) if shape == () else counts.reshape(shape)


def scan_visibility(fs: FilteredScan, positions: Mapping[int, tuple[float, float]], radius: float = BARREL_RADIUS,
                    block_margin_m: float = 0.1) -> dict[int, tuple[int, int]]:
    """Per predicted barrel {id: (x, y)}: Visibility(beams of this scan that would hit it with nothing in front, of those
    not blocked, whether the beam toward its nearest point is blocked).

    A beam is blocked when this scan saw something nearer than the predicted barrel's surface by more
    than block_margin_m: a return that is nearer, too close (-inf) or unknown (NaN). The evidence is
    the scan itself, so other barrels, world features and unknown objects (a worker) all occlude.
    """
    ids = list(positions)
    if not ids:
        return {}
    pts = np.asarray([positions[i] for i in ids], dtype=float).reshape(-1, 2)
    x0, y0, yaw = fs.laser_pose
    n = fs.ranges.shape[0]
    inc = fs.angle_increment
    dist, bearing, alpha = angular_extent(x0, y0, yaw, pts, radius)
    centre = (bearing - fs.angle_min) / inc     # fractional beam index
    half = alpha / abs(inc)
    lo = np.clip(np.floor(centre - half).astype(int) - 1, 0, n - 1)
    width = int(np.max(np.ceil(2 * half), initial=0)) + 3
    beam = np.minimum(lo[:, None] + np.arange(width)[None, :], n - 1)
    dup = np.zeros(beam.shape, dtype=bool)
    dup[:, 1:] = beam[:, 1:] == beam[:, :-1]             # clipped at the scan's last beam
    ang = fs.angles[beam]
    t, hit = _ray_hits(x0, y0, np.cos(ang), np.sin(ang), pts[:, 0, None], pts[:, 1, None], radius,
                       fs.range_min, fs.range_max)
    hit &= ~dup
    r = fs.ranges[beam]
    with np.errstate(invalid="ignore"):
        blocked = np.isnan(r) | (r == -np.inf) | (np.isfinite(r) & (r < t - block_margin_m))
    free = hit.sum(axis=1)
    unblocked = (hit & ~blocked).sum(axis=1)
    # no unblocked beam within one increment of the centre's direction (the barrel's nearest point)
    centre_blocked = (free > 0) & ~np.any(hit & ~blocked & (np.abs(beam - centre[:, None]) <= 1.0), axis=1)
    return {i: Visibility(int(free[k]), int(unblocked[k]), bool(centre_blocked[k])) for k, i in enumerate(ids)}


# --------------------------------------------------------------------------- the pipeline


@dataclass(frozen=True)
class ScanResult:
    scan: FilteredScan
    detections: list            # [Detection]
    rejected: list              # [Rejected]
    association: Association | None = None

    def positions(self) -> dict[int, tuple[float, float]]:
        """{barrel id: (x, y)} of the associated barrels."""
        if self.association is None:
            return {}
        return {i: self.detections[j].xy for i, j in self.association.matches.items()}


class Localizer:
    """The whole pipeline for one scanner: filter, segment, fit, associate. Holds no state between scans."""

    def __init__(self, laser_pose, params: DetectorParams = DEFAULTS, gate_m: float = 0.5):
        self.laser_pose = _laser_pose(laser_pose)
        self.params = params
        self.gate_m = gate_m

    def detect(self, ranges, angle_min, angle_max, angle_increment, range_min, range_max) -> ScanResult:
        fs = filter_scan(ranges, angle_min, angle_max, angle_increment, range_min, range_max, self.laser_pose)
        segments = segment_scan(fs, self.params.jump_fixed_m, self.params.jump_frac)
        detections, rejected = fit_barrels(fs, segments, self.params)
        return ScanResult(fs, detections, rejected)

    def process(self, ranges, angle_min, angle_max, angle_increment, range_min, range_max,
                predictions: Mapping[int, tuple[float, float]]) -> ScanResult:
        """Detect, then associate to predictions {id: (x, y)}; not-visible reasons from this scan's evidence."""
        res = self.detect(ranges, angle_min, angle_max, angle_increment, range_min, range_max)
        assoc = associate(res.detections, predictions, self.gate_m)
        if assoc.not_visible:     # the scan's evidence for the barrels left without a detection
            vis = scan_visibility(res.scan, {i: predictions[i] for i in assoc.not_visible}, self.params.radius)
            reasons = {i: _reason(vis[i], self.params.min_beams) for i in assoc.not_visible}
            assoc = Association(assoc.matches, assoc.distances, reasons, assoc.unmatched)
        return ScanResult(res.scan, res.detections, res.rejected, assoc)


# --------------------------------------------------------------------------- 5. identification


class IdentificationError(ValueError):
    """The commanded motion cannot be told apart in the scan: no detection moved, several did, or one moved too little."""


def _pair_stayed(b: np.ndarray, a: np.ndarray, gate: float) -> list[tuple[int, int]]:
    """Pairs (index in b, index in a) of detections that stayed within gate (linear_sum_assignment)."""
    if not (len(a) and len(b)):
        return []
    cost = np.hypot(b[:, None, 0] - a[None, :, 0], b[:, None, 1] - a[None, :, 1])
    big = gate * (min(cost.shape) + 1) * 10.0
    rows, cols = linear_sum_assignment(np.where(cost <= gate, cost, big))
    return [(int(i), int(j)) for i, j in zip(rows, cols, strict=True) if cost[i, j] <= gate]


def _moved(b: np.ndarray, a: np.ndarray, min_motion_m: float, max_others_motion_m: float):
    """(index in b, index in a, stayed pairs) of the one detection that moved; IdentificationError otherwise."""
    if not 0 < max_others_motion_m < min_motion_m:
        raise ValueError(f"need 0 < max_others_motion_m < min_motion_m, got {max_others_motion_m} and {min_motion_m}")
    pairs = _pair_stayed(b, a, max_others_motion_m)
    stayed_b, stayed_a = {i for i, _ in pairs}, {j for _, j in pairs}
    new = [j for j in range(len(a)) if j not in stayed_a]
    gone = [i for i in range(len(b)) if i not in stayed_b]
    if not new and not gone:
        raise IdentificationError(f"no detection moved: all {len(a)} stayed within {max_others_motion_m} m")
    if len(new) > 1:
        where = ", ".join(f"({a[j, 0]:.2f}, {a[j, 1]:.2f})" for j in new)
        raise IdentificationError(f"{len(new)} detections moved (not within {max_others_motion_m} m of any earlier "
                                  f"one): {where}; expected exactly one")
    if len(gone) > 1:
        where = ", ".join(f"({b[i, 0]:.2f}, {b[i, 1]:.2f})" for i in gone)
        raise IdentificationError(f"{len(gone)} earlier detections are gone: {where}; expected exactly one")
    if not new:
        raise IdentificationError(f"the detection at ({b[gone[0], 0]:.2f}, {b[gone[0], 1]:.2f}) vanished and no new "
                                  "one appeared (occluded or out of view?)")
    if not gone:
        raise IdentificationError(f"a new detection appeared at ({a[new[0], 0]:.2f}, {a[new[0], 1]:.2f}) but none of "
                                  "the earlier ones is gone")
    i, j = gone[0], new[0]
    moved = float(np.hypot(*(a[j] - b[i])))
    if moved < min_motion_m:
        raise IdentificationError(f"the detection at ({b[i, 0]:.2f}, {b[i, 1]:.2f}) moved only {moved:.3f} m, less "
                                  f"than min_motion_m {min_motion_m} m")
    return i, j, pairs


def moved_detection(before: Sequence, after: Sequence, min_motion_m: float = 0.2,
                    max_others_motion_m: float = 0.05) -> int:
    """Index in `after` of the one detection that moved at least min_motion_m while every other stayed within max_others_motion_m.

    before, after: detections (Detection or (x, y)) of the scans before and after one barrel was
    commanded a distinctive motion. Detections that stayed are paired first (linear_sum_assignment
    within max_others_motion_m); exactly one detection of `after` and one of `before` must be left,
    at least min_motion_m apart. Anything else (none moved, two moved, one vanished or appeared, one
    moved too little) raises IdentificationError saying what was seen.
    """
    return _moved(_xy_array(before), _xy_array(after), min_motion_m, max_others_motion_m)[1]


class Identifier:
    """Which detection is which barrel, without ground truth: move one barrel at a time and see which detection answers.

    Usage by the lead: ``ident = Identifier(ids, detections)``; then while ``ident.next_barrel()`` is
    not None, command that barrel a distinctive motion (e.g. 0.3 m straight), wait for it to finish,
    and call ``ident.observe(new_detections)``. ``ident.result()`` is then {id: (x, y)}, the
    positions of the last scan. A failed observe (IdentificationError) changes nothing: command the
    same barrel again and observe again.
    """

    def __init__(self, barrel_ids: Sequence[int], detections: Sequence, min_motion_m: float = 0.2,
                 max_others_motion_m: float = 0.05):
        self.order = list(barrel_ids)
        if len(set(self.order)) != len(self.order):
            raise ValueError(f"barrel ids must be unique, got {self.order}")
        self.min_motion_m = min_motion_m
        self.max_others_motion_m = max_others_motion_m
        self.positions = _xy_array(detections)             # the current scan's detections
        self.ids: list[int | None] = [None] * len(self.positions)   # barrel id of each, None while unknown
        self._next = 0

    @property
    def unidentified(self) -> list[tuple[float, float]]:
        return [tuple(p) for p, i in zip(self.positions.tolist(), self.ids, strict=True) if i is None]

    @property
    def done(self) -> bool:
        return self._next >= len(self.order)

    def next_barrel(self) -> int | None:
        """The barrel to command next, None once every barrel is identified."""
        return None if self.done else self.order[self._next]

    def observe(self, detections: Sequence) -> int:
        """The scan after next_barrel()'s motion: assign it its detection; returns that detection's index."""
        if self.done:
            raise IdentificationError("every barrel is already identified")
        after = _xy_array(detections)
        i, j, pairs = _moved(self.positions, after, self.min_motion_m, self.max_others_motion_m)
        if self.ids[i] is not None:
            raise IdentificationError(f"the detection that moved belongs to barrel {self.ids[i]}, "
                                      f"not to barrel {self.order[self._next]}")
        ids_after: list[int | None] = [None] * len(after)
        for b, a in pairs:                               # the detections that stayed keep their identities
            ids_after[a] = self.ids[b]
        ids_after[j] = self.order[self._next]
        self.positions, self.ids = after, ids_after
        self._next += 1
        return j

    def result(self) -> dict[int, tuple[float, float]]:
        """{barrel id: (x, y)} from the last scan, once done."""
        if not self.done:
            raise IdentificationError(f"barrels {self.order[self._next:]} are not identified yet")
        return {i: (float(p[0]), float(p[1])) for p, i in zip(self.positions, self.ids, strict=True) if i is not None}


# --------------------------------------------------------------------------- 6. heading


@dataclass
class HeadingEstimator:
    """Heading of one barrel from consecutive laser fixes while it moves, fused with its odometry's rotation.

    The laser gives no heading, only positions; the barrel's odometry gives a yaw whose changes are
    good over short distances but whose offset is unknown at start (the barrel was placed by hand) and
    drifts. The state is a heading psi and its variance P:

    - every update, psi follows the odometry's yaw change (P grows by odom_drift_rad2_per_m per metre
      travelled);
    - once the fix has moved min_travel_m from the last anchor, the chord gives a measurement
      z = atan2(dy, dx) + (odometry rotation since the anchor) / 2 (on a constant-curvature arc the
      chord points half-way between the start and end headings), plus pi when driving in reverse.
      Its variance is 2 fix_sigma_m^2 / s^2 for a chord of length s. psi moves toward z by the weight
      w = P / (P + 2 fix_sigma_m^2 / s^2): a complementary blend weighted by travel (long chords and
      uncertain odometry trust the laser). The chord's end becomes the next anchor.

    Without odometry yaw (None), psi is the last chord's heading. heading is None until a first chord.
    """

    min_travel_m: float = 0.1
    fix_sigma_m: float = 0.005
    odom_drift_rad2_per_m: float = 0.05 ** 2
    heading: float | None = None
    variance: float = math.inf
    _anchor: tuple | None = field(default=None, repr=False)        # (x, y, odom yaw at the anchor)
    _last: tuple | None = field(default=None, repr=False)          # (x, y, odom yaw) of the last update

    def reanchor(self, fix_xy, odom_yaw: float | None = None) -> float | None:
        """A fix taken while the barrel's heading should not be measured (e.g. it turns in place or is held):
        follow the odometry's rotation since the last update and restart the chord here, without a chord measurement."""
        x, y = (float(v) for v in fix_xy)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"fix must be finite, got {fix_xy!r}")
        yaw = None if odom_yaw is None or not math.isfinite(float(odom_yaw)) else float(odom_yaw)
        if self._last is not None and self.heading is not None and yaw is not None and self._last[2] is not None:
            self.heading = float(wrap_angle(self.heading + wrap_angle(yaw - self._last[2])))
        self._last = self._anchor = (x, y, yaw)
        return self.heading

    def update(self, fix_xy, odom_yaw: float | None = None, reverse: bool = False) -> float | None:
        """One laser fix (x, y) with the odometry yaw of the same instant; reverse when the barrel drives backwards."""
        x, y = (float(v) for v in fix_xy)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"fix must be finite, got {fix_xy!r}")
        yaw = None if odom_yaw is None or not math.isfinite(float(odom_yaw)) else float(odom_yaw)
        if self._last is not None:
            lx, ly, lyaw = self._last
            if self.heading is not None and yaw is not None and lyaw is not None:
                self.heading = float(wrap_angle(self.heading + wrap_angle(yaw - lyaw)))
                self.variance += self.odom_drift_rad2_per_m * math.hypot(x - lx, y - ly)
        self._last = (x, y, yaw)
        if self._anchor is None:
            self._anchor = (x, y, yaw)
            return self.heading
        ax, ay, ayaw = self._anchor
        s = math.hypot(x - ax, y - ay)
        if s < self.min_travel_m:
            return self.heading
        z = math.atan2(y - ay, x - ax) + (math.pi if reverse else 0.0)
        if yaw is not None and ayaw is not None:
            z += 0.5 * float(wrap_angle(yaw - ayaw))
        r = 2.0 * self.fix_sigma_m ** 2 / (s * s)
        if self.heading is None or yaw is None:
            self.heading, self.variance = float(wrap_angle(z)), r
        else:
            w = self.variance / (self.variance + r) if math.isfinite(self.variance) else 1.0
            self.heading = float(wrap_angle(self.heading + w * float(wrap_angle(z - self.heading))))
            self.variance = (1.0 - w) * self.variance if math.isfinite(self.variance) else r
        self._anchor = (x, y, yaw)
        return self.heading
