"""Identification of the barrels at start (thesis 3.4.4): the detection that moved while the others stayed is the commanded barrel."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from .association import _xy_array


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
