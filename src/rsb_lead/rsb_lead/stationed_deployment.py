"""A deployment from a lead that drives the shoulder (issue 13; thesis chapter 6 at each station): drive, stand and localize, deploy that station's barrels, drive on.

ROS-free. The lead follows its stationed plan (station_plan.plan_with_stations, computed before):

1. DRIVE: it sends its base the station's x (`drive_goal`) and waits the drive's profile time
   (rsb_common.lead_motion) plus `arrive_margin_s`. The barrels hold; the heartbeat keeps them armed.
2. SETTLE: it stands for `settle_s` and averages its own pose source (GNSS and odometry), then corrects
   that average with the barrels it has already placed and sees again, as landmarks
   (localization.landmarks.correct_pose: a 2-D Kabsch fit, fused with the average). The laser's pose
   for the station is the corrected pose composed with the mount (`laser_pose`).
3. DEPLOY: a Deployment of that station's barrels runs with the laser there. It starts from their drop
   tracks (deployment.dropped_track): the lead set them down itself and carries their identity, so it
   does not identify them again. The other barrels stand, in its scans, and occlude in its plan.
4. When that Deployment is done, its barrels' fixes become landmarks and the lead drives on. After the
   last station the formation guard of the last Deployment watches its barrels.

Retrieval (a plan with retrieve=True) runs the same way, the stations in reverse, each barrel back to its
drop spot. It starts from the deployment's tracks: every barrel is known where it stands, and every one
not yet retrieved is a landmark.

The interface is the Deployment's (phase, reason, tracks, tick, on_scan, on_odom, stop, ...), so the
lead node drives both the same way; its extra inputs are `on_lead_pose` and its outputs `drive_goal`,
`scan_pose` (the laser pose to turn this scan into the map frame with) and `localized` (the lead's
own pose at each station, for the record).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rsb_common.geometry import to_map_frame, to_robot_frame, wrap_angle
from rsb_common.lead_motion import profile_time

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
from .localization.landmarks import correct_pose

DRIVE, SETTLE, DEPLOY = "drive", "settle", "deploy"


@dataclass(frozen=True)
class StationConfig:
    settle_s: float = 2.0            # s the lead stands at a station before its deployment: its pose is averaged
    arrive_margin_s: float = 1.0     # s past the drive's profile time before the lead counts as arrived
    drive_timeout_s: float = 30.0    # s past that with no pose estimate near the station: the drive failed
    arrive_tolerance: float = 3.0    # m: how near the station the averaged pose must be (GNSS noise and drift)
    landmark_gate: float = 1.0       # m: a placed barrel matches a detection this near where the prior puts it
    landmark_sigma: float = 0.01     # m, 1 sigma of a laser fix of a barrel (the circle fit)

    def __post_init__(self):
        bad = [f"{k} must be a finite number > 0, got {v!r}" for k, v in vars(self).items()
               if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0)]
        if bad:
            raise ValueError("StationConfig: " + "; ".join(bad))


ON_THE_WAY, ARRIVED, LATE = "on the way", "arrived", "late"


def arrival(cfg: StationConfig, now: float, sent: float, took: float, pose, goal_x: float) -> str:
    """Where a drive of the lead's base to vehicle x goal_x stands (sent at `sent`, its profile time `took`): ARRIVED
    once the profile time and arrive_margin_s have passed and a pose estimate (time, (x, y, yaw), ...) under 1 s old
    lies within arrive_tolerance of it; LATE after drive_timeout_s more without that; else ON_THE_WAY."""
    if now < sent + took + cfg.arrive_margin_s:
        return ON_THE_WAY
    if pose is not None and now - pose[0] < 1.0 and abs(pose[1][0] - goal_x) <= cfg.arrive_tolerance:
        return ARRIVED
    return LATE if now > sent + took + cfg.drive_timeout_s else ON_THE_WAY


def laser_from_vehicle(vehicle_pose, mount) -> tuple:
    """The laser's map pose from the vehicle's pose and the laser's mount (x, y, yaw) in the vehicle frame."""
    x, y, yaw = to_map_frame(tuple(vehicle_pose), [tuple(mount)])[0]
    return float(x), float(y), float(yaw)


