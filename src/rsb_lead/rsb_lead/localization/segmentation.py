"""Scan segmentation (thesis 3.4.4): split the valid beams into runs at invalid beams and at range jumps."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scan_filter import FilteredScan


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
