"""The formation guard (thesis 2.3.1, redundant position checks, kept up after the deployment): every scan, each placed barrel is OK, DISPLACED or MISSING.

ROS-free. A placed barrel is looked for at its place: the deployment's normal association (gate
around its latest fix) first, then, for one it lost, the same association among the unclaimed
detections, gated at search_radius around its place (a barrel struck a metre away is found again,
and is displaced, not missing). Policy (Deployment): a displaced barrel that is seen is re-placed; a missing one is
reported and the others hold.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from rsb_msgs.msg import BarrelProgress

from .localization import associate

NONE, OK, DISPLACED, MISSING = (BarrelProgress.GUARD_NONE, BarrelProgress.GUARD_OK, BarrelProgress.GUARD_DISPLACED,
                                BarrelProgress.GUARD_MISSING)
NAMES = {NONE: "not guarded", OK: "in place", DISPLACED: "displaced", MISSING: "missing"}


@dataclass(frozen=True)
class GuardConfig:
    tolerance: float = 0.15        # m: farther than this from its place, a placed barrel is displaced
    search_radius: float = 3.0     # m: a lost barrel is looked for among unclaimed detections this near its place
    max_replacements: int = 3      # re-placements after one deployment before the lead only reports


@dataclass(frozen=True)
class Verdict:
    state: int                     # OK, DISPLACED or MISSING
    distance: float                # m from its place (NaN when missing)

    def describe(self, barrel_id: int, tolerance: float) -> str:
        if self.state == MISSING:
            return f"barrel {barrel_id} missing: not seen within the search radius of its place"
        if self.state == DISPLACED:
            return f"barrel {barrel_id} displaced {self.distance:.2f} m from its place (tolerance {tolerance:g} m)"
        return f"barrel {barrel_id} in place ({self.distance * 100:.1f} cm)"


def reacquire(places: dict, detections, claimed, radius: float) -> dict:
    """{barrel id: detection index} for barrels lost by the association: the lead's association
    (localization.associate) of their `places` to the detections not yet `claimed`, gated at `radius`."""
    free = [j for j in range(len(detections)) if j not in claimed]
    if not places or not free:
        return {}
    matched = associate([detections[j] for j in free], places, radius).matches
    return {i: free[k] for i, k in matched.items()}


def judge(places: dict, seen: dict, tolerance: float) -> dict:
    """{id: Verdict} of the placed barrels: `seen` maps each to its fix in this scan, or None when not seen."""
    out = {}
    for i, place in places.items():
        fix = seen.get(i)
        if fix is None:
            out[i] = Verdict(MISSING, math.nan)
        else:
            dist = math.hypot(fix[0] - place[0], fix[1] - place[1])
            out[i] = Verdict(DISPLACED if dist > tolerance else OK, dist)
    return out
