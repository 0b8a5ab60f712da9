"""A deployment from a lead that drives through and stops only where it must (issue 13; thesis chapter 6 per barrel, with the laser moving), ROS-free.

It executes a "drive" plan of station_plan.plan_with_stations: one step per barrel, each with the
interval of laser x from which all of its points are covered (StationStep.interval).

- A step begins when the lead's estimated laser x enters its interval, while the lead drives: a
  Deployment of that barrel starts from its drop track (the lead set it down itself, so it is not
  identified again). Steps run side by side; each one's Deployment gets every scan and picks its
  own barrel by the gate.
- The lead's base is sent the barrier (`drive_goal`): the far end of the interval of every step
  not yet done, less the mount's offset. The set of those steps only shrinks, so the barrier only
  moves on; the base brakes to stop there only when a step is still under way when it gets there.
- Every scan is read with the lead's pose at the scan's instant (`scan_pose_at`): its pose fixes
  filtered with its base's wheel speed (localization.lead_filter, a constant-velocity Kalman
  filter per axis: along the road the lead's max_accel, across it CROSS_ACCEL, in yaw YAW_ACCEL)
  and predicted to then. The
  shipped highway scenarios give the lead an RTK pose (2 cm, 0.1 deg); no landmark correction runs
  while it drives (a StationedDeployment's does at each stop).
- Done when every step's Deployment is done; the last one's formation guard then watches its barrel.
"""
from __future__ import annotations

import math
from dataclasses import replace

from .deployment import (
    ACTIVE,
    DONE,
    EXECUTE,
    FAILED,
    IDLE,
    STOP_FAULTS,
    STOPPED,
    DeployConfig,
    Deployment,
    dropped_track,
    take_odometry,
)
from .localization.lead_filter import LeadPoseFilter
from .stationed_deployment import StationedSequence, laser_from_vehicle

CROSS_ACCEL = 0.02      # m/s^2: the lead's white acceleration across its line (it drives the shoulder line)
YAW_ACCEL = 0.005       # rad/s^2: likewise in yaw
STEP_BEGIN_TOL = 1e-6   # m


