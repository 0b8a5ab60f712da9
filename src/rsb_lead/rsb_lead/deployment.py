"""The lead's deployment sequence (thesis 2.3 and 3.5): identify the barrels, plan, send each its segment every period, monitor, correct the final positions.

ROS-free: lead_node feeds it scans' detections, the barrels' odometry yaw and statuses, and sends
the commands tick() returns; the in-process field test drives the same object. Phases:

- identify: with every barrel seen in one scan, command them one at a time a short relative move
  straight ahead (BarrelCommand.relative: no fix yet) and see which detection answers
  (localization.Identifier); the move's direction is the barrel's first heading;
- plan: the global planner (planner.plan_scenario) from the identified poses, in a worker the
  caller provides (it takes seconds; the heartbeat must go on);
- execute: at the start of period k every barrel gets segment k of the plan with its latest
  laser fix as the measured pose: MOVE to the path point the plan reaches, TURN_IN_PLACE, or HOLD;
- monitor, every scan: a fix farther than deviation_limit from the plan, a moving barrel unseen for
  lost_timeout, or a barrel's fault flag stops everything (the caller turns run-enable off);
- correct: after the plan, short MOVEs from fresh fixes to the targets, one per period, until
  every barrel is within final_tolerance or max_corrections rounds were tried;
- done, or failed / stopped with the reason;
- guard, once done (formation_guard): every scan, each barrel is in place, displaced (beyond
  guard tolerance) or missing; a displaced barrel that is seen is re-placed (replace: it is nudged
  straight ahead for its heading, as in identification, then plan, execute and correct again from
  the known barrels); a missing one is reported and the others hold.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from rsb_common import time_law
from rsb_common.geometry import carried, inside_or_near, wrap_angle
from rsb_common.odometry_buffer import OdometryBuffer
from rsb_msgs.msg import BarrelCommand, BarrelStatus, LeadState

from . import formation_guard as fg
from .lead_interfaces import PHASE_NAMES
from .localization import HeadingEstimator, IdentificationError, Identifier, associate
from .travel_scale import TravelScale

# Barrel faults that stop the whole team (BarrelStatus.FAULT_*, kept equal by a test).
STOP_FAULTS = BarrelStatus.FAULT_DISCREPANCY | BarrelStatus.FAULT_WHEEL_STATE_STALE

# Phase names of the LeadState.PHASE_* codes (lead_interfaces.PHASE_NAMES: the one mapping).
IDENTIFY, PLAN, EXECUTE, CORRECT, DONE, FAILED, STOPPED, IDLE, REPLACE = (PHASE_NAMES[c] for c in (
    LeadState.PHASE_IDENTIFY, LeadState.PHASE_PLAN, LeadState.PHASE_EXECUTE, LeadState.PHASE_CORRECT,
    LeadState.PHASE_DONE, LeadState.PHASE_FAILED, LeadState.PHASE_STOPPED, LeadState.PHASE_IDLE,
    LeadState.PHASE_REPLACE))
ACTIVE = (IDENTIFY, PLAN, EXECUTE, CORRECT, REPLACE)     # a fault or an operator's stop stops these
MAX_ODOM_LAG = 0.5   # s: past its newest pose, odometry is carried by its twist for this long at most (a turn ends)
FIX_GAP = 0.25       # s: a barrel's fixes this far apart at most are interpolated between (a scan is 27 ms)
FUSE_WAIT = 0.6      # s: a fix waits this long at most for the odometry of its instant before its heading update


@dataclass(frozen=True)
class DeployConfig:
    period: float = 5.0               # s, one command per barrel per period (thesis: 0.2 Hz)
    nudge_distance: float = 0.15      # m, identification move straight ahead
    nudge_duration: float = 2.0       # s
    nudge_settle: float = 0.6         # s after the nudge before the scan is used
    identify_timeout: float = 20.0    # s waiting for every barrel in one scan
    gate: float = 0.5                 # m, association gate around the predicted position
    deviation_limit: float = 0.5      # m, fix against the plan before a global stop
    lost_timeout: float = 2.0         # s without a fix of a moving barrel before a global stop
    final_tolerance: float = 0.05     # m
    max_corrections: int = 3
    correction_duration: float = 4.0  # s per correction move
    settle: float = 1.0               # s after the last period before the first correction fix
    rest_average: bool = False        # corrections judge a barrel by the mean of its fixes over the settle (else
                                      # its latest): a lead that reads scans while it drives (drive_through)
    tangent_waypoints: bool = True    # MOVEs impose the path's heading at the waypoint (order-3 local path)
    time_law: int = time_law.TRAPEZOID  # in every command; the same as the plan's (PlannerConfig.time_law)
    guard: fg.GuardConfig = fg.GuardConfig()   # after done: tolerance, search radius, re-placements


@dataclass
class Command:
    barrel_id: int
    mode: int
    measured: tuple                   # (x, y, yaw) map frame (ignored when relative)
    waypoint: tuple                   # (x, y, yaw) map frame, or {R} when relative
    duration: float
    relative: bool = False
    use_waypoint_yaw: bool = False    # order-3 local path: arrive tangent to the global path
    time_law: int = time_law.TRAPEZOID  # stamped by Deployment.tick with DeployConfig.time_law
    reset_pose: bool = False          # the barrel takes `measured` without its discrepancy check (re-placement)
    measured_time: float = 0.0        # s, the instant `measured` is of (the barrel carries it on by its odometry; 0: none)


@dataclass
class BarrelTrack:
    fix: tuple | None = None          # (x, y) latest laser fix
    fix_time: float = -math.inf
    heading: HeadingEstimator = field(default_factory=HeadingEstimator)
    odom_yaw: float | None = None
    odom: tuple | None = None         # the barrel's dead reckoning (x, y, yaw) in its continuous odom frame
    odom_at_fix: tuple | None = None  # its value at the latest fix's instant (from odom_history)
    odom_stamp: float | None = None   # s, the barrel's stamp of that odometry (it crossed the radio since)
    odom_rates: tuple = (0.0, 0.0)    # (v m/s, omega rad/s): its twist then
    odom_history: OdometryBuffer = field(default_factory=lambda: OdometryBuffer(max_extrapolation_s=MAX_ODOM_LAG))
    fixes: OdometryBuffer = field(default_factory=lambda: OdometryBuffer(max_extrapolation_s=0.0))  # (x, y, 0) by time
    # fixes not yet fused into the heading, waiting for the odometry of their instant: (t, (x, y), chord, reverse)
    pending: deque = field(default_factory=deque)
    # the lead set the barrel down away from where its odometry knows (it carried it): its commands reset its pose
    # until it acknowledges one, so that its discrepancy check does not fire on the lead's own doing
    reposition: bool = False

    def odom_when(self, t: float) -> tuple | None:
        """The barrel's odometry (x, y, yaw) at time t: interpolated in its history, carried past its newest pose;
        the latest odometry taken when there is no history (a track built by hand)."""
        return self.odom_history.at(t) if len(self.odom_history) else self.odom

    def fuse(self, force_before: float = -math.inf) -> None:
        """The pending fixes into the heading estimate, oldest first, each with the odometry of its own instant: once
        that has arrived (interpolated), or for a fix older than force_before, carried by the newest twist (its
        odometry is lost). A chord is a heading update, else the fix re-anchors (the odometry's rotation only). A chord
        paired with a forecast odometry is a forecast's error in the heading for good: it waits for the real one."""
        newest = self.odom_history.newest
        while self.pending:
            t, xy, chord, reverse = self.pending[0]
            if newest is not None and t > newest[0] and t >= force_before:
                return
            self.pending.popleft()
            odom = self.odom_when(t)
            yaw = odom[2] if odom is not None else None
            if chord:
                self.heading.update(xy, yaw, reverse=reverse, odom_xy=odom[:2] if odom is not None else None)
            elif self.heading.heading is not None:
                self.heading.reanchor(xy, yaw)

    def set_fix(self, xy, t: float) -> None:
        """A laser fix of instant t, paired with the odometry of that instant, into the fix history."""
        self.fix, self.fix_time, self.odom_at_fix = (float(xy[0]), float(xy[1])), float(t), self.odom_when(t)
        self.fixes.add(t, (*self.fix, 0.0))
    travel: TravelScale = field(default_factory=TravelScale)   # true over dead-reckoned travel (travel_scale)


class Deployment:
    def __init__(self, ids, cfg: DeployConfig = DeployConfig(), planner=None, work_area=None):
        self.ids = sorted(ids)
        self.work_area = work_area        # detections outside it (a worker, a parked car) are not barrels
        self.cfg = cfg
        self.planner = planner            # starts {id: (x, y, yaw)} -> PlanResult; called through plan_runner
        self.phase = IDLE
        self.reason = ""
        self.tracks = {i: BarrelTrack() for i in self.ids}
        self.plan = None                  # planner.PlanResult
        self.t0 = None                    # start of the plan's period 0
        self.log = []                     # (level, text) for the caller
        self.events = []                  # (time, phase) transitions
        self._ident = None
        self._nudge_sent = None           # when the nudge of the barrel being identified was sent
        self._nudge_odom = None           # that barrel's odometry then (for its travel scale)
        self._return_sent = None          # when every barrel was sent its nudge back
        self.acked = {}                   # barrel -> when it last acknowledged a new command (on_acknowledged)
        self.refused = {}                 # barrel -> (when, why) it last refused a command (on_refused)
        self._nudge_tries = 0
        self._phase_since = 0.0
        self._period_sent = -1
        self._corrections = 0
        self._next_correction = None
        self._rest_since = math.inf       # from then on the barrels stand for a correction's check (rest_average)
        self._rest = {}                   # id -> [(x, y)] its fixes since then
        self._pending_plan = None
        self._detections = []
        self._scan_time = -math.inf
        self.max_deviation = 0.0
        self.final_errors = {}            # id -> m, fix to target, once corrections ended
        self.samples = None               # plan sampled at 0.1 s for monitoring
        self.places = None                # {id: (x, y)} once done: what the formation guard watches
        self.guard = {}                   # {id: formation_guard.Verdict} of the latest scan while done
        self.guard_changed = False        # a verdict changed in the latest scan (the caller reports at once)
        self.replacements = 0
        self._replace = None              # the re-placement in progress: ids, index, nudge end, fix before
        self._guard_note = None           # why the guard does not re-place (logged once)

    # -- inputs -----------------------------------------------------------------------------
    def start(self, now: float, tracks: dict | None = None) -> None:
        """Begin: identify the barrels, or, given the tracks of an earlier deployment (every barrel known, e.g. to
        retrieve them), plan at the next tick from their fixes."""
        if tracks is not None and all(t.fix is not None and t.heading.heading is not None for t in tracks.values()):
            self.tracks = tracks
            self._enter(PLAN, now)
            self._pending_plan = None
            return
        self._enter(IDENTIFY, now)

    def stop(self, now: float, reason: str) -> None:
        if self.phase not in (DONE, FAILED, STOPPED):
            self.reason = reason
            self._enter(STOPPED, now)
            self.log.append(("error", f"deployment stopped: {reason}"))

    def on_odom(self, barrel_id: int, pose, stamp: float, rates: tuple[float, float]) -> None:
        """The barrel's reported dead-reckoned pose (x, y, yaw) stamped on its clock, with its twist (v, omega)."""
        if barrel_id in self.tracks:
            take_odometry(self.tracks[barrel_id], pose, stamp, rates)

    def on_acknowledged(self, barrel_id: int, now: float) -> None:
        """The barrel's status acknowledged a newer command than before (BarrelStatus.last_accepted_seq)."""
        self.acked[barrel_id] = now
        if barrel_id in self.tracks:
            self.tracks[barrel_id].reposition = False

    def on_refused(self, barrel_id: int, now: float, detail: str = "") -> None:
        """The barrel refused a command newer than any it accepted (BarrelStatus.last_rejected_seq)."""
        self.refused[barrel_id] = (now, detail)

    def _refused_since(self, ids, sent: float) -> list:
        """'barrel i: why' for each barrel of ids that refused a command at or after `sent`."""
        return [f"barrel {i}: {self.refused[i][1]}" for i in ids if i in self.refused and self.refused[i][0] >= sent]

    def _move_end(self, ids, sent: float) -> float | None:
        """When a short move sent at `sent` has ended for every barrel of ids and its scan can be used: nudge_duration
        + nudge_settle after the last of them acknowledged it (a lossy radio delays a command, and its
        retransmission, by up to seconds); None until every one has."""
        acks = [self.acked.get(i, -math.inf) for i in ids]
        if min(acks) < sent:
            return None
        return max(acks) + self.cfg.nudge_duration + self.cfg.nudge_settle

    def on_status(self, now: float, barrel_id: int, fault_flags: int) -> None:
        if fault_flags & STOP_FAULTS and self.phase in ACTIVE:
            self.stop(now, f"barrel {barrel_id} reports fault flags 0x{fault_flags:x}")

    def on_scan(self, now: float, detections) -> None:
        """A scan's barrel detections (localization.Detection); fixes go to the barrels they associate with."""
        if self.work_area is not None:       # a barrel at the edge may fit just outside
            keep = inside_or_near([(d.x, d.y) for d in detections], self.work_area, 0.3)
            detections = [d for d, k in zip(detections, keep, strict=True) if k]
        self._detections, self._scan_time = list(detections), now
        predictions = self._predictions(now)
        if not predictions:
            return
        assoc = associate(self._detections, predictions, self.cfg.gate)
        for i, j in assoc.matches.items():
            tr = self.tracks[i]
            d = self._detections[j]
            # the odometry of the scan's instant, not the latest to arrive: that one is a radio delay old, and a
            # chord's direction paired with an older yaw is a heading error of the turn rate times the delay
            tr.set_fix((d.x, d.y), now)
            # identification sets the heading from its own nudges; otherwise a chord (EXECUTE, CORRECT), or the
            # odometry's rotation only with the chord restarted. Forward or reverse: the barrel's odometry says (a
            # correction, or the end of a planned motion fused after the execution, may be driven backwards); the
            # plan's direction without odometry
            if self.phase in (EXECUTE, CORRECT) or tr.heading.heading is not None:
                tr.pending.append((now, (d.x, d.y), self.phase in (EXECUTE, CORRECT), self._reversing(i, now)))
            tr.fuse(now - FUSE_WAIT)
        if self.cfg.rest_average and now >= self._rest_since:
            for i in assoc.matches:
                self._rest.setdefault(i, []).append(self.tracks[i].fix)
        if self.phase == EXECUTE:
            # A barrel that stopped or veered (a motor cut, a frozen wheel) falls out of the gate around its
            # prediction while it stands where it was last seen: take the unclaimed detection there, so the
            # deviation check below sees it at once instead of the lost-from-view timeout later.
            self._reacquire(now, assoc, {i: tr.fix for i, tr in self.tracks.items() if tr.fix}, self.cfg.gate)
        if self.phase == DONE and self.places:
            self._guard_scan(now, assoc)
        self._monitor(now)

    def _reacquire(self, now: float, assoc, near: dict, radius: float) -> None:
        """Barrels the association lost take the nearest unclaimed detection within `radius` of `near[id]`."""
        lost = {i: p for i, p in near.items() if i not in assoc.matches}
        for i, j in fg.reacquire(lost, [(d.x, d.y) for d in self._detections], set(assoc.matches.values()),
                                 radius).items():
            tr, d = self.tracks[i], self._detections[j]
            tr.set_fix((d.x, d.y), now)

    def _guard_scan(self, now: float, assoc) -> None:
        """The formation guard on this scan: find barrels the association lost near their places, judge all."""
        g = self.cfg.guard
        self._reacquire(now, assoc, self.places, g.search_radius)
        seen = {i: self.tracks[i].fix if self.tracks[i].fix_time == now else None for i in self.ids}
        verdicts = fg.judge(self.places, seen, g.tolerance)
        before = {i: v.state for i, v in self.guard.items()}
        self.guard_changed = {i: v.state for i, v in verdicts.items()} != before
        for i, v in verdicts.items():
            if v.state != before.get(i, fg.OK):
                self.log.append(("error" if v.state != fg.OK else "info", v.describe(i, g.tolerance)))
        self.guard = verdicts

    # -- the sequence -----------------------------------------------------------------------
    def tick(self, now: float) -> list:
        """Commands to send now, each with the deployment's time law."""
        step = {IDENTIFY: self._identify, PLAN: self._await_plan, EXECUTE: self._execute, CORRECT: self._correct,
                DONE: self._guard_tick, REPLACE: self._replace_tick}
        out = step[self.phase](now) if self.phase in step else []
        for c in out:
            c.time_law = self.cfg.time_law
            if not c.relative and c.barrel_id in self.tracks and self.tracks[c.barrel_id].reposition:
                c.reset_pose = True
        return out

    def _enter(self, phase: str, now: float) -> None:
        if phase == DONE:                 # the guard watches the targets from the next scan on
            self.places = {i: tuple(map(float, self.plan.targets[i])) for i in self.ids}
            self.guard, self._guard_note, self.reason = {}, None, ""
        self.phase, self._phase_since = phase, now
        self.events.append((now, phase))
        self.log.append(("info", f"deployment: {phase}" + (f" ({self.reason})" if self.reason else "")))

    def _fail(self, now: float, reason: str) -> None:
        self.reason = reason
        self._enter(FAILED, now)
        self.log.append(("error", f"deployment failed: {reason}"))

    def _identify(self, now: float) -> list:
        cfg = self.cfg
        if self._ident is None:
            if len(self._detections) == len(self.ids) and now - self._scan_time < 0.5:
                self._ident = Identifier(self.ids, self._detections, min_motion_m=0.6 * cfg.nudge_distance,
                                         max_others_motion_m=0.3 * cfg.nudge_distance)
            elif now - self._phase_since > cfg.identify_timeout:
                self._fail(now, f"identification: {len(self._detections)} barrels seen, {len(self.ids)} expected "
                                f"(some are hidden or outside the laser's view)")
                return []
            else:
                return []
        if self._nudge_sent is None:
            k = self._ident.next_barrel()
            if k is None:
                return self._identified(now)
            self._nudge_sent, self._nudge_odom = now, self.tracks[k].odom
            return [Command(k, BarrelCommand.MODE_MOVE, (0.0, 0.0, 0.0), (cfg.nudge_distance, 0.0, 0.0), cfg.nudge_duration, True)]
        k = self._ident.next_barrel()
        end = self._move_end([k], self._nudge_sent)
        refused = self._refused_since([k], self._nudge_sent)
        if end is None and refused:      # e.g. sent before its first heartbeat: again after the nudge's time
            if now >= self._nudge_sent + cfg.nudge_duration + cfg.nudge_settle:
                self._retry_nudge(now, k, f"it refused its nudge ({refused[0]})")
            return []
        if end is None:
            if now - self._nudge_sent > cfg.identify_timeout:
                self._fail(now, f"identification of barrel {k}: its nudge was not acknowledged within "
                                f"{cfg.identify_timeout:g} s")
            return []
        if now < end or self._scan_time < end:
            return []
        before = self._ident.positions.copy()
        try:
            j = self._ident.observe(self._detections)
        except IdentificationError as exc:
            self._retry_nudge(now, k, str(exc))
            return []
        self._nudge_tries = 0
        self._nudge_sent = None
        after = self._ident.positions[j]
        moved = after - before[np.argmin(np.hypot(*(before - after).T))]
        tr = self.tracks[k]
        tr.fix, tr.fix_time = tuple(after), now
        _heading_from_nudge(tr, moved)
        if self._nudge_odom is not None and tr.odom is not None:      # at rest before and after: a first scale
            tr.travel.step(float(np.hypot(*moved)), math.dist(tr.odom[:2], self._nudge_odom[:2]),
                           min_step=0.6 * cfg.nudge_distance)
        self.log.append(("info", f"barrel {k} identified at ({after[0]:.2f}, {after[1]:.2f}), heading "
                                 f"{math.degrees(tr.heading.heading):.0f} deg"))
        return []

    def _retry_nudge(self, now: float, k: int, why: str) -> None:
        self._nudge_tries += 1
        self._nudge_sent = None
        if self._nudge_tries >= 3:
            self._fail(now, f"identification of barrel {k}: {why}")
        else:
            self.log.append(("warn", f"identification of barrel {k}: {why}; nudging it again"))

    def _identified(self, now: float) -> list:
        """Every barrel known: all drive their nudge back together (the start layout the planner was shown is
        restored), then, with fresh fixes, planning starts."""
        cfg = self.cfg
        if self._return_sent is None:
            self._return_sent = now
            return [Command(i, BarrelCommand.MODE_MOVE, (0.0, 0.0, 0.0), (-cfg.nudge_distance, 0.0, 0.0), cfg.nudge_duration, True)
                    for i in self.ids]
        end = self._move_end(self.ids, self._return_sent)
        refused = self._refused_since(self.ids, self._return_sent)
        if end is None and refused:
            self._fail(now, f"identification: a nudge back was refused ({'; '.join(refused)})")
            return []
        if end is None:
            if now - self._return_sent > cfg.identify_timeout:
                late = [i for i in self.ids if self.acked.get(i, -math.inf) < self._return_sent]
                self._fail(now, f"identification: barrels {late} did not acknowledge their nudge back within "
                                f"{cfg.identify_timeout:g} s")
            return []
        if now < end or self._scan_time < end:
            return []
        stale = [i for i in self.ids if self.tracks[i].fix_time < end]
        if stale:
            if now - end > cfg.identify_timeout:
                self._fail(now, f"identification: barrels {stale} not seen after returning from their nudge")
            return []
        self._enter(PLAN, now)
        return self._begin_plan()

    def _begin_plan(self) -> list:
        starts = {i: (*self.tracks[i].fix, self.tracks[i].heading.heading) for i in self.ids}
        self._pending_plan = self.planner(starts)
        return [self._hold(i) for i in self.ids]

    def _await_plan(self, now: float) -> list:
        if self._pending_plan is None:                          # started from known barrels
            return self._begin_plan()
        fut = self._pending_plan
        if not fut.done():
            return []
        try:
            self.plan = fut.result()
        except ValueError as exc:
            self._fail(now, f"no plan: {exc}")
            return []
        if not self.plan.validation["ok"]:
            self._fail(now, "the plan fails validation: " + "; ".join(self.plan.validation["problems"]))
            return []
        planned = self.plan.plan.config.time_law
        if planned != self.cfg.time_law:     # the barrels would not move as the plan was checked
            self._fail(now, f"the plan assumes time law {time_law.NAMES.get(planned, planned)}, the commands carry "
                            f"{time_law.NAMES.get(self.cfg.time_law, self.cfg.time_law)}")
            return []
        self.samples = self.plan.plan.sample(0.1)
        self._motion_start = {i: _motion_starts(smp[:, 1:3]) for i, smp in self.samples.items()}
        self.t0 = now
        self._period_sent = -1
        self._enter(EXECUTE, now)
        self.log.append(("info", f"plan: makespan {self.plan.plan.makespan:.0f} s (lower bound "
                                 f"{self.plan.plan.lower_bound():.1f} s), computed in {self.plan.plan_time_s:.2f} s"))
        for i, bp in sorted(self.plan.plan.barrels.items()):
            if bp.path.via is not None:
                self.log.append(("info", f"plan: barrel {i} drives through the intermediate point "
                                         f"({bp.path.via[0]:.2f}, {bp.path.via[1]:.2f})"))
        return self._execute(now)

    def _execute(self, now: float) -> list:
        plan = self.plan.plan
        k = int(math.floor((now - self.t0) / self.cfg.period + 1e-9))
        periods = max(b.completion_periods for b in plan.barrels.values())
        if k >= periods:
            self._rest_at(self.t0 + periods * self.cfg.period)
            if now - self.t0 >= periods * self.cfg.period + self.cfg.settle:
                self._enter(CORRECT, now)
                self._next_correction = now
                return self._correct(now)
            return []
        if k <= self._period_sent:
            return []
        self._period_sent = k
        out = []
        for i in self.ids:
            bp = plan.barrels[i]
            seg = bp.segments[k] if k < len(bp.segments) else ("hold", None, None)
            measured, when = self._measured(i)
            tr = self.tracks[i]
            tr.travel.sample(tr.fix, tr.odom_at_fix)
            if seg[0] == "move":
                x, y = tr.travel.waypoint(measured, bp.path.points(seg[2]))
                yaw = float(bp.path.yaw(seg[2]))
                # arrive tangent to the global path (order-3 local path, eq. 4-7), so the next segment starts on
                # it; if the turn asked is too sharp for a cubic, let the barrel take its parabola
                turn = abs(wrap_angle(yaw - measured[2]))
                out.append(Command(i, BarrelCommand.MODE_MOVE, measured, (float(x), float(y), yaw), self.cfg.period,
                                   use_waypoint_yaw=self.cfg.tangent_waypoints and turn < math.radians(60),
                                   measured_time=when))
            elif seg[0] == "turn":
                out.append(Command(i, BarrelCommand.MODE_TURN_IN_PLACE, measured, (*measured[:2], bp.path.heading),
                                   self.cfg.period, measured_time=when))
            else:
                out.append(Command(i, BarrelCommand.MODE_HOLD, measured, measured, 0.0, measured_time=when))
        return out

    def _correct(self, now: float) -> list:
        if now < self._next_correction or self._scan_time < now - 0.5:
            return []
        fixes = {i: self._rest_fix(i) for i in self.ids}
        errors = {i: math.hypot(*(np.subtract(fixes[i], self.plan.targets.get(i, fixes[i])))) for i in self.ids}
        if all(e <= self.cfg.final_tolerance for e in errors.values()):
            self.final_errors = errors
            self._enter(DONE, now)
            return [self._hold(i) for i in self.ids]
        if self._corrections >= self.cfg.max_corrections:
            self.final_errors = errors
            worst = max(errors, key=errors.get)
            self._fail(now, f"after {self._corrections} corrections barrel {worst} is still "
                            f"{errors[worst] * 100:.1f} cm from its target (tolerance {self.cfg.final_tolerance * 100:.0f} cm)")
            return [self._hold(i) for i in self.ids]
        self._corrections += 1
        self._next_correction = now + self.cfg.correction_duration + self.cfg.settle
        self._rest_at(now + self.cfg.correction_duration)
        out = []
        for i in self.ids:
            measured, when = self._measured(i)
            if self.cfg.rest_average:       # it stood since the window began: the mean is where it stands
                measured = (*fixes[i], measured[2])
            tr = self.tracks[i]
            tr.travel.sample(tr.fix, tr.odom_at_fix)
            if errors[i] > self.cfg.final_tolerance:
                tx, ty = tr.travel.waypoint(measured, self.plan.targets[i])
                out.append(Command(i, BarrelCommand.MODE_MOVE, measured, (tx, ty, measured[2]), self.cfg.correction_duration,
                                   measured_time=when))
            else:
                out.append(Command(i, BarrelCommand.MODE_HOLD, measured, measured, 0.0, measured_time=when))
        self.log.append(("info", f"correction {self._corrections}: " + ", ".join(
            f"{i}: {e * 100:.1f} cm" for i, e in errors.items()) + "; travel scale " + ", ".join(
            f"{i}: {self.tracks[i].travel.scale:.3f}" for i in self.ids)))
        return out

    # -- after done: the formation guard's policy ----------------------------------------------
    def _guard_tick(self, now: float) -> list:
        """Re-place the displaced barrels when every barrel is seen; else report (once) and hold."""
        g = self.cfg.guard
        displaced = sorted(i for i, v in self.guard.items() if v.state == fg.DISPLACED)
        missing = sorted(i for i, v in self.guard.items() if v.state == fg.MISSING)
        note = None
        if displaced and missing:
            note = f"barrels {displaced} displaced but {missing} missing: not re-placing, the others hold"
        elif displaced and self.replacements >= g.max_replacements:
            note = f"barrels {displaced} displaced after {self.replacements} re-placements: reported, not re-placed"
        if note or not displaced:
            if note and note != self._guard_note:
                self.log.append(("error", note))
            self._guard_note = note
            return []
        self.replacements += 1
        self.reason = "re-placing displaced " + ", ".join(self.guard[i].describe(i, g.tolerance) for i in displaced)
        self._replace = {"ids": displaced, "k": 0, "sent": None, "end": None, "before": None}
        self._enter(REPLACE, now)
        return self._replace_tick(now)

    def _replace_tick(self, now: float) -> list:
        """Nudge each displaced barrel straight ahead (its heading is unknown after a strike), then plan again."""
        cfg, r = self.cfg, self._replace
        if r["sent"] is None:                     # no nudge out: the next barrel's, or plan again
            if r["k"] >= len(r["ids"]):
                self._corrections, self.final_errors = 0, {}
                self._enter(PLAN, now)
                return self._begin_plan()
            i = r["ids"][r["k"]]
            r["before"], r["sent"], r["end"] = self.tracks[i].fix, now, None
            return [Command(i, BarrelCommand.MODE_MOVE, (0.0, 0.0, 0.0), (cfg.nudge_distance, 0.0, 0.0),
                            cfg.nudge_duration, True)]
        i, tr = r["ids"][r["k"]], self.tracks[r["ids"][r["k"]]]
        if r["end"] is None:                      # sent, not yet acknowledged
            r["end"] = self._move_end([i], r["sent"])
            refused = self._refused_since([i], r["sent"])
            if r["end"] is None and refused:
                self._fail(now, f"re-placing barrel {i}: its nudge was refused ({refused[0]})")
                return [self._hold(j) for j in self.ids]
            if r["end"] is None:
                if now - r["sent"] > cfg.identify_timeout:
                    self._fail(now, f"re-placing barrel {i}: its nudge was not acknowledged within "
                                    f"{cfg.identify_timeout:g} s")
                    return [self._hold(j) for j in self.ids]
                return []
        if now < r["end"] or self._scan_time < r["end"]:
            return []
        if tr.fix_time < r["end"]:
            if now - r["end"] > cfg.identify_timeout:
                self._fail(now, f"re-placing barrel {i}: not seen after its nudge")
                return [self._hold(j) for j in self.ids]
            return []
        moved = np.subtract(tr.fix, r["before"])
        if math.hypot(*moved) < 0.6 * cfg.nudge_distance:
            self._fail(now, f"re-placing barrel {i}: it moved {math.hypot(*moved) * 100:.1f} cm on its "
                            f"{cfg.nudge_distance * 100:.0f} cm nudge (stuck, or not the barrel seen there)")
            return [self._hold(j) for j in self.ids]
        _heading_from_nudge(tr, moved)
        self.log.append(("info", f"barrel {i} re-identified at ({tr.fix[0]:.2f}, {tr.fix[1]:.2f}), heading "
                                 f"{math.degrees(tr.heading.heading):.0f} deg"))
        r["k"], r["sent"], r["end"] = r["k"] + 1, None, None
        # its odometry still believes the old place: a HOLD that resets it, so the discrepancy check (which would
        # rightly fire on a barrel moved without a command) does not stop the re-placement the lead has ordered
        hold = self._hold(i)
        hold.reset_pose = True
        return [hold]

    # -- helpers ----------------------------------------------------------------------------
    def _rest_at(self, t: float) -> None:
        """The barrels stand from t on (the end of the plan's periods, or of a correction move)."""
        if t > self._rest_since or self._rest_since == math.inf:
            self._rest_since, self._rest = t, {}

    def _rest_fix(self, i: int) -> tuple:
        """Where barrel i stands for a correction: the mean of its fixes since it stood (rest_average), else its
        latest fix."""
        rest = self._rest.get(i) if self.cfg.rest_average else None
        return tuple(map(float, np.mean(rest, axis=0))) if rest else tuple(self.tracks[i].fix)

    def _hold(self, i: int) -> Command:
        m, when = self._measured(i)
        return Command(i, BarrelCommand.MODE_HOLD, m, m, 0.0, measured_time=when)

    def _measured(self, i: int) -> tuple[tuple, float]:
        """(pose, instant): the barrel's pose at the latest scan, or at its newest odometry if that is earlier, and that
        instant; the barrel carries it on to the command's arrival by its own odometry (measured_stamp). Nothing is
        forecast over the radio's delay: the heading is the estimate's map-from-odometry rotation plus the odometry's
        yaw of that instant, the position the fix of that instant (interpolated between scans) or the latest fix
        moved there by the odometry since. Only without a fix near the newest odometry (hidden then) is the pose of
        the latest fix's instant, its odometry carried by the newest twist (MAX_ODOM_LAG at most). Without odometry or
        heading: the fix, of its instant."""
        tr = self.tracks[i]
        heading = tr.heading.heading if tr.heading.heading is not None else 0.0
        x, y = tr.fix
        newest = tr.odom_history.newest
        if newest is None or tr.heading.heading is None:
            return (float(x), float(y), float(heading)), tr.fix_time
        when = min(self._scan_time, newest[0])
        if when < tr.fix_time:
            if tr.fixes.covers(when, FIX_GAP):
                fx, fy, _ = tr.fixes.at(when)
                return (float(fx), float(fy), tr.heading.carried(tr.odom_when(when)[2])), float(when)
            when = tr.fix_time
        then = tr.odom_when(tr.fix_time)
        return carried((float(x), float(y), tr.heading.carried(then[2])), then, tr.odom_when(when)), float(when)

    def _sample_index(self, now: float) -> int:
        """Index of `now` in the plan's 0.1 s samples."""
        return int(np.clip(round((now - self.t0) / 0.1), 0, len(next(iter(self.samples.values()))) - 1))

    def _predictions(self, now: float) -> dict:
        if self.phase == EXECUTE and self.samples is not None:
            k = self._sample_index(now)
            return {i: tuple(self.samples[i][k, 1:3]) for i in self.ids}
        return {i: tr.fix for i, tr in self.tracks.items() if tr.fix is not None}

    def progress(self, now: float) -> dict:
        """id -> (share of its planned motion elapsed 0..1, distance of its latest fix to the plan at now in m);
        (0, NaN) without a plan, NaN deviation without a fix."""
        if self.plan is None or self.t0 is None or self.samples is None:
            return {i: (0.0, math.nan) for i in self.ids}
        k = self._sample_index(now)
        out = {}
        for i in self.ids:
            bp, tr = self.plan.plan.barrels[i], self.tracks[i]
            span = bp.completion_periods * bp.period
            frac = 1.0 if span <= 0 else min(1.0, max(0.0, (now - self.t0) / span))
            want = self.samples[i][k, 1:3]
            dev = math.hypot(tr.fix[0] - want[0], tr.fix[1] - want[1]) if tr.fix is not None else math.nan
            out[i] = (frac, dev)
        return out

    def limiting(self, now: float) -> tuple[int, str]:
        """The barrel that holds the deployment up now, and why: the one being nudged (identify), the one whose path
        sets the makespan (plan, and execute until a fix lags), the one farthest off its plan (execute), or the one
        farthest from its target (correct); (0, '') otherwise."""
        if self.phase == IDENTIFY and self._ident is not None and self._nudge_sent is not None:
            k = self._ident.next_barrel()
            return (int(k), "nudged for identification") if k is not None else (0, "")
        if self.plan is None or self.phase not in (EXECUTE, CORRECT, PLAN):
            return 0, ""
        if self.phase == CORRECT:
            errors = {i: math.dist(self.tracks[i].fix, self.plan.targets[i]) for i in self.ids
                      if self.tracks[i].fix is not None and i in self.plan.targets}
            if errors:
                i = max(errors, key=errors.get)
                return int(i), f"farthest from its target: {errors[i]:.2f} m"
        if self.phase == EXECUTE:
            devs = {i: d for i, (_, d) in self.progress(now).items() if not math.isnan(d)}
            if devs and max(devs.values()) > 0.5 * self.cfg.deviation_limit:
                i = max(devs, key=devs.get)
                return int(i), f"largest deviation from its plan: {devs[i]:.2f} m (stop at {self.cfg.deviation_limit:g} m)"
        ends = {i: bp.completion_periods * bp.period for i, bp in self.plan.plan.barrels.items()}
        i = max(ends, key=ends.get)
        return int(i), f"sets the makespan: arrives last, at {ends[i]:.0f} s"

    def _reversing(self, i: int, now: float) -> bool:
        if self.plan is None or self.phase != EXECUTE:
            return False
        return self.plan.plan.barrels[i].path.direction < 0

    def _monitor(self, now: float) -> None:
        if self.phase != EXECUTE:
            return
        k = self._sample_index(now)
        for i in self.ids:
            tr = self.tracks[i]
            want = self.samples[i][k, 1:3]
            began = self._motion_start[i][k]       # sample index where the motion in progress began, -1: at rest
            if tr.fix is not None and tr.fix_time == now:
                dev = math.hypot(tr.fix[0] - want[0], tr.fix[1] - want[1])
                self.max_deviation = max(self.max_deviation, dev)
                if dev > self.cfg.deviation_limit:
                    self.stop(now, f"barrel {i} is {dev:.2f} m off its planned path (limit {self.cfg.deviation_limit} m)")
                    return
            # A barrel at rest may be hidden (thesis 3.4.4): the clock runs from the start of its motion.
            unseen = now - max(tr.fix_time, self.t0 + 0.1 * began)
            if began >= 0 and unseen > self.cfg.lost_timeout:
                self.stop(now, f"barrel {i} lost from view for {unseen:.1f} s while moving")
                return


def take_odometry(tr: BarrelTrack, pose, stamp: float, rates) -> bool:
    """A barrel's odometry into its track; False (ignored) unless newer than the newest taken (the radio reorders)."""
    if not tr.odom_history.add(stamp, pose, rates):
        return False
    tr.odom, tr.odom_yaw = tuple(pose), float(pose[2])
    tr.odom_stamp, tr.odom_rates = float(stamp), (float(rates[0]), float(rates[1]))
    tr.fuse()
    return True


DROP_YAW_SIGMA = math.radians(3.0)   # rad: the heading of a barrel as the lead's unloader sets it down


def dropped_track(xy, yaw: float, odom=None, now: float = 0.0, yaw_sigma: float = DROP_YAW_SIGMA,
                  carried: bool = False) -> BarrelTrack:
    """The track of a barrel the lead set down itself (issue 13): its identity and pose are known from the drop, so it
    is not identified again; Deployment.start(now, tracks) plans from it. odom: the barrel's odometry then; carried:
    the lead carried it there (a moving zone's leapfrog), so its first commands reset its pose."""
    tr = BarrelTrack(fix=(float(xy[0]), float(xy[1])), fix_time=now, reposition=carried)
    if odom is not None:
        tr.odom, tr.odom_yaw, tr.odom_at_fix = tuple(odom), float(odom[2]), tuple(odom)
        tr.odom_history.add(now, odom)
    tr.heading.heading, tr.heading.variance = float(yaw), yaw_sigma ** 2
    tr.heading.update(tr.fix, tr.odom_yaw)
    return tr


def _heading_from_nudge(tr: BarrelTrack, moved) -> None:
    """A fresh heading estimate from a nudge straight ahead that moved the fix by `moved` (identification, 6.3)."""
    tr.pending.clear()
    tr.heading = HeadingEstimator()
    tr.heading.heading, tr.heading.variance = math.atan2(moved[1], moved[0]), (0.005 / 0.15) ** 2 * 2
    tr.heading.update(tuple(tr.fix), tr.odom_at_fix[2] if tr.odom_at_fix is not None else tr.odom_yaw)


def _motion_starts(xy, still: float = 1e-4) -> np.ndarray:
    """Per 0.1 s sample of a planned track (k, 2): the sample where the motion in progress began (it moves more
    than `still` m to the next sample), or -1 while it is at rest."""
    step = np.hypot(*np.diff(xy, axis=0).T) > still if len(xy) > 1 else np.zeros(0, bool)
    out = np.full(len(xy), -1, dtype=int)
    start = -1
    for k, moving in enumerate(step):
        start = (k if start < 0 else start) if moving else -1
        out[k] = start
    return out