def vehicle_from_laser(laser_pose, mount) -> tuple:
    """The inverse of laser_from_vehicle."""
    yaw = float(wrap_angle(laser_pose[2] - mount[2]))
    c, s = math.cos(yaw), math.sin(yaw)
    return (float(laser_pose[0] - c * mount[0] + s * mount[1]), float(laser_pose[1] - s * mount[0] - c * mount[1]),
            yaw)


def mean_pose(poses) -> tuple:
    """Mean of (x, y, yaw) rows, the yaw as a circular mean."""
    a = np.asarray(poses, dtype=float)
    return (float(a[:, 0].mean()), float(a[:, 1].mean()),
            float(math.atan2(np.sin(a[:, 2]).mean(), np.cos(a[:, 2]).mean())))


class SubSequence:
    """A sequence of sub-deployments with the Deployment's interface (issue 13): what it reports is its steps'."""
    sub = None                            # the current step's deployment
    _steps: list                          # every step's deployment so far, in order (the current one last)

    def on_lead_twist(self, now: float, speed: float, yaw_rate: float, variances) -> None:
        """Its base's wheel speed and gyro rate: unused by a sequence that localizes itself standing."""

    def scan_pose_at(self, now: float) -> tuple:
        """The laser's map pose to read a scan taken at `now` with (a sequence that stands: its scan_pose)."""
        return self.scan_pose

    @property
    def plan(self):
        """The plan of the current step (the lead node publishes it), or None."""
        return self.sub.plan if self.sub is not None else None

    @property
    def t0(self):
        return self.sub.t0 if self.sub is not None else None

    @property
    def max_deviation(self) -> float:
        return max([d.max_deviation for d in self._steps] or [0.0])

    @property
    def final_errors(self) -> dict:
        """id -> m, each device's fixed final error to where its latest step took it."""
        out = {}
        for d in self._steps:
            out.update(d.final_errors)
        return out


class StationedSequence(SubSequence):
    """A deployment of the closure from its stationed plan (`stationed`, step `k` the latest begun): once done, its
    last step's formation guard watches."""
    stationed = None
    k = -1
    _phase = None

    @property
    def step(self):
        return self.stationed.steps[self.k] if 0 <= self.k < len(self.stationed.steps) else None

    @property
    def samples(self):
        return self.sub.samples if self.sub is not None else None

    @property
    def guard(self) -> dict:
        return self.sub.guard if self.sub is not None and self._phase == DONE else {}

    @property
    def guard_changed(self) -> bool:
        return bool(self.sub is not None and self._phase == DONE and self.sub.guard_changed)

    @guard_changed.setter
    def guard_changed(self, value: bool) -> None:
        if self.sub is not None:
            self.sub.guard_changed = value

    @property
    def places(self):
        return self.sub.places if self.sub is not None and self._phase == DONE else None