class DriveThroughDeployment(StationedSequence):
    def __init__(self, scenario, plan, cfg: DeployConfig, planner_for, work_area=None):
        """plan: a "drive" StationedPlan (its steps carry their intervals); planner_for(laser_pose, targets,
        standing) -> a planner for a step's Deployment (StationedDeployment's)."""
        if scenario.lead is None:
            raise ValueError(f"{scenario.source}: a drive-through deployment needs the scenario's lead block")
        if plan.mode != "drive" or plan.retrieve:
            raise ValueError("DriveThroughDeployment runs a deployment planned with mode 'drive' "
                             f"(got mode {plan.mode!r}{', a retrieval' if plan.retrieve else ''})")
        missing = [k for k, st in enumerate(plan.steps) if st.interval is None]
        if missing:
            raise ValueError(f"DriveThroughDeployment: steps {missing} have no interval")
        self.scenario, self.stationed = scenario, plan
        self.cfg = replace(cfg, rest_average=True)     # each scan's lead pose is its own: average at rest
        self.planner_for, self.work_area = planner_for, work_area
        self.mount = tuple(scenario.lead.laser_mount)
        self.offset = scenario.lead.laser_pose_at(0.0)[0]        # laser x less the vehicle's
        self.ids = sorted(plan.starts)
        self.tracks = {i: dropped_track(plan.starts[i][:2], plan.starts[i][2]) for i in self.ids}
        self.goals = {i: tuple(plan.targets[i]) for i in self.ids}
        self._phase, self.reason = IDLE, ""
        self.k = -1                        # the latest step begun
        self.sub = None                    # the latest step's Deployment
        self._steps: list = []             # every begun step's Deployment, in order
        self._running: dict = {}           # step index -> its Deployment, while not done
        self.log, self.events, self.localized = [], [], []
        self.filter = LeadPoseFilter((scenario.lead.max_accel, CROSS_ACCEL, YAW_ACCEL))
        self._newest = None                # the newest pose fix
        self.drive_goal = None
        self.x_end = float(plan.track[1][-1])           # vehicle x the plan ends at (mid its last step's interval)

    # -- the Deployment interface -------------------------------------------------------------
    @property
    def phase(self) -> str:
        return self._phase

    def start(self, now: float, tracks: dict | None = None) -> None:
        """Set off (tracks: ignored, every barrel is known from its drop)."""
        self._phase = EXECUTE
        self.events.append((now, EXECUTE))
        self.log.append(("info", f"driving through {len(self.stationed.steps)} steps to x = {self.x_end:.1f} m, "
                                 "stopping only where a step is still under way"))
        self._begin_steps(now)
        self._set_goal()

    def stop(self, now: float, reason: str) -> None:
        if self._phase not in (EXECUTE, DONE):
            return
        for d in self._running.values():
            if d.phase in ACTIVE:
                d.stop(now, reason)
        self._end(now, STOPPED, reason)

    def on_lead_pose(self, now: float, pose, covariance) -> None:
        """A pose fix of the lead's source at time `now` (its stamp)."""
        p = tuple(float(v) for v in pose)
        if not all(math.isfinite(v) for v in p):
            return
        self.filter.update(now, p, covariance)
        self._newest = p

    def on_lead_twist(self, now: float, speed: float, yaw_rate: float, variances) -> None:
        """Its base's wheel speed (m/s along its heading) and gyro yaw rate (rad/s) at time `now`, with their
        variances (speed, yaw rate)."""
        if self._newest is None or not all(math.isfinite(float(v)) for v in (speed, yaw_rate, *variances)):
            return
        yaw = self._newest[2]
        vv, wv = (float(v) for v in variances)
        self.filter.update_rates(now, (speed * math.cos(yaw), speed * math.sin(yaw), yaw_rate), (vv, vv, wv))

    def vehicle_pose_at(self, now: float):
        """The lead's estimated vehicle pose at `now`, or None before its first fix."""
        return self.filter.pose_at(now)

    @property
    def scan_pose(self) -> tuple:
        """The laser's map pose by the newest fix (scan_pose_at gives it at a scan's instant)."""
        if self._newest is not None:
            return laser_from_vehicle(self._newest, self.mount)
        return self.scenario.lead.laser_pose_at(self.scenario.lead.start_x)

    def scan_pose_at(self, now: float) -> tuple:
        v = self.vehicle_pose_at(now)
        return laser_from_vehicle(v, self.mount) if v is not None else self.scan_pose

    def on_scan(self, now: float, detections, scan_pose=None) -> None:
        """A scan's detections in the map frame: to every step under way (or, once done, the last one's guard)."""
        dets = list(detections)
        for d in (self._running.values() if self._phase == EXECUTE else [self.sub] if self.sub is not None else []):
            d.on_scan(now, dets)

    def on_odom(self, barrel_id: int, pose, stamp: float, rates) -> None:
        if barrel_id in self.tracks:
            take_odometry(self.tracks[barrel_id], pose, stamp, rates)

    def _holder(self, barrel_id: int):
        for d in reversed(self._steps):
            if barrel_id in d.tracks:
                return d
        return None

    def on_acknowledged(self, barrel_id: int, now: float) -> None:
        d = self._holder(barrel_id)
        if d is not None:
            d.on_acknowledged(barrel_id, now)

    def on_refused(self, barrel_id: int, now: float, detail: str = "") -> None:
        d = self._holder(barrel_id)
        if d is not None:
            d.on_refused(barrel_id, now, detail)

    def on_status(self, now: float, barrel_id: int, fault_flags: int) -> None:
        if fault_flags & STOP_FAULTS and self._phase == EXECUTE:
            self.stop(now, f"barrel {barrel_id} reports fault flags 0x{fault_flags:x}")

    def progress(self, now: float) -> dict:
        out = {i: (0.0, math.nan) for i in self.ids}
        for d in self._steps:
            out.update(d.progress(now))
        return out

    def limiting(self, now: float) -> tuple[int, str]:
        """The oldest step under way holds the lead's barrier; before any, the drive to the first step."""
        if self._phase != EXECUTE:
            return 0, ""
        if self._running:
            k = min(self._running)
            return self._running[k].limiting(now)
        return 0, f"the lead is driving to step {self.k + 2} of {len(self.stationed.steps)}"

    # -- the sequence -------------------------------------------------------------------------
    def tick(self, now: float) -> list:
        if self._phase == DONE:
            return self._drain(self.sub.tick(now)) if self.sub is not None else []
        if self._phase != EXECUTE:
            return []
        self._begin_steps(now)
        cmds = []
        for k in sorted(self._running):
            d = self._running[k]
            cmds += self._drain(d.tick(now), d)
            if d.phase == DONE:
                del self._running[k]
                self.log.append(("info", f"step {k + 1} of {len(self.stationed.steps)} done: barrels "
                                         f"{list(self.stationed.steps[k].barrels)}"))
            elif d.phase in (FAILED, STOPPED):
                reason = f"step {k + 1}: {d.reason}"
                for other in self._running.values():
                    if other is not d and other.phase in ACTIVE:
                        other.stop(now, reason)
                self._end(now, d.phase, reason)
                return cmds
        if self.k + 1 >= len(self.stationed.steps) and not self._running:
            self._phase, self.drive_goal = DONE, None
            self.events.append((now, DONE))
            return cmds
        self._set_goal()
        return cmds

    def _drain(self, cmds: list, d=None) -> list:
        d = d or self.sub
        if d is not None:
            self.log += d.log
            d.log.clear()
        return cmds

    def _begin_steps(self, now: float) -> None:
        """Begin, in order, every step whose interval the laser has entered."""
        vehicle = self.vehicle_pose_at(now)
        if vehicle is None:
            return
        pose = laser_from_vehicle(vehicle, self.mount)
        steps = self.stationed.steps
        while self.k + 1 < len(steps) and pose[0] >= steps[self.k + 1].interval[0] - STEP_BEGIN_TOL:
            self.k += 1
            st = steps[self.k]
            targets = {i: self.goals[i] for i in st.barrels}
            standing = {i: tr.fix for i, tr in self.tracks.items() if i not in targets and tr.fix is not None}
            d = Deployment(list(st.barrels), self.cfg, self.planner_for(tuple(st.laser_pose), targets, standing),
                           self.work_area)
            self.sub = d
            self._steps.append(d)
            self._running[self.k] = d
            d.start(now, {i: self.tracks[i] for i in st.barrels})
            self.localized.append((now, self.k, vehicle, self.filter.covariance_at(now), 0))
            self.log.append(("info", f"step {self.k + 1} of {len(steps)} begins with the laser at x = {pose[0]:.1f} m "
                                     f"(its interval {st.interval[0]:.1f} to {st.interval[1]:.1f} m): barrels "
                                     f"{list(st.barrels)}"))

    def _set_goal(self) -> None:
        """The barrier: the far end of every step not yet done (vehicle x), at most x_end."""
        steps = self.stationed.steps
        open_ = [k for k in range(len(steps)) if k > self.k or k in self._running]
        self.drive_goal = float(min([self.x_end] + [steps[k].interval[1] - self.offset for k in open_]))

    def _fail(self, now: float, reason: str) -> None:
        """Fail before or while it runs (the lead node: a goal refused after the check, no radio link)."""
        for d in self._running.values():
            if d.phase in ACTIVE:
                d.stop(now, reason)
        self._end(now, FAILED, reason)

    def _end(self, now: float, phase: str, reason: str) -> None:
        self.drive_goal = None
        self._phase, self.reason = phase, reason
        self.events.append((now, phase))
        self.log.append(("error", f"{phase}: {reason}"))
