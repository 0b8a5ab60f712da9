"""Barrel localization from one LMS200 scan (thesis 2.2 and 3.4.4): filter, segment, fit, reject, associate, identify.

ROS-free (numpy and scipy only). The lead's SICK LMS200 (thesis 2.2) scans 180 degrees in one
plane; every barrel is a circle of known radius R (the scenario's robot.radius) of which the scanner sees only the near
arc. Thesis 3.4.4: "the sensor has a finite angular resolution, and a certain number of beams
should be projected to the barrel robot to find its global position" -- here that number is
``min_beams`` (default 3), and :func:`cast_visible_beams` counts them analytically for the planner's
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
from .association import Association, associate
from .circle_fit import Detection, Rejected, fit_barrels
from .heading import HeadingEstimator
from .identification import IdentificationError, Identifier, moved_detection
from .localizer import Localizer, ScanResult
from .params import BARREL_RADIUS, DEFAULTS, NO_DETECTION, OCCLUDED, RANGE_SIGMA, TOO_FEW_BEAMS, DetectorParams
from .scan_filter import FilteredScan, filter_scan
from .segmentation import Segments, segment_scan
from .visibility import Visibility, cast_visible_beams, scan_visibility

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
    "cast_visible_beams",
]
