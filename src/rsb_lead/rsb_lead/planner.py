"""The global planner (thesis chapter 3, 3.5): targets (given, or the MUTCD taper with a bottleneck assignment), a path per barrel (3.3), velocities by coordination spaces (3.4), validated independently.

ROS-free; lead_node, `scripts/rsb plan` and the tests call plan_scenario().
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from rsb_common.scenario import Scenario

from . import formation
from .coordination_space import Infeasible, Plan, PlannerConfig, plan_velocities
from .global_paths import NoPath, plan_global_path
from .plan_validation import validate


@dataclass
class PlanResult:
    plan: Plan
    targets: dict                 # id -> (x, y)
    plan_time_s: float
    validation: dict


def config_for(scenario: Scenario, **override) -> PlannerConfig:
    base = PlannerConfig(max_speed=scenario.robot.max_speed, safety_distance=scenario.robot.safety_distance,
                         radius=scenario.robot.radius, track_width=scenario.robot.track_width,
                         laser_pose=tuple(scenario.laser.pose),
                         laser_resolution=math.radians(scenario.laser.resolution_deg),
                         laser_max_range=scenario.laser.max_range)
    return replace(base, **override)


def with_targets(scenario: Scenario, targets: dict) -> Scenario:
    """The scenario with fixed targets {id: (x, y)} as its goal (retrieval: back to the start poses)."""
    from rsb_common.scenario import TargetSpec
    return replace(scenario, targets=tuple(TargetSpec(i, tuple(t)) for i, t in targets.items()), lane_closure=None)


def choose_targets(scenario: Scenario, cfg: PlannerConfig, starts: dict | None = None) -> dict:
    """id -> target: the scenario's, or the taper's positions assigned to minimize the slowest barrel."""
    return next(iter(target_assignments(scenario, cfg, starts, 1)))


def target_assignments(scenario: Scenario, cfg: PlannerConfig, starts: dict | None = None, limit: int = 8):
    """The bottleneck assignment first, then other assignments in order of (slowest, total) travel time: the
    velocity planner may find no order for the first (thesis 3.5: difficult situations). Fixed targets: one."""
    starts = starts or {b.id: b.pose for b in scenario.barrels}
    if scenario.targets:
        yield {t.id: tuple(t.position) for t in scenario.targets}
        return
    points = formation.taper_for_scenario(scenario, len(starts))
    ids = sorted(starts)
    cost = np.full((len(ids), len(points)), np.inf)
    for a, i in enumerate(ids):
        for b, p in enumerate(points):
            try:
                path = plan_global_path(i, starts[i], p, scenario.world.work_area, track_width=cfg.track_width)
            except NoPath:
                continue
            # the time its outer wheel needs at the cubic law's mean speed (not rounded to periods: with
            # whole periods most assignments tie, and the tie-break, the least total, would not see lengths)
            cost[a, b] = path.table_wheel[-1] / cfg.max_advance * cfg.period + (cfg.period if path.turn else 0.0)
    assignment = formation.bottleneck_assignment(cost)
    first = tuple(int(a) for a in assignment)
    yield {ids[first[b]]: tuple(points[b]) for b in range(len(points))}
    import itertools
    if len(ids) > 7:                                   # 8! orders: keep to the bottleneck assignment
        return
    others = []
    for perm in itertools.permutations(range(len(ids)), len(points)):
        c = [cost[perm[b], b] for b in range(len(points))]
        if perm != first and np.all(np.isfinite(c)):
            others.append((max(c), sum(c), perm))
    for _, _, perm in sorted(others)[: limit - 1]:
        yield {ids[perm[b]]: tuple(points[b]) for b in range(len(points))}


def plan_scenario(scenario: Scenario, cfg: PlannerConfig | None = None, starts: dict | None = None,
                  features=None) -> PlanResult:
    """Plan the scenario's goal from `starts` (id -> (x, y, yaw); default the scenario's start poses)."""
    t0 = time.perf_counter()
    cfg = cfg or config_for(scenario)
    starts = starts or {b.id: tuple(b.pose) for b in scenario.barrels}
    unknown = sorted(set(starts) - set(scenario.barrel_ids()))
    if unknown:
        raise ValueError(f"start poses given for barrels {unknown} that the scenario does not have")
    first_error = None
    for targets in target_assignments(scenario, cfg, starts):
        if len(targets) > len(starts):
            raise ValueError(f"{len(targets)} targets but {len(starts)} barrels")
        paths = {}
        for i in sorted(starts):
            target = targets.get(i, starts[i][:2])             # a barrel without a target stays
            paths[i] = plan_global_path(i, starts[i], target, scenario.world.work_area, track_width=cfg.track_width)
        try:
            plan = plan_velocities(paths, cfg)
            break
        except Infeasible as exc:
            first_error = first_error or exc
    else:
        raise first_error
    elapsed = time.perf_counter() - t0
    report = validate(plan, scenario.world.work_area, features=scenario.world.features if features is None
                      else features)
    return PlanResult(plan, targets, elapsed, report)


def plan_document(result: PlanResult, dt: float = 0.1) -> dict:
    """The JSON of `rsb plan`."""
    samples = result.plan.sample(dt)
    v = result.validation
    return {"barrels": [{"id": i, "target": list(result.targets.get(i, samples[i][0, 1:3])),
                         "turn_in_place_rad": result.plan.barrels[i].path.turn,
                         "path_length_m": result.plan.barrels[i].path.length,
                         "segments": [[k, *seg] for k, seg in enumerate(result.plan.barrels[i].segments)],
                         "trajectory": np.round(samples[i], 5).tolist()} for i in sorted(samples)],
            "period_s": result.plan.config.period, "makespan_s": result.plan.makespan,
            "lower_bound_s": result.plan.lower_bound(), "min_separation_m": v["min_separation_m"],
            "in_work_area": v["in_work_area"], "visibility_ok": v["visibility_ok"], "speed_ok": v["speed_ok"],
            "priorities": [list(p) for p in result.plan.priorities],
            "combinations_tried": result.plan.combinations_tried, "plan_time_s": result.plan_time_s}
