"""The lead's moving-zone sequence (issue 13; thesis 1.1: barrels that follow the work crew): each shift of rsb_lead.moving_zone run when due, with the Deployment's interface.

ROS-free. For each shift, once the activity area has advanced to it (`due_s`, zone time from `start`):

1. TO_SHOULDER: a StationedDeployment drives the rearmost device onto the shoulder row (pickup).
2. LOAD: the lead drives its base beside it (`drive_goal`) and asks its loader to take it aboard
   (`loader`: ("load", id, None)); the base answers with `on_loader`. From then on the device rides on the
   lead: it is neither commanded nor a landmark.
3. ACROSS: a StationedDeployment steps every taper device but the last across to its new slot.
4. CARRY: the lead drives to the new front column and asks its loader to set the device down there
   (("unload", id, (x, y, yaw))). It knows the device from the drop, its identity carried: its track is
   a dropped track whose first commands reset the barrel's pose (it was carried, its odometry was not).
5. TO_SLOT: a StationedDeployment drives it across to its slot at the tangent's front.

The step plans (station_plan.plan_moves) come from `plan_for(current, goals, lead_x, dropped)`, a future,
so that the lead node plans in its worker. The record of each shift is `records` (ShiftRecord), and
`taper_slots` lists, with its time, every change of the taper slots a device may stand on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from rsb_common.lead_motion import profile_time

from .deployment import DONE, EXECUTE, FAILED, IDLE, STOP_FAULTS, STOPPED, dropped_track
from .stationed_deployment import (
    ARRIVED,
    LATE,
    StationConfig,
    StationedDeployment,
    SubSequence,
    arrival,
    laser_from_vehicle,
)

WAIT, TO_SHOULDER, LOAD, ACROSS, CARRY, TO_SLOT = "wait", "to shoulder", "load", "across", "carry", "to slot"
LOADER_TIMEOUT_S = 60.0          # s the loader may take to answer before the sequence fails


@dataclass
class ShiftRecord:
    k: int
    due_s: float                  # zone time it was due
    began_s: float                # zone time the lead began it
    loaded_s: float = math.nan    # the rearmost device aboard
    across_done_s: float = math.nan   # the taper's devices across
    dropped_s: float = math.nan   # the device set down beside the front column
    done_s: float = math.nan      # the device at its new slot
    phase: str = EXECUTE
    reason: str = ""

    @property
    def cycle_s(self) -> float:
        return self.done_s - self.began_s


class ZoneSequence(SubSequence):
    def __init__(self, scenario, zone, cfg, planner_for, plan_for, tracks: dict, shifts: int,
                 station: StationConfig | None = None, work_area=None):
        """zone: moving_zone.MovingZonePlan; planner_for: each station's planner (StationedDeployment's);
        plan_for(current, goals, lead_x, dropped) -> a future of station_plan.plan_moves; tracks: every device
        where it stands in layout 0 (the deployment's); shifts: how many to run."""
        if shifts < 1:
            raise ValueError(f"shifts must be >= 1, got {shifts}")
        missing = [i for i in zone.holders if i not in tracks or tracks[i].fix is None]
        if missing:
            raise ValueError(f"no fix of devices {missing} to start the moving zone from")
        self.scenario, self.zone, self.cfg = scenario, zone, cfg
        self.planner_for, self.plan_for, self.station, self.work_area = planner_for, plan_for, station, work_area
        self.tracks, self.shifts = tracks, shifts
        self.ids = sorted(tracks)
        self.holders = tuple(zone.holders)
        self.aboard: int | None = None
        self._phase, self.reason = IDLE, ""
        self.stage, self.k, self.sub, self.shift = None, 0, None, None
        self.zone_t0 = None              # the lead's time the zone began (zone time 0)
        self.records: list = []
        lat = zone.lattice
        self.taper_slots = [(0.0, {self.holders[j]: [lat.slot(0, j)] for j in range(lat.taper)})]
        self.log, self.events, self.localized = [], [], []
        self._goal = None                # x (m) the base drives to while loading or carrying
        self.loader = None               # (op, id, pose): the request the base is carrying out
        self._pending = None             # (future, what) of a step plan
        self._pose = None                # (time, (x, y, yaw), covariance) of the lead's latest estimate
        self._drive = None               # (sent, took) of the current drive
        self._loader_since = None
        self._sub_localized = 0          # the current step's self-localizations taken into `localized`
        self._steps = []                 # every step's StationedDeployment, in order

    # -- the Deployment interface -------------------------------------------------------------
    @property
    def phase(self) -> str:
        if self._phase == EXECUTE and self.sub is not None and self.sub.phase in (FAILED, STOPPED):
            return self.sub.phase
        return self._phase

    @property
    def drive_goal(self):
        """x (m, map) the lead's base drives to, or None when it stands."""
        if self._phase != EXECUTE:
            return None
        if self.sub is not None and self.stage in (TO_SHOULDER, ACROSS, TO_SLOT):
            return self.sub.drive_goal
        return self._goal

    @property
    def scan_pose(self):
        if self.sub is not None and self.stage in (TO_SHOULDER, ACROSS, TO_SLOT):
            return self.sub.scan_pose
        if self._pose is not None:
            return laser_from_vehicle(self._pose[1], tuple(self.scenario.lead.laser_mount))
        return self.scenario.lead.laser_pose_at(self.scenario.lead.start_x)

    @property
    def guard(self) -> dict:
        return {}

    @property
    def guard_changed(self) -> bool:
        return False

    @guard_changed.setter
    def guard_changed(self, value: bool) -> None:
        pass

    def progress(self, now: float) -> dict:
        out = {i: (0.0, math.nan) for i in self.ids}
        if self.sub is not None:
            out.update(self.sub.progress(now))
        return out

    def limiting(self, now: float) -> tuple[int, str]:
        """(barrel, why) that holds the zone up now: the current step's, the loader's device, or the next shift."""
        if self._phase != EXECUTE:
            return 0, ""
        if self._pending is not None:
            return 0, f"shift {self.k}: planning ({self._pending[1]})"
        if self.stage == WAIT:
            return 0, f"shift {self.k} due in {self.shift.due_s - (now - self.zone_t0):.0f} s"
        if self.stage in (LOAD, CARRY):
            what = "driving to" if self._goal is not None else "loading" if self.stage == LOAD else "setting down"
            return self.shift.freed, f"shift {self.k}: the lead is {what} device {self.shift.freed}"
        return self.sub.limiting(now) if self.sub is not None else (0, "")

    def start(self, now: float, tracks: dict | None = None) -> None:
        self._phase, self.zone_t0 = EXECUTE, now
        self.events.append((now, EXECUTE))
        self._next_shift(now)

    def stop(self, now: float, reason: str) -> None:
        if self._phase != EXECUTE:
            return
        if self.sub is not None:
            self.sub.stop(now, reason)
        self._end(now, STOPPED, reason)

    def on_lead_pose(self, now: float, pose, covariance) -> None:
        p = tuple(float(v) for v in pose)
        if not all(math.isfinite(v) for v in p):
            return
        self._pose = (now, p, covariance)
        if self.sub is not None:
            self.sub.on_lead_pose(now, pose, covariance)

    def on_scan(self, now: float, detections, scan_pose=None) -> None:
        if self.sub is not None and self.stage in (TO_SHOULDER, ACROSS, TO_SLOT):
            self.sub.on_scan(now, detections, scan_pose)

    def on_odom(self, barrel_id: int, pose, stamp: float, rates) -> None:
        if self.sub is not None and self.stage in (TO_SHOULDER, ACROSS, TO_SLOT):
            self.sub.on_odom(barrel_id, pose, stamp, rates)

    def on_acknowledged(self, barrel_id: int, now: float) -> None:
        if self.sub is not None:
            self.sub.on_acknowledged(barrel_id, now)

    def on_refused(self, barrel_id: int, now: float, detail: str = "") -> None:
        if self.sub is not None:
            self.sub.on_refused(barrel_id, now, detail)

    def on_status(self, now: float, barrel_id: int, fault_flags: int) -> None:
        if fault_flags & STOP_FAULTS and self._phase == EXECUTE and barrel_id != self.aboard:
            self.stop(now, f"barrel {barrel_id} reports fault flags 0x{fault_flags:x}")

    def on_loader(self, now: float, ok: bool, detail: str = "") -> None:
        """The base's answer to `loader`: done, or why not."""
        if self.loader is None or self._phase != EXECUTE:
            return
        op, i, pose = self.loader
        self.loader = None
        if not ok:
            self._end(now, FAILED, f"the loader could not {op} device {i}: {detail}")
            return
        rec = self.records[-1]
        if op == "load":
            self.aboard, rec.loaded_s = i, now - self.zone_t0
            self.log.append(("info", f"shift {self.k}: device {i} aboard"))
            self._plan(now, ACROSS, self.shift.across)
        else:
            self.tracks[i] = dropped_track(pose[:2], pose[2], now=now, carried=True)
            self.aboard, rec.dropped_s = None, now - self.zone_t0
            self.log.append(("info", f"shift {self.k}: device {i} set down at ({pose[0]:.2f}, {pose[1]:.2f})"))
            self._plan(now, TO_SLOT, {i: self.shift.slot}, dropped=(i,))

    # -- the sequence -------------------------------------------------------------------------
    def tick(self, now: float) -> list:
        if self._phase != EXECUTE:
            return []
        if self._pending is not None:
            self._await_plan(now)
            return []
        if self.stage == WAIT:
            if now - self.zone_t0 >= self.shift.due_s:
                self._begin_shift(now)
            return []
        if self.stage in (LOAD, CARRY):
            self._drive_and_load(now)
            return []
        if self.sub is None:
            return []
        cmds = self.sub.tick(now)
        self.log += self.sub.log
        self.sub.log.clear()
        self.localized += self.sub.localized[self._sub_localized:]
        self._sub_localized = len(self.sub.localized)
        if self.sub.phase == DONE:
            self._step_done(now)
        elif self.sub.phase in (FAILED, STOPPED):
            self._end(now, self.sub.phase, f"shift {self.k} ({self.stage}): {self.sub.reason}")
        return cmds

    def _next_shift(self, now: float) -> None:
        if self.k >= self.shifts:
            self._end(now, DONE, "")
            return
        self.k += 1
        self.shift = self.zone.shift(self.k, self.holders)
        self.stage, self.sub = WAIT, None
        self.log.append(("info", f"shift {self.k} of {self.shifts} due at zone time {self.shift.due_s:.0f} s"))

    def _begin_shift(self, now: float) -> None:
        sh, lat, h = self.shift, self.zone.lattice, self.holders
        self.records.append(ShiftRecord(self.k, sh.due_s, now - self.zone_t0))
        self.taper_slots.append((now, {**{i: [lat.slot(self.k - 1, j + 1), lat.slot(self.k, j)]
                                          for j, i in enumerate(h[1:lat.taper])},
                                       h[0]: [], h[lat.taper]: [lat.slot(self.k, lat.taper - 1)]}))
        self._plan(now, TO_SHOULDER, {sh.freed: sh.pickup})

    def _current(self) -> dict:
        return {i: (*tr.fix, tr.heading.heading) for i, tr in self.tracks.items() if i != self.aboard}

    def _plan(self, now: float, stage: str, goals: dict, dropped=()) -> None:
        lead_x = self._pose[1][0] if self._pose is not None else self.scenario.lead.start_x
        self.stage, self.sub = stage, None
        self._pending = (self.plan_for(self._current(), goals, lead_x, dropped), stage)

    def _await_plan(self, now: float) -> None:
        fut, stage = self._pending
        if not fut.done():
            return
        self._pending = None
        try:
            plan = fut.result()
        except ValueError as exc:
            self._end(now, FAILED, f"shift {self.k} ({stage}): no plan: {exc}")
            return
        if not plan.report["ok"]:
            self._end(now, FAILED, f"shift {self.k} ({stage}): the plan is invalid: "
                                   f"{'; '.join(plan.report['problems'])}")
            return
        self.sub = StationedDeployment(self.scenario, plan, self.cfg, self.planner_for, self.station,
                                       self.work_area, tracks=self.tracks)
        self._sub_localized = 0
        self._steps.append(self.sub)
        if self._pose is not None:
            self.sub.on_lead_pose(*self._pose)
        self.sub.start(now)

    def _step_done(self, now: float) -> None:
        sh, rec, lat = self.shift, self.records[-1], self.zone.lattice
        self.sub = None
        if self.stage == TO_SHOULDER:
            self._go(now, LOAD, sh.pickup[0])
        elif self.stage == ACROSS:
            rec.across_done_s = now - self.zone_t0
            self.taper_slots.append((now, {i: [lat.slot(self.k, j)] for j, i in enumerate(self.holders[1:lat.taper])}))
            self._go(now, CARRY, sh.drop[0])
        else:                                               # TO_SLOT: the shift is done
            rec.done_s, rec.phase = now - self.zone_t0, DONE
            self.holders = sh.holders
            self.log.append(("info", f"shift {self.k} done in {rec.cycle_s:.0f} s"))
            self._next_shift(now)

    def _go(self, now: float, stage: str, x: float) -> None:
        lead = self.scenario.lead
        self.stage, self._goal = stage, float(x)
        x_now = self._pose[1][0] if self._pose is not None else lead.start_x
        self._drive = (now, profile_time(abs(x - x_now), lead.max_speed, lead.max_accel))
        self._loader_since = None

    def _drive_and_load(self, now: float) -> None:
        c = self.station or StationConfig()
        if self._goal is not None:
            where = arrival(c, now, *self._drive, self._pose, self._goal)
            if where == LATE:
                self._end(now, FAILED, f"shift {self.k}: the lead did not reach x = {self._goal:.1f} m")
            if where != ARRIVED:
                return
            self._goal = None
            sh = self.shift
            self.loader = ("load", sh.freed, None) if self.stage == LOAD else ("unload", sh.freed, sh.drop)
            self._loader_since = now
        elif self.loader is not None and now - self._loader_since > LOADER_TIMEOUT_S:
            self._end(now, FAILED, f"shift {self.k}: the loader did not answer within {LOADER_TIMEOUT_S:g} s")

    def _end(self, now: float, phase: str, reason: str) -> None:
        self._goal, self.loader = None, None
        self._phase, self.reason = phase, reason
        if self.records and self.records[-1].phase == EXECUTE:
            self.records[-1].phase, self.records[-1].reason = phase, reason
        self.events.append((now, phase))
        if phase != DONE:
            self.log.append(("error", f"moving zone {phase}: {reason}"))
