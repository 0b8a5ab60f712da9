"""Events of the simulated world (rsb_msgs/SimEvent): barrel-barrel contact and barrels leaving the work area, reported on change.

ROS-free and vectorized: all pairwise centre distances at once, and an even-odd ray-crossing
test of every barrel centre against the work-area polygon.
"""
from __future__ import annotations

import numpy as np

from rsb_common.geometry import points_in_polygon
from rsb_msgs.msg import SimEvent


class WorldMonitor:
    def __init__(self, ids, work_area, radius: float):
        self.ids = list(ids)
        self.area = np.asarray(work_area, dtype=float)
        self.contact_distance = 2.0 * radius
        n = len(self.ids)
        self.touching = np.zeros((n, n), bool)
        self.inside = np.ones(n, bool)
        self.contacts = 0

    def update(self, poses, on_road=None) -> list[tuple[int, list[int], str]]:
        """Compare with the previous call; return (kind, barrel ids, detail) for every change. on_road: per barrel,
        False for one that is not on the road (aboard the lead): it touches nothing and stays inside."""
        xy = np.asarray(poses, dtype=float)[:, :2]
        road = np.ones(len(xy), bool) if on_road is None else np.asarray(on_road, bool)
        d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
        touching = np.triu((d < self.contact_distance) & road[:, None] & road[None, :], 1)
        events = []
        for i, j in zip(*np.nonzero(touching & ~self.touching), strict=False):
            self.contacts += 1
            events.append((SimEvent.CONTACT, [self.ids[i], self.ids[j]],
                           f"barrels {self.ids[i]} and {self.ids[j]} in contact: centres {d[i, j]:.3f} m apart "
                           f"(< {self.contact_distance:.2f} m)"))
        for i, j in zip(*np.nonzero(self.touching & ~touching), strict=False):
            events.append((SimEvent.CONTACT_END, [self.ids[i], self.ids[j]],
                           f"barrels {self.ids[i]} and {self.ids[j]} separated ({d[i, j]:.3f} m)"))
        self.touching = touching
        inside = points_in_polygon(xy, self.area) | ~road
        for k in np.nonzero(self.inside & ~inside)[0]:
            events.append((SimEvent.LEFT_WORK_AREA, [self.ids[k]],
                           f"barrel {self.ids[k]} left the work area at ({xy[k, 0]:.2f}, {xy[k, 1]:.2f})"))
        for k in np.nonzero(~self.inside & inside)[0]:
            events.append((SimEvent.ENTERED_WORK_AREA, [self.ids[k]], f"barrel {self.ids[k]} is back in the work area"))
        self.inside = inside
        return events
