"""The lead base's loader (issue 13, the moving work zone; thesis 1.1: barrels that follow the work crew): a barrel taken aboard from beside the standing vehicle, or set down on the road where the lead says.

ROS-free. One job at a time, `duration_s` long, and only while the vehicle stands:

- load: the barrel must stand within `reach_m` of the vehicle's centre. When the job ends it rides on
  the lead: the plant keeps it at ABOARD_Y, far beyond the laser's reach and any work area, and
  `aboard` names it (the simulator then reports it as not on the road: NaN ground truth, no
  contact, no work-area exit);
- unload: the drop pose must lie within `reach_m` of the vehicle's centre. When the job ends the
  barrel stands on the road where it landed: the drop pose off by up to `drop_jitter_m` on each axis
  and `drop_yaw_jitter` in yaw (uniform), as a barrel dropped from a moving lead lands.

Its wheels are not turned by either job, so its own odometry does not see the ride: the lead resets the
barrel's pose with its first command after the drop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

LOAD, UNLOAD = "load", "unload"
ABOARD_Y = 1.0e4                 # m, map y where the plant keeps a barrel that rides on the lead
DROP_JITTER_M = 0.05             # m, each axis, uniform: where a set-down (or dropped) barrel lands
DROP_YAW_JITTER = math.radians(3.0)      # rad, uniform: how it is turned


@dataclass(frozen=True)
class LoaderParams:
    duration_s: float = 5.0      # s the vehicle stands for one job
    reach_m: float = 3.0         # m from the vehicle's centre to the barrel (load) or the drop spot (unload)
    drop_jitter_m: float = DROP_JITTER_M
    drop_yaw_jitter: float = DROP_YAW_JITTER

    def __post_init__(self):
        for name in ("duration_s", "reach_m", "drop_jitter_m", "drop_yaw_jitter"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"loader {name} must be finite and >= 0, got {v!r}")


@dataclass
class Job:
    op: str                      # LOAD or UNLOAD
    index: int                   # the barrel's index in the plant
    done_at: float               # s of sim time
    drop: tuple | None = None    # (x, y, yaw) for UNLOAD


class Loader:
    def __init__(self, params: LoaderParams, rng):
        self.params, self.rng = params, rng
        self.aboard: set[int] = set()            # plant indices of the barrels riding on the lead
        self.job: Job | None = None

    def request(self, t: float, op: str, index: int, drop, vehicle_pose, vehicle_standing: bool,
                barrel_xy) -> str:
        """Start a job at sim time t; '' if taken, else why not (nothing changes then)."""
        if self.job is not None:
            return f"the loader is busy ({self.job.op} of barrel index {self.job.index})"
        if not vehicle_standing:
            return "the vehicle is moving: the loader works only while it stands"
        reach = self.params.reach_m
        vx, vy = float(vehicle_pose[0]), float(vehicle_pose[1])
        if op == LOAD:
            if index in self.aboard:
                return "it is aboard already"
            d = math.hypot(barrel_xy[0] - vx, barrel_xy[1] - vy)
            if not d <= reach:
                return f"it stands {d:.2f} m from the vehicle (the loader reaches {reach:g} m)"
            self.job = Job(LOAD, index, t + self.params.duration_s)
            return ""
        if op == UNLOAD:
            if index not in self.aboard:
                return "it is not aboard"
            drop = tuple(float(v) for v in drop)
            if not all(math.isfinite(v) for v in drop):
                return f"the drop pose {drop} is not finite"
            d = math.hypot(drop[0] - vx, drop[1] - vy)
            if not d <= reach:
                return f"the drop pose is {d:.2f} m from the vehicle (the loader reaches {reach:g} m)"
            self.job = Job(UNLOAD, index, t + self.params.duration_s, drop)
            return ""
        return f"unknown loader operation {op!r} ({LOAD!r} or {UNLOAD!r})"

    def remaining(self, t: float) -> float:
        return max(0.0, self.job.done_at - t) if self.job is not None else 0.0

    def poll(self, t: float, displace) -> Job | None:
        """At sim time t: end the job if it is due, moving the barrel with displace(index, (x, y, yaw)); the job."""
        job = self.job
        if job is None or t < job.done_at - 1e-9:
            return None
        self.job = None
        if job.op == LOAD:
            self.aboard.add(job.index)
            displace(job.index, (0.0, ABOARD_Y, 0.0))
        else:
            p, u = self.params, self.rng.uniform
            x, y, yaw = job.drop
            self.aboard.discard(job.index)
            displace(job.index, (x + u(-p.drop_jitter_m, p.drop_jitter_m), y + u(-p.drop_jitter_m, p.drop_jitter_m),
                                 yaw + u(-p.drop_yaw_jitter, p.drop_yaw_jitter)))
        return job
