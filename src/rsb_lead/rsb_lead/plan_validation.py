"""Plan validation, independent of the planner (thesis 3.2.1 constraints): separation, work area, visibility of moving barrels from a standing or moving laser, speed, at a fine time step.

ROS-free. It samples the plan's executed motion (Plan.sample, not the planner's own grids) every
`dt` seconds and checks every sample: the centre distance of every pair against the safety
distance, every barrel's centre inside the work-area polygon, the distance to the lead, every
moving barrel keeping at least min_beams laser beams on it by exact ray casting against every
barrel and the world features (rsb_common.raycast, not the planner's beam intervals), and
speeds (path speed, and the wheel speed of a turn in place) against the maximum.
"""
from __future__ import annotations

import math

import numpy as np

from rsb_common.geometry import points_in_polygon
from rsb_common.raycast import beam_angles, cast, circle_hits, world_geometry


class PlanInvalid(ValueError):
    """A plan that breaks a constraint; the message names the constraint, the barrels and the time."""


def validate(plan, work_area, features=(), dt: float = 0.05, raise_on_error: bool = False) -> dict:
    """The plan's executed motion checked with the laser standing at plan.config.laser_pose."""
    return validate_samples(plan.sample(dt), plan.config, work_area, features, dt, raise_on_error=raise_on_error)


def validate_samples(samples: dict, cfg, work_area, features=(), dt: float = 0.05, laser_poses=None,
                     raise_on_error: bool = False) -> dict:
    """The checks on sampled motion: samples id -> (T, 4) rows (t, x, y, yaw) on one time grid, dt apart.

    laser_poses: (T, 3) the laser's map pose at each sample (a lead that drives), or None for
    cfg.laser_pose throughout. Each moving barrel's beams are cast from where the laser is at that
    sample, and the lead's clearance is measured to it there.
    """
    ids = sorted(samples)
    t = samples[ids[0]][:, 0] if ids else np.zeros(0)
    xy = np.stack([samples[i][:, 1:3] for i in ids], axis=1) if ids else np.zeros((0, 0, 2))   # (T, N, 2)
    yaw = np.stack([samples[i][:, 3] for i in ids], axis=1) if ids else np.zeros((0, 0))
    if laser_poses is None:
        laser_poses = np.tile(np.asarray(cfg.laser_pose, float), (len(t), 1))
    laser_poses = np.asarray(laser_poses, float)
    if laser_poses.shape != (len(t), 3):
        raise ValueError(f"laser_poses must be ({len(t)}, 3), one pose per sample, got {laser_poses.shape}")
    problems = []
    # separation
    min_sep, worst = math.inf, None
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            d = np.linalg.norm(xy[:, a] - xy[:, b], axis=-1)
            k = int(np.argmin(d))
            if d[k] < min_sep:
                min_sep, worst = float(d[k]), (ids[a], ids[b], float(t[k]))
    if worst and min_sep < cfg.safety_distance - 1e-6:
        problems.append(f"separation: barrels {worst[0]} and {worst[1]} come {min_sep:.3f} m apart at t = "
                        f"{worst[2]:.2f} s (safety distance {cfg.safety_distance} m)")
    # work area
    inside = points_in_polygon(xy.transpose(1, 0, 2).reshape(-1, 2), work_area).reshape(len(ids), len(t))
    outside = [(ids[n], float(t[k])) for n, k in zip(*np.nonzero(~inside), strict=True)]
    if outside:
        problems.append(f"work area: barrel {outside[0][0]} leaves it at t = {outside[0][1]:.2f} s "
                        f"({len(outside)} samples outside)")
    # the lead robot
    if cfg.lead_clearance > 0 and len(ids):
        d = np.linalg.norm(xy - laser_poses[:, None, :2], axis=-1)
        if d.min() < cfg.lead_clearance - 1e-6:
            k, n = np.unravel_index(np.argmin(d), d.shape)
            problems.append(f"lead clearance: barrel {ids[n]} comes {d.min():.3f} m from the lead at t = {t[k]:.2f} s")
    # speed of the outer wheel: path speed plus yaw rate x D/2 (a turn in place is the second term alone)
    dxy = np.linalg.norm(np.diff(xy, axis=0), axis=-1) / dt if len(t) > 1 else np.zeros((0, len(ids)))
    dyaw = np.abs(np.diff(np.unwrap(yaw, axis=0), axis=0)) / dt * cfg.track_width / 2.0 if len(t) > 1 else dxy
    speed = dxy + dyaw if len(t) > 1 else dxy          # the outer wheel: path speed plus the turn's share
    limit = cfg.max_speed * 1.01            # 1 %: the finite differences over dt of a curved, accelerating motion
    if speed.size and speed.max() > limit:
        k, n = np.unravel_index(np.argmax(speed), speed.shape)
        problems.append(f"speed: barrel {ids[n]} at {speed.max():.3f} m/s at t = {t[k]:.2f} s "
                        f"(max {cfg.max_speed} m/s)")
    # visibility of moving barrels, by ray casting
    moving = np.zeros((len(t), len(ids)), bool)
    if len(t) > 1:
        moving[1:] |= (dxy > 1e-4) | (dyaw > 1e-4)
        moving[:-1] |= (dxy > 1e-4) | (dyaw > 1e-4)
    geo_circles, segments = world_geometry(features) if features else (np.zeros((0, 3)), np.zeros((0, 4)))
    hidden = []
    min_beams_seen = None
    for k in np.flatnonzero(moving.any(axis=1)):
        circles = np.vstack([np.column_stack([xy[k], np.full(len(ids), cfg.radius)]), geo_circles])
        lx, ly, lyaw = laser_poses[k]
        angles = beam_angles(lyaw, cfg.laser_resolution)
        ranges = cast(lx, ly, angles, circles, segments)
        ranges[ranges > cfg.laser_max_range] = np.inf
        hit = circle_hits(lx, ly, angles, ranges, circles[: len(ids)])
        for n in np.flatnonzero(moving[k]):
            beams = int((hit == n).sum())
            min_beams_seen = beams if min_beams_seen is None else min(min_beams_seen, beams)
            if beams < cfg.min_beams:
                hidden.append((ids[n], float(t[k]), beams))
    if hidden:
        i, tk, beams = hidden[0]
        problems.append(f"visibility: barrel {i} moves with only {beams} laser beams on it at t = {tk:.2f} s "
                        f"(needs {cfg.min_beams}; {len(hidden)} samples)")
    report = {"ok": not problems, "problems": problems, "min_separation_m": min_sep if ids else None,
              "in_work_area": not outside, "visibility_ok": not hidden, "speed_ok": not (speed.size and speed.max() > limit),
              "max_speed_mps": float(speed.max()) if speed.size else 0.0, "min_beams_on_moving": min_beams_seen,
              "dt_s": dt}
    if raise_on_error and problems:
        raise PlanInvalid("; ".join(problems))
    return report

