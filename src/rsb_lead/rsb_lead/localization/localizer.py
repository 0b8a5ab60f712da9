"""The localization pipeline for one LMS200 scan (thesis 2.2, 3.4.4): filter, segment, fit, reject, associate."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from .association import Association, associate
from .circle_fit import fit_barrels
from .params import DEFAULTS, DetectorParams
from .scan_filter import FilteredScan, _laser_pose, filter_scan
from .segmentation import segment_scan
from .visibility import _reason, scan_visibility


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
