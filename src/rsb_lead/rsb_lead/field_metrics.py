"""The field test's figures (thesis 6.3: max deviation from the desired path 23 cm, max final error 11 cm), from true trajectories and the plan.

ROS-free; `rsb analyze` computes them from a bag, the in-process field test and the campaign from
the plant. Deviation is the distance of the true centre from the barrel's planned path (the
curve, as the thesis measures it in Fig. 6-6), during the plan's execution; the final error is the
true centre against the target at the end; separation, collisions (centres closer than two
radii) and work-area violations are counted over the whole run. A NaN position is a barrel that is not
on the road (aboard the lead, in a moving work zone): it is never in contact, nearest or outside.
"""
from __future__ import annotations

import math

import numpy as np

from rsb_common.geometry import distance_to_polyline, points_in_polygon

THESIS = {"max_deviation_m": 0.23, "max_final_error_m": 0.11}


def plan_deviation(times, true_xy: dict, paths: dict, t_exec: tuple) -> dict:
    """id -> the largest distance (m) of its true position from its planned path while the plan executes (thesis
    6.3): times (T,), true_xy {id: (T, 2)}, paths {id: (m, 2)}, t_exec (start, end); 0 for a barrel without a path."""
    times = np.asarray(times, float)
    during = (times >= t_exec[0]) & (times <= t_exec[1])
    out = {}
    for i in sorted(true_xy):
        pts = np.asarray(true_xy[i])[during]
        out[i] = float(distance_to_polyline(pts, paths[i]).max()) if len(pts) and i in paths else 0.0
    return out


def field_figures(times, true_xy: dict, paths: dict, targets: dict, t_exec: tuple, work_area, radius: float,
                  completion_time_s=None, lower_bound_s=None) -> dict:
    """times (T,), true_xy {id: (T, 2)}, paths {id: (m, 2) planned path points}, targets {id: (x, y)},
    t_exec (start, end) of the plan's execution."""
    ids = sorted(true_xy)
    deviation = plan_deviation(times, true_xy, paths, t_exec)
    final = {i: float(math.hypot(*(np.asarray(true_xy[i])[-1] - targets[i]))) for i in ids if i in targets}
    xy = np.stack([np.asarray(true_xy[i]) for i in ids], axis=1)            # (T, N, 2)
    min_sep, collisions = math.inf, 0
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            d = np.linalg.norm(xy[:, a] - xy[:, b], axis=-1)
            if not np.isnan(d).all():
                min_sep = min(min_sep, float(np.nanmin(d)))
            touch = d < 2 * radius
            collisions += int(np.count_nonzero(touch[1:] & ~touch[:-1]) + (1 if touch[0] else 0))
    violations = 0
    for n in range(len(ids)):
        inside = points_in_polygon(xy[:, n], work_area) | np.isnan(xy[:, n, 0])
        violations += int(np.count_nonzero(~inside[1:] & inside[:-1]) + (0 if inside[0] else 1))
    return {"max_deviation_m": max(deviation.values(), default=0.0), "deviation_m": deviation,
            "max_final_error_m": max(final.values(), default=math.nan), "final_error_m": final,
            "min_separation_m": min_sep, "collisions": collisions, "work_area_violations": violations,
            "completion_time_s": completion_time_s, "lower_bound_s": lower_bound_s}
