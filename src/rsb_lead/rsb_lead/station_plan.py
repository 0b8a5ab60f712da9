"""A closure planned section by section from the lead's stations (issue 13; thesis chapter 3 per station), ROS-free.

A lead that drives the shoulder (the scenario's `lead` block) cannot see a full-size closure from one place.
The plan therefore runs in steps, one per station, in the order the lead stops at them:

1. The lead drives to the station (the rest-to-rest profile of rsb_common.lead_motion), dropping each barrel
   beside its target as it passes (so a station lies beyond its barrels' drop spots). No barrel moves while
   it drives.
2. It stands still there. The barrels of that station (rsb_lead.stations: every point of each barrel is within
   usable range and the field of view) drive to their targets, planned by the chapter-3 planner with the laser
   at the station (plan_scenario on the station's sub-scenario).
3. The step ends when its last barrel arrives.

Each step's motion is checked with that step's pose (plan_validation.validate: separation, work area, speed,
and min_beams on every moving barrel by ray casting), the barrels standing elsewhere (placed, or still waiting
at their drop spots) as circles that occlude the beams; every moving barrel is also checked against every
standing one for the safety distance. Then the whole plan is checked again as one motion (`timeline`): every
barrel and the laser on the lead sampled on one time grid, the laser driving between the stations, by the
validator's sample checks with the laser's pose at each sample (plan_validation.validate_samples).

Retrieval runs in reverse: the stations in the opposite order, each barrel from its target back to its drop
spot, where the lead picks it up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rsb_common.lead_motion import profile_position, profile_time
from rsb_common.scenario import Scenario, TargetSpec, WorldFeature

from .formation import bottleneck_assignment, taper_for_scenario
from .plan_validation import validate_samples
from .planner import PlanResult, config_for, plan_scenario
from .stations import StationPlan, one_per_barrel, plan_stations

TIMELINE_DT = 0.05      # s, the whole plan's sample step (the validator's own default)
DROP_PASS_MARGIN = 1.0  # m: a station lies at least this far beyond the drop spots of its barrels (deployment)


@dataclass(frozen=True)
class LeadMove:
    """One rest-to-rest drive of the lead vehicle (rsb_common.lead_motion's profile)."""
    t0: float                     # s from the plan's start
    x_from: float                 # m, the vehicle's map x
    x_to: float
    max_speed: float              # m/s, its cruise (the lead's max_speed, or slower to keep barrels in view)
    max_accel: float

    @property
    def duration(self) -> float:
        return profile_time(abs(self.x_to - self.x_from), self.max_speed, self.max_accel)

    def x(self, t):
        """The vehicle's x at plan times t (before t0 at x_from, after the move at x_to)."""
        d = self.x_to - self.x_from
        return self.x_from + np.sign(d) * profile_position(np.asarray(t, float) - self.t0, abs(d), self.max_speed,
                                                           self.max_accel)


@dataclass(frozen=True)
class StationStep:
    station: int                  # index into StationedPlan.stations.xs
    laser_pose: tuple             # (x, y, yaw) of the laser while the lead stands there
    vehicle_x: float              # m, map x of the lead vehicle's origin there
    barrels: tuple                # ids deployed (or retrieved) from it
    drive_s: float                # s, the lead's drive from the previous stop
    start_s: float                # s from the plan's start: the lead stands still, the barrels may move
    result: PlanResult            # the step's motion, in its own time (0 at start_s)
    interval: tuple | None = None # ("drive") [lo, hi] m of laser x that covers every point of its barrels

    @property
    def end_s(self) -> float:
        return self.start_s + self.result.plan.makespan


@dataclass(frozen=True)
class StationedPlan:
    stations: StationPlan
    steps: tuple                  # StationStep, in the order the lead stops
    targets: dict                 # id -> (x, y)
    starts: dict                  # id -> (x, y, yaw)
    retrieve: bool
    report: dict                  # ok, problems, min_separation_m, min_beams_on_moving, per-step figures
    moves: tuple = ()             # LeadMove, in time order: where the lead is at any time ("stop")
    track: tuple | None = None    # ("drive") (times s, vehicle x m): the lead's sampled drive

    @property
    def mode(self) -> str:
        """"stop": the lead stands at each station; "drive": it stops only where it must (it has a sampled track)."""
        return "stop" if self.track is None else "drive"

    @property
    def duration_s(self) -> float:
        """From the lead's start to the last barrel's arrival (or the lead's, if later)."""
        ends = [st.end_s for st in self.steps] + [m.t0 + m.duration for m in self.moves]
        if self.track is not None:
            ends.append(float(self.track[0][-1]))
        return max(ends, default=0.0)

    @property
    def lead_drive_s(self) -> float:
        """Time the lead is moving."""
        if self.track is not None:
            ts, xs = self.track
            return float(np.sum(np.diff(ts)[np.abs(np.diff(xs)) > 1e-12]))
        return sum(m.duration for m in self.moves)

    def vehicle_x(self, t, start_x: float):
        """The vehicle's map x at plan times t."""
        if self.track is not None:
            return np.interp(t, *self.track)
        x = np.full(np.shape(t), float(self.moves[0].x_from if self.moves else start_x))
        for m in self.moves:
            x = np.where(np.asarray(t) >= m.t0, m.x(t), x)
        return x


def closure_targets(scenario: Scenario, starts: dict) -> dict:
    """id -> target: the closure's positions given to the barrels by the bottleneck assignment of straight-line
    distance (each barrel is dropped beside its own; the lead's laser plays no part, unlike choose_targets)."""
    if scenario.lane_closure is None:
        return {t.id: tuple(t.position) for t in scenario.targets}
    points = np.asarray(taper_for_scenario(scenario))
    ids = sorted(starts)
    xy = np.array([starts[i][:2] for i in ids])
    cost = np.linalg.norm(xy[:, None, :] - points[None], axis=-1)
    who = bottleneck_assignment(cost)
    return {ids[int(b)]: tuple(map(float, points[j])) for j, b in enumerate(who)}


MODES = ("stop", "drive")


def plan_with_stations(scenario: Scenario, starts: dict | None = None, retrieve: bool = False,
                       mode: str = "stop") -> StationedPlan:
    """The stationed plan of the scenario's goal (deployment), or of its way back (retrieve), for its lead.

    mode "stop": the lead stands at each station while its barrels move (the steps follow one another). "drive"
    (a deployment along +x): a step begins when the laser enters its common interval (every point of its
    barrels covered), and the lead drives on at full speed, stopping only where it would otherwise leave the
    interval of a step still under way (_drive_through); steps may overlap in time."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    lead = scenario.lead
    if lead is None:
        raise ValueError(f"{scenario.source}: the scenario has no lead block (a fixed laser plans with plan_scenario)")
    if mode == "drive" and (retrieve or lead.heading != 0.0):
        raise ValueError("mode 'drive' plans a deployment along +x only (lead.heading 0)")
    drops = starts or {b.id: tuple(b.pose) for b in scenario.barrels}
    targets = closure_targets(scenario, drops)
    if retrieve:      # from the targets back to the drop spots, facing as they were dropped
        begin = {i: (*targets[i], drops[i][2]) for i in targets}
        end = {i: tuple(drops[i][:2]) for i in targets}
    else:
        begin, end = {i: drops[i] for i in targets}, targets
    ids = sorted(targets)
    points = np.array([[begin[i][:2], end[i]] for i in ids], dtype=float)      # (B, 2, 2)
    offset = lead.laser_pose_at(0.0)[0]              # laser x minus the vehicle's x
    x_lo = lead.start_x + offset if not retrieve else float(points[..., 0].min()) - lead.usable_range
    # A deployment's barrel is dropped as the lead passes its drop spot: its station lies beyond the spot.
    passed = None if retrieve or lead.heading != 0.0 else \
        np.array([drops[i][0] for i in ids]) + offset + DROP_PASS_MARGIN
    return _plan(scenario, begin, end, {}, drops, targets, retrieve, min(x_lo, lead.start_x + offset), passed,
                 None if not retrieve else "first station", mode)


def plan_moves(scenario: Scenario, current: dict, goals: dict, lead_x: float, dropped=()) -> StationedPlan:
    """The stationed plan that moves some barrels of a standing closure (a moving work zone's shift,
    rsb_lead.moving_zone): current id -> (x, y, yaw) of every barrel, goals id -> (x, y) of those that move; the
    others stand (they occlude, and the movers are kept the safety distance from them). The lead drives its heading
    from vehicle x lead_x. dropped: ids it has just set down on the shoulder (their station lies beyond the drop,
    as in a deployment). The plan's starts are `current`, its targets every barrel's goal (the standing ones' where
    they stand)."""
    lead = scenario.lead
    if lead is None:
        raise ValueError(f"{scenario.source}: the scenario has no lead block (a fixed laser plans with plan_scenario)")
    unknown = sorted(set(goals) - set(current))
    if unknown or not goals:
        raise ValueError(f"plan_moves: {'no barrel moves' if not goals else f'barrels {unknown} have no current pose'}")
    begin = {i: tuple(current[i]) for i in goals}
    end = {i: tuple(map(float, goals[i])) for i in goals}
    standing = {i: tuple(p) for i, p in current.items() if i not in goals}
    ids = sorted(goals)
    offset = lead.laser_pose_at(0.0)[0]
    xs = [p[0] for i in ids for p in (begin[i], end[i])]
    passed = None
    if dropped:
        passed = np.array([begin[i][0] + offset + DROP_PASS_MARGIN if i in set(dropped) else -math.inf for i in ids])
    targets = {**{i: tuple(map(float, p[:2])) for i, p in standing.items()}, **end}
    return _plan(scenario, begin, end, standing, dict(current), targets, False, min(xs) - lead.usable_range, passed,
                 float(lead_x), "stop")


def _plan(scenario, begin: dict, end: dict, standing: dict, starts: dict, targets: dict, retrieve: bool,
          x_lo: float, passed, x_now, mode: str) -> StationedPlan:
    """The stations and steps moving `begin` to `end` with `standing` barrels in place; x_now: the lead's vehicle x
    at the start, None: the deployment's start, "first station": it stands at its first station (a retrieval)."""
    lead = scenario.lead
    ids = sorted(end)
    points = np.array([[begin[i][:2], end[i]] for i in ids], dtype=float)      # (B, 2, 2)
    offset = lead.laser_pose_at(0.0)[0]              # laser x minus the vehicle's x
    laser_y, laser_yaw = lead.laser_pose_at(lead.start_x)[1:]
    x_hi = float(points[..., 0].max()) + lead.usable_range
    stations = plan_stations(points, laser_y, laser_yaw, x_lo, x_hi, usable_range_m=lead.usable_range,
                             barrel_x_min=passed)
    if mode == "drive":
        stations = one_per_barrel(stations, points[..., 0].mean(axis=1))
    direction = 1 if lead.heading == 0.0 else -1
    order = stations.retrieval_order(direction) if retrieve else stations.dwell_order(direction)
    steps, problems, moves = [], [], []
    clock = 0.0
    if x_now is None:
        x_now = lead.start_x
    elif x_now == "first station":
        x_now = float(stations.xs[order[0]]) - offset
    placed = {**standing, **begin}                  # where every barrel stands between the steps
    min_sep, min_beams = math.inf, None
    for s in order:
        mine = tuple(ids[int(b)] for b in stations.barrels[s])
        pose = tuple(float(v) for v in stations.poses[s])
        vehicle_x = pose[0] - offset
        drive = profile_time(abs(vehicle_x - x_now), lead.max_speed, lead.max_accel)
        clock += drive
        others = {i: p for i, p in placed.items() if i not in mine}
        result = plan_step(scenario, pose, {i: begin[i] for i in mine}, {i: end[i] for i in mine}, others)
        report = result.validation
        problems += [f"station {s} (x {pose[0]:.1f} m): {p}" for p in report["problems"]]
        sep, worst = _clearance_to_standing(result, others)
        if worst is not None and sep < scenario.robot.safety_distance - 1e-6:
            problems.append(f"station {s}: barrel {worst[0]} passes {sep:.3f} m from standing barrel {worst[1]} "
                            f"(safety distance {scenario.robot.safety_distance} m)")
        pair = report["min_separation_m"]
        min_sep = min(min_sep, sep, pair if pair is not None else math.inf)
        if report["min_beams_on_moving"] is not None:
            min_beams = report["min_beams_on_moving"] if min_beams is None else min(min_beams, report["min_beams_on_moving"])
        steps.append(StationStep(int(s), pose, vehicle_x, mine, drive, clock, result))
        moves.append(LeadMove(clock - drive, x_now, vehicle_x, lead.max_speed, lead.max_accel))
        clock += result.plan.makespan
        x_now = vehicle_x
        for i in mine:
            placed[i] = (*end[i], begin[i][2])
    track = None
    if mode == "drive":
        steps, track = _drive_through(steps, stations, ids, lead, offset)
        moves = []
    plan = StationedPlan(stations, tuple(steps), targets, starts, retrieve, {}, tuple(moves), track)
    samples, laser = timeline(plan, lead)
    fixed = tuple(WorldFeature(kind="circle", center=tuple(map(float, p[:2])), radius=scenario.robot.radius,
                               label=f"barrel {i}") for i, p in sorted(standing.items()))
    whole = validate_samples(samples, config_for(scenario), scenario.world.work_area, scenario.world.features + fixed,
                             TIMELINE_DT, laser_poses=laser)
    problems += [f"the whole plan: {p}" for p in whole["problems"]]
    if whole["min_separation_m"] is not None:          # the whole motion: every pair, whatever the steps' overlap
        min_sep = min(min_sep, whole["min_separation_m"])
    if whole["min_beams_on_moving"] is not None:
        min_beams = whole["min_beams_on_moving"] if min_beams is None else min(min_beams, whole["min_beams_on_moving"])
    summary = {"ok": not problems, "problems": problems, "stations": len(stations.xs), "timeline": whole,
               "min_separation_m": min_sep, "min_beams_on_moving": min_beams,
               "lead_drive_s": plan.lead_drive_s, "duration_s": plan.duration_s,
               "dwell_s": [st.result.plan.makespan for st in steps]}
    return replace(plan, report=summary)


DRIVE_DT = 0.01     # s, the time step of the drive-through's speed profile
ARRIVED_M = 1e-3    # m: the lead has reached its last stop


def _drive_through(steps: list, stations: StationPlan, ids: list, lead, offset: float):
    """The steps re-timed for a lead that stops only where it must: it drives at max_speed and max_accel, a step
    begins when the laser enters its common interval (every point of its barrels covered), and the laser never
    passes the far end of the interval of a step still under way, nor of the next step to begin (it brakes to
    stop there if it has to).
    Returns the re-timed steps and the lead's track (times, vehicle x)."""
    index = {i: b for b, i in enumerate(ids)}
    common = [(max(stations.intervals[index[i], 0] for i in st.barrels),
               min(stations.intervals[index[i], 1] for i in st.barrels)) for st in steps]
    makespan = [st.result.plan.makespan for st in steps]
    # vehicle x it ends at: the middle of the last step's interval, so the last device and its guard stay well inside
    # the laser's cover (at the interval's far end it would be at the edge of it)
    x_end = 0.5 * (common[-1][0] + common[-1][1]) - offset
    x, v, t = lead.start_x, 0.0, 0.0
    begin: list = [None] * len(steps)
    ts, xs = [0.0], [x]
    while True:           # ends: the lead advances whenever nothing under way holds it, and every step ends
        for k, (lo, _) in enumerate(common):               # in order: a step begins once the ones before it have
            if begin[k] is None and x + offset >= lo - 1e-9 and all(b is not None for b in begin[:k]):
                begin[k] = t
        # the far ends it may not pass: that of every step not yet ended (one still to begin may begin at speed:
        # the lead must still be able to stop inside its interval). The set only shrinks, so the barrier only
        # moves on: the lead never has to stop short of where it was braking for.
        running = [hi for k, (_, hi) in enumerate(common) if begin[k] is not None and t < begin[k] + makespan[k]]
        upcoming = [common[k][1] for k in range(len(common)) if begin[k] is None]
        barrier = min([x_end] + [hi - offset for hi in running + upcoming])
        if all(b is not None for b in begin) and not running and x >= x_end - ARRIVED_M:
            break
        room, a = barrier - x, lead.max_accel
        faster = min(lead.max_speed, v + a * DRIVE_DT)
        v = faster if _stops_in(room, faster, a) else v if _stops_in(room, v, a) else max(0.0, v - a * DRIVE_DT)
        x = min(x + v * DRIVE_DT, barrier) if room > 0 else x
        if t > 1e5:
            raise RuntimeError("drive-through: the lead's drive did not end (a defect)")
        if x >= barrier:
            v = 0.0
        t += DRIVE_DT
        ts.append(t)
        xs.append(x)
    out = [replace(st, start_s=b, drive_s=0.0, vehicle_x=float(np.interp(b, ts, xs)), interval=(float(lo), float(hi)))
           for st, b, (lo, hi) in zip(steps, begin, common, strict=True)]
    return out, (np.asarray(ts), np.asarray(xs))


def _stops_in(room: float, speed: float, accel: float) -> bool:
    """Whether, after one more time step at `speed`, braking at `accel` still stops within `room` (m)."""
    return room - speed * DRIVE_DT >= 0.5 * speed * speed / accel + speed * DRIVE_DT


def step_scenario(scenario: Scenario, pose: tuple, targets: dict) -> Scenario:
    """One station's problem as a fixed-laser scenario: its barrels only, their targets given, the laser at `pose`."""
    return replace(scenario, barrels=tuple(b for b in scenario.barrels if b.id in targets),
                   targets=tuple(TargetSpec(i, tuple(t)) for i, t in targets.items()), lane_closure=None,
                   laser=replace(scenario.laser, pose=tuple(pose)), lead=None, moving_zone=None)


def plan_step(scenario: Scenario, pose: tuple, starts: dict, targets: dict, standing: dict,
              **config) -> PlanResult:
    """The chapter-3 plan of one station's barrels with the laser at `pose`; the standing barrels occlude.
    config: PlannerConfig overrides (the lead's period, time law, mode)."""
    sub = step_scenario(scenario, pose, targets)
    circles = tuple(WorldFeature(kind="circle", center=tuple(map(float, p[:2])), radius=scenario.robot.radius,
                                 label=f"barrel {i}") for i, p in sorted(standing.items()))
    return plan_scenario(sub, config_for(sub, **config), starts=starts, features=scenario.world.features + circles)


def _clearance_to_standing(result: PlanResult, standing: dict, dt: float = 0.05):
    """(least centre distance, (moving id, standing id)) of the step's barrels to the standing ones."""
    if not standing:
        return math.inf, None
    samples = result.plan.sample(dt)
    sid = sorted(standing)
    fixed = np.array([standing[i][:2] for i in sid], dtype=float)
    best, worst = math.inf, None
    for i, track in samples.items():
        d = np.linalg.norm(track[:, None, 1:3] - fixed[None], axis=-1)
        k = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[k] < best:
            best, worst = float(d[k]), (i, sid[k[1]])
    return best, worst


def timeline(plan: StationedPlan, lead, dt: float = TIMELINE_DT):
    """The whole plan sampled on one grid from 0 to its end: (id -> (T, 4) rows (t, x, y, yaw), (T, 3) laser poses).

    The lead drives its moves (to each station and stands there, or past them all); a barrel stands at its start
    before its step and at its end after it."""
    t = np.arange(0.0, plan.duration_s + dt / 2, dt)
    x = plan.vehicle_x(t, lead.start_x)
    ox, oy, oyaw = lead.laser_pose_at(0.0)            # along the line only x changes
    laser = np.column_stack([x + ox, np.full(t.shape, oy), np.full(t.shape, oyaw)])
    samples = {}
    for st in plan.steps:
        local = np.clip(t - st.start_s, 0.0, st.result.plan.makespan)
        for i in st.barrels:
            bx, by, byaw, _ = st.result.plan.barrels[i].state(local)
            samples[i] = np.column_stack([t, bx, by, byaw])
    return samples, laser