class StationedDeployment(StationedSequence):
    def __init__(self, scenario, plan, cfg: DeployConfig, planner_for, station: StationConfig | None = None,
                 work_area=None, tracks: dict | None = None):
        """plan: station_plan.StationedPlan of the scenario (it has a lead block); planner_for(laser_pose, targets,
        standing) -> a planner callable for that station's Deployment (starts -> future of its PlanResult);
        tracks: every barrel's track where it stands (a retrieval: the deployment's), else their drop tracks."""
        if scenario.lead is None:
            raise ValueError(f"{scenario.source}: a stationed deployment needs the scenario's lead block")
        self.scenario, self.stationed, self.cfg = scenario, plan, cfg
        self.station_cfg = station or StationConfig()
        self.planner_for = planner_for
        self.work_area = work_area
        self.mount = tuple(scenario.lead.laser_mount)
        self.noise = scenario.lead.pose_noise
        self.ids = sorted(plan.starts)
        # the lead set every barrel down itself: it knows them from the drop (identity carried, never re-identified)
        if tracks is not None:
            missing = [i for i in self.ids if i not in tracks or tracks[i].fix is None]
            if missing:
                raise ValueError(f"no fix of barrels {missing} to start from")
            self.tracks = {i: tracks[i] for i in self.ids}
        else:
            self.tracks = {i: dropped_track(plan.starts[i][:2], plan.starts[i][2]) for i in self.ids}
        # landmarks: barrels the laser has fixed that stand still (placed ones, or on a retrieval all not yet moved)
        self.landmark_ids = set(self.ids) if tracks is not None else set()
        # where each barrel goes: its target, or on a retrieval back to its drop spot
        self.goals = {i: tuple(plan.starts[i][:2]) if plan.retrieve else tuple(plan.targets[i]) for i in self.ids}
        self._phase, self.reason = IDLE, ""
        self.stage, self.k, self.sub = None, -1, None
        self._steps = []
        self.log, self.events = [], []
        self.drive_goal = None            # x (m, map) the lead's base drives to; None when it stands
        self._goal_sent = None            # (time, expected drive s) of the current drive
        self._pose = None                 # (time, (x, y, yaw), covariance 3x3) of the latest pose estimate
        self._samples = []                # pose estimates while settling
        self._settle_scans = []           # (scan pose, detections) while settling
        self._settle_since = None
        self.laser_pose = None            # the laser's pose for the station's deployment
        self.localized = []               # (time, station, vehicle pose, covariance, landmarks used) per station
        self.driven = 0.0                 # m the lead has driven by its plan (its drift grows with it)
        self._bias = (0.0, 0.0, 0.0)      # its pose source's error (corrected less raw) where landmarks last fixed it
        self._driven_at_fix = 0.0         # self.driven then (at the start: the lead starts where the scenario says)
        self._x_from = scenario.lead.start_x

    # -- the Deployment interface -------------------------------------------------------------
    @property
    def phase(self) -> str:
        if self._phase != EXECUTE:
            return self._phase
        if self.stage == DEPLOY and self.sub is not None and self.sub.phase != DONE:
            return self.sub.phase
        return EXECUTE                                 # driving, settling, or between stations

    def start(self, now: float, tracks: dict | None = None) -> None:
        """Begin with the drive to the first station (tracks: ignored, every barrel is known from its drop)."""
        self._phase = EXECUTE
        self.events.append((now, EXECUTE))
        if self._pose is not None:
            self._x_from = self._pose[1][0]
        elif self.stationed.retrieve:      # it stands where the deployment ended: the drive is timed at the first pose
            self._x_from = None
        self._next_station(now)

    def stop(self, now: float, reason: str) -> None:
        if self._phase not in (EXECUTE,) and self._phase != DONE:
            return
        if self.sub is not None and self.sub.phase in ACTIVE:
            self.sub.stop(now, reason)
        self.drive_goal = None
        self._phase, self.reason = STOPPED, reason
        self.events.append((now, STOPPED))
        self.log.append(("error", f"stopped: {reason}"))

    def _fail(self, now: float, reason: str) -> None:
        self.drive_goal = None
        self._phase, self.reason = FAILED, reason
        self.events.append((now, FAILED))
        self.log.append(("error", f"failed: {reason}"))

    def on_lead_pose(self, now: float, pose, covariance) -> None:
        """The lead's own pose estimate (x, y, yaw) from its GNSS and odometry, with its 3x3 covariance."""
        p = tuple(float(v) for v in pose)
        if not all(math.isfinite(v) for v in p):
            return
        self._pose = (now, p, np.asarray(covariance, dtype=float))
        if self.stage == SETTLE:
            self._samples.append(p)

    @property
    def scan_pose(self) -> tuple:
        """The laser's map pose to read this scan with: the station's once settled, else from the latest estimate."""
        if self.stage == DEPLOY or (self._phase == DONE and self.laser_pose is not None):
            return self.laser_pose
        if self._pose is not None:
            return laser_from_vehicle(self._pose[1], self.mount)
        return tuple(self.scenario.laser.pose)

    def on_scan(self, now: float, detections, scan_pose=None) -> None:
        """A scan's detections, in the map frame by scan_pose (default: the current scan_pose)."""
        if self.sub is not None and (self.stage == DEPLOY or self._phase == DONE):
            self.sub.on_scan(now, detections)
        elif self.stage == SETTLE:
            self._settle_scans = [(scan_pose or self.scan_pose, list(detections))]    # the newest scan counts

    def on_odom(self, barrel_id: int, pose, stamp: float, rates) -> None:
        if barrel_id in self.tracks:
            take_odometry(self.tracks[barrel_id], pose, stamp, rates)

    def on_acknowledged(self, barrel_id: int, now: float) -> None:
        if self.sub is not None and barrel_id in self.sub.tracks:
            self.sub.on_acknowledged(barrel_id, now)

    def on_refused(self, barrel_id: int, now: float, detail: str = "") -> None:
        if self.sub is not None and barrel_id in self.sub.tracks:
            self.sub.on_refused(barrel_id, now, detail)

    def on_status(self, now: float, barrel_id: int, fault_flags: int) -> None:
        if fault_flags & STOP_FAULTS and self._phase == EXECUTE:
            self.stop(now, f"barrel {barrel_id} reports fault flags 0x{fault_flags:x}")

    def progress(self, now: float) -> dict:
        out = {i: (0.0, math.nan) for i in self.ids}
        for d in self._steps:
            out.update(d.progress(now))
        return out

    def limiting(self, now: float) -> tuple[int, str]:
        if self.stage == DEPLOY and self.sub is not None and self._phase == EXECUTE:
            return self.sub.limiting(now)
        if self._phase == EXECUTE and self.step is not None:
            what = "driving to" if self.stage == DRIVE else "localizing itself at"
            return 0, f"the lead is {what} station {self.k + 1} of {len(self.stationed.steps)}"
        return 0, ""

    # -- the sequence -------------------------------------------------------------------------
    def tick(self, now: float) -> list:
        if self._phase == DONE:
            return self._drain(self.sub.tick(now)) if self.sub is not None else []
        if self._phase != EXECUTE:
            return []
        if self.stage == DRIVE:
            self._drive(now)
            return []
        if self.stage == SETTLE:
            self._settle(now)
            return []
        cmds = self._drain(self.sub.tick(now))
        if self.sub.phase == DONE:
            self.landmark_ids |= set(self.step.barrels)      # fixed by the laser where they now stand
            self.log.append(("info", f"station {self.k + 1} of {len(self.stationed.steps)} done: barrels "
                                     f"{list(self.step.barrels)}"))
            if self.k + 1 >= len(self.stationed.steps):
                self._phase = DONE
                self.events.append((now, DONE))
            else:
                self._next_station(now)
        elif self.sub.phase in (FAILED, STOPPED):
            reason = f"station {self.k + 1}: {self.sub.reason}"
            if self.sub.phase == FAILED:
                self._fail(now, reason)
            else:
                self._phase, self.reason = STOPPED, reason
                self.events.append((now, STOPPED))
        return cmds

    def _drain(self, cmds: list) -> list:
        if self.sub is not None:
            self.log += self.sub.log
            self.sub.log.clear()
        return cmds

    def _next_station(self, now: float) -> None:
        self.k += 1
        st = self.step
        self.stage, self.drive_goal = DRIVE, float(st.vehicle_x)
        x_now = self._pose[1][0] if self._pose is not None else self._x_from
        self._goal_sent = (now, None if x_now is None else self._drive_time(x_now))
        if self._x_from is not None:
            self.driven += abs(st.vehicle_x - self._x_from)
        self._x_from = st.vehicle_x
        took = f"{self._goal_sent[1]:.1f} s" if self._goal_sent[1] is not None else "timed at its first pose fix"
        self.log.append(("info", f"driving to station {self.k + 1} of {len(self.stationed.steps)} at x = "
                                 f"{st.vehicle_x:.1f} m for barrels {list(st.barrels)} ({took})"))

    def _drive_time(self, x_from: float) -> float:
        lead = self.scenario.lead
        return profile_time(abs(self.step.vehicle_x - x_from), lead.max_speed, lead.max_accel)

    def _drive(self, now: float) -> None:
        sent, took = self._goal_sent
        c = self.station_cfg
        if took is None:
            if self._pose is not None:
                took = self._drive_time(self._pose[1][0])
                self.driven += abs(self.step.vehicle_x - self._pose[1][0])
                self._goal_sent = (sent, took)
            elif now > sent + c.drive_timeout_s:
                self._fail(now, f"the lead has no pose estimate {now - sent:.0f} s after it set off for station "
                                f"{self.k + 1}")
                return
            else:
                return
        where = arrival(c, now, sent, took, self._pose, self.drive_goal)
        if where == ARRIVED:
            self.stage, self.drive_goal = SETTLE, None
            self._samples, self._settle_scans, self._settle_since = [], [], now
        elif where == LATE:
            at = f"at x = {self._pose[1][0]:.1f} m" if self._pose is not None else "with no pose estimate"
            self._fail(now, f"the lead did not reach station {self.k + 1} (x = {self.step.vehicle_x:.1f} m): it is "
                            f"{at} {now - sent:.0f} s after it set off")

    def _settle(self, now: float) -> None:
        if now - self._settle_since < self.station_cfg.settle_s or len(self._samples) < 3:
            return
        st, n = self.step, len(self._samples)
        raw = mean_pose(self._samples)
        # the pose source's error as the last station measured it carries over; it drifts with the distance since
        vehicle = (raw[0] + self._bias[0], raw[1] + self._bias[1], float(wrap_angle(raw[2] + self._bias[2])))
        cov = (self._pose[2] if self._pose is not None else np.eye(3)) / n
        nz = self.noise          # the drift the lead allows for, from its localization's spec (the scenario's)
        d = max(self.driven - self._driven_at_fix, 1.0)
        cov = cov + np.diag([(nz.scale_error_sigma * d) ** 2 + nz.heading_walk ** 2 * d ** 3 / 3.0] * 2
                            + [nz.heading_walk ** 2 * d])
        prior = laser_from_vehicle(vehicle, self.mount)
        used = 0
        placed = {i: self.tracks[i].fix for i in sorted(self.landmark_ids - set(st.barrels))
                  if self.tracks[i].fix is not None}
        if len(placed) >= 2 and self._settle_scans:
            scan_pose, dets = self._settle_scans[-1]
            if dets:
                observed = to_robot_frame(scan_pose, np.array([(q.x, q.y) for q in dets]))
                known = np.array([placed[i] for i in sorted(placed)])
                corr = correct_pose(observed, known, prior, cov, gate_m=self.station_cfg.landmark_gate,
                                    sigma_m=self.station_cfg.landmark_sigma)
                if corr is not None:
                    prior, cov = tuple(float(v) for v in corr.pose), np.asarray(corr.covariance)
                    used = len(corr.observed)
        self.laser_pose = prior
        localized = vehicle_from_laser(prior, self.mount)
        if used:
            self._bias = (localized[0] - raw[0], localized[1] - raw[1], float(wrap_angle(localized[2] - raw[2])))
            self._driven_at_fix = self.driven
        self.localized.append((now, self.k, localized, cov, used))
        self.log.append(("info", f"station {self.k + 1}: the lead localized itself at ({localized[0]:.2f}, "
                                 f"{localized[1]:.2f}, {math.degrees(localized[2]):.1f} deg) from {n} pose fixes"
                         + (f" and {used} placed barrels" if used else "")))
        targets = {i: self.goals[i] for i in st.barrels}
        standing = {i: tr.fix for i, tr in self.tracks.items() if i not in targets and tr.fix is not None}
        self.sub = Deployment(list(st.barrels), self.cfg, self.planner_for(self.laser_pose, targets, standing),
                              self.work_area)
        self._steps.append(self.sub)
        self.sub.start(now, {i: self.tracks[i] for i in st.barrels})
        self.stage = DEPLOY
