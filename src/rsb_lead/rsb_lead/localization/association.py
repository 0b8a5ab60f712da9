"""Association of detections to predicted barrel positions (thesis 3.4.4) by linear_sum_assignment inside a gate."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from .scan_filter import _finite
from .visibility import _reason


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
    e.g. :func:`scan_visibility`, or two calls of :func:`cast_visible_beams`), TOO_FEW_BEAMS when even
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
