"""The road a scenario closes (MUTCD 6C/6F lane lines, thesis 1.1) and the laser's field of view, as map-frame polylines for the plots and the live view.

ROS-free. The lines come from the scenario's lane closure (edge_y, lane_width, lanes, side) and its
world features labelled "curb"; the laser's fan uses the scan's own beam angles (raycast.beam_angles).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .raycast import beam_angles


@dataclass(frozen=True)
class RoadLine:
    kind: str                  # 'edge' (a road edge line), 'lane' (a line between lanes), 'curb'
    points: tuple              # ((x, y), ...) m, map frame


def _x_span(scenario) -> tuple[float, float]:
    xs = [p[0] for p in scenario.world.work_area]
    for f in scenario.world.features:
        xs += [p[0] for p in f.points]
    return float(min(xs)), float(max(xs))


def road_lines(scenario) -> list[RoadLine]:
    """The closure's edge and lane lines across the scenario's x span, then its curbs (none without a lane closure)."""
    x0, x1 = _x_span(scenario)
    lines = []
    c = scenario.lane_closure
    if c is not None:
        sign = 1.0 if c.side == "right" else -1.0          # the lanes lie to the left of a right edge line
        for k in range(c.lanes + 1):
            y = c.edge_y + sign * k * c.lane_width
            kind = "edge" if k in (0, c.lanes) else "lane"
            lines.append(RoadLine(kind, ((x0, y), (x1, y))))
    for f in scenario.world.features:
        if f.kind == "line" and f.label == "curb":
            lines.append(RoadLine("curb", tuple((float(x), float(y)) for x, y in f.points)))
    return lines


def laser_fan(pose, max_range: float, beams: int = 37) -> np.ndarray:
    """The LMS200's 180-degree field of view at max_range from its map pose (x, y, yaw): a closed (beams + 2, 2) outline."""
    x, y, yaw = (float(v) for v in pose)
    a = beam_angles(yaw, np.pi / (beams - 1), beams)
    arc = np.column_stack([x + max_range * np.cos(a), y + max_range * np.sin(a)])
    return np.vstack([[x, y], arc, [x, y]])
