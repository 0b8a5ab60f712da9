"""The chapter-6.3 field test in one process: the simulator's plant and LMS200, every barrel's LocalController and the lead's Deployment, without DDS (the campaign runs it many times).

The same objects as the nodes: BarrelPlant and laser.scan (sim_node), LocalController
(barrel_node), Localizer and Deployment (lead_node). Commands reach the barrels at once (no radio
model); the scan runs every control period (20 Hz).
"""
from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import dataclass

import numpy as np

from rsb_barrel.command_check import command_record
from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_common.raycast import world_geometry
from rsb_lead.deployment import DONE, FAILED, STOPPED, DeployConfig, Deployment
from rsb_lead.field_metrics import field_figures
from rsb_lead.localization import DetectorParams, Localizer
from rsb_lead.planner import config_for, plan_scenario, with_targets
from rsb_sim.dynamics import OdometryErrors, PlantParams
from rsb_sim.laser import LaserParams, scan

from .harness import Harness


@dataclass
class FieldResult:
    phase: str
    reason: str
    time_s: float
    final_errors: dict            # id -> m, true position to target
    max_deviation_m: float        # true centre to its planned path, during the execution
    min_separation_m: float       # true centres, whole run
    collisions: int
    work_area_violations: int
    makespan_s: float | None
    lower_bound_s: float | None
    completion_time_s: float | None
    lead_deviation_m: float        # the lead's own figure: fix to the planned position at that time (deviation_limit)


def run_field_test(scenario, plant: PlantParams = PlantParams(), errors: OdometryErrors = OdometryErrors(),
                   controller=ControllerConfig, deploy: DeployConfig = DeployConfig(), max_time: float = 120.0,
                   seed: int | None = None, trace=None, retrieve: bool = False, guard_for: float = 0.0) -> FieldResult:
    """The field test in process. guard_for: seconds the run goes on once done (the formation guard watches;
    `trace` may strike a barrel), restarted whenever the lead re-places one and is done again."""
    ids = scenario.barrel_ids()
    ctls = [LocalController(controller(barrel_id=i)) for i in ids]
    h = Harness([b.pose for b in scenario.barrels], ctls, plant, errors)
    rng = np.random.default_rng(scenario.seed if seed is None else seed)
    lp = LaserParams(resolution_deg=scenario.laser.resolution_deg, max_range=scenario.laser.max_range)
    circles_w, segments = world_geometry(scenario.world.features)
    loc = Localizer(scenario.laser.pose, DetectorParams(radius=scenario.robot.radius))
    cfg = config_for(scenario, time_law=deploy.time_law)

    dep = Deployment(ids, deploy, _planner_now(scenario, cfg), scenario.world.work_area)
    dep.start(0.0)
    deployed = None                     # the deployment's result once retrieval started
    seq = {i: 0 for i in ids}
    radius = scenario.robot.radius
    times, truth = [], []
    done_at = None
    while h.t < max_time:
        now = h.t
        finished = dep.phase == DONE and (not retrieve or deployed is not None)
        done_at = (now if done_at is None else done_at) if finished else None
        if dep.phase in (FAILED, STOPPED) or (finished and now - done_at >= guard_for):
            break
        if dep.phase == DONE and retrieve:                      # back to the start poses (/lead/retrieve)
            deployed = dep
            back = with_targets(scenario, {b.id: b.pose[:2] for b in scenario.barrels})
            dep = Deployment(ids, deploy, _planner_now(back, cfg), scenario.world.work_area)
            dep.start(now, deployed.tracks)
        lead_period(h, dep, ctls, ids, seq, scenario.laser.pose, lp, loc, circles_w, segments, radius, rng)
        h.run(h.control_period)
        if trace is not None:
            trace(h, dep)
        times.append(h.t)
        truth.append(h.plant.pose[:, :2].copy())
    targets = dep.plan.targets if dep.plan is not None else {}
    truth = np.array(truth)
    paths, t_exec, completion, bound = {}, (math.inf, math.inf), None, None
    if dep.plan is not None:
        paths = {i: b.path.table_xy for i, b in dep.plan.plan.barrels.items()}
        if dep.t0 is not None:          # None: stopped before the execution started
            t_exec = (dep.t0, dep.t0 + dep.plan.plan.makespan)
        bound = dep.plan.plan.lower_bound()
        if dep.phase == DONE:
            completion = dep.events[-1][0] - dep.t0
    figs = field_figures(times, {i: truth[:, k] for k, i in enumerate(ids)}, paths, targets, t_exec,
                         scenario.world.work_area, radius, completion, bound)
    return FieldResult(dep.phase, dep.reason, h.t, figs["final_error_m"], figs["max_deviation_m"],
                       figs["min_separation_m"], figs["collisions"], figs["work_area_violations"],
                       dep.plan.plan.makespan if dep.plan else None, bound, completion, dep.max_deviation)


def lead_period(h: Harness, dep: Deployment, ctls: list, ids: list, seq: dict, laser_pose, lp: LaserParams,
                loc: Localizer, circles_w, segments, radius: float, rng, commanded=None) -> None:
    """One control period of the lead, at the harness's time: the scan from laser_pose (every barrel of the plant and
    the world), its detections and the barrels' odometry to the deployment, its commands straight to the barrels'
    controllers (no radio) with their verdicts, and their fault flags. commanded: the ids the deployment commands
    (default all)."""
    now = h.t
    mine = ids if commanded is None else [i for i in ids if i in set(commanded)]
    index = {i: k for k, i in enumerate(ids)}
    circles = np.vstack([np.column_stack([h.plant.pose[:, :2], np.full(len(ids), radius)]), circles_w])
    ranges = scan(laser_pose, lp, circles, segments, rng)
    angles = lp.angles()
    res = loc.detect(ranges, float(angles[0]), float(angles[-1]), math.radians(lp.resolution_deg), lp.min_range,
                     lp.max_range)
    for i in mine:
        dep.on_odom(i, ctls[index[i]].odom_continuous.pose, now, (0.0, 0.0))     # no radio: never late
    dep.on_scan(now, res.detections)
    for cmd in dep.tick(now):
        seq[cmd.barrel_id] += 1
        rec = command_record(cmd.barrel_id, seq[cmd.barrel_id], cmd.mode, cmd.measured, cmd.waypoint,
                             cmd.duration, use_waypoint_yaw=cmd.use_waypoint_yaw, relative=cmd.relative,
                             law=cmd.time_law, reset_pose=cmd.reset_pose, measured_stamp=cmd.measured_time)
        verdict = ctls[index[cmd.barrel_id]].on_command(now, rec)
        if verdict.accepted:
            dep.on_acknowledged(cmd.barrel_id, now)
        else:
            dep.on_refused(cmd.barrel_id, now, verdict.detail)
    for i in mine:
        dep.on_status(now, i, ctls[index[i]].fault_flags)


def _planner_now(scenario, cfg):
    """A planner for Deployment that plans at once (in process there is no heartbeat to keep going)."""
    def planner(starts):
        fut = Future()
        try:
            fut.set_result(plan_scenario(scenario, cfg, starts=starts))
        except ValueError as exc:
            fut.set_exception(exc)
        return fut
    return planner
