"""Detector parameters and constants of the barrel localization (thesis 2.2: the LMS200; thesis 3.4.4: min_beams)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from rsb_common.scenario import RobotParams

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
        to a nearer one passes every other test. cast_visible_beams(require_centre=True) predicts this.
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
