"""The global planner (thesis chapter 3, 3.5): targets (given, or the MUTCD taper with a bottleneck assignment), a path per barrel (3.3), velocities by coordination spaces (3.4), validated independently.

ROS-free; lead_node, `scripts/rsb plan` and the tests call plan_scenario().
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from rsb_common.geometry import polygon_is_convex
from rsb_common.scenario import Scenario

from . import formation
from .coordination_space import (
    Infeasible,
    Plan,
    PlannerConfig,
    beam_span,
    executable_bound,
    plan_velocities,
    separation,
    visible_past_one,
)
from .global_paths import (
    NoPath,
    by_completion,
    fastest_path,
    path_options,
    periods_alone,
    plan_global_path,
    straight_periods,
)
from .plan_validation import validate

COST_TABLE_STEP = 0.05   # m: the assignment's N x N paths only need their periods, on a coarser table
EXHAUSTIVE_FALLBACK_N = 6   # a prioritized refusal of this many barrels or fewer is tried by the exhaustive search
SMALL_TEAM = 7              # up to this many barrels, further assignments by enumeration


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


def target_assignments(scenario: Scenario, cfg: PlannerConfig, starts: dict | None = None, limit: int = 3,
                       small_limit: int = 6):
    """The bottleneck assignment first (thesis 6.3), then the shortest ones within one, two ... periods more: the
    velocity planner may find no plan for the first (thesis 3.5: difficult situations). Fixed targets: one."""
    starts = starts or {b.id: b.pose for b in scenario.barrels}
    if scenario.targets:
        yield {t.id: tuple(t.position) for t in scenario.targets}
        return
    points = formation.taper_for_scenario(scenario, len(starts))
    ids = sorted(starts)
    ends = np.array([starts[i][:2] for i in ids], float)
    gaps = np.linalg.norm(ends[:, None] - np.asarray(points, float)[None], axis=-1)
    cost = _completion_costs(scenario, cfg, starts, ids, points, gaps, (limit - 1) * cfg.period)
    # Among the assignments with the least bottleneck (in whole periods, as the barrels move), the least total
    # straight-line distance: a matching of least Euclidean length has no two segments crossing (else uncrossing
    # them would shorten it), so the barrels' ways do not cross and none passes behind or through a placed one.
    first = formation.bottleneck_assignment(cost, tie_cost=np.where(np.isfinite(cost), gaps, np.inf))
    bottleneck = float(cost[first, np.arange(len(points))].max())
    yield {ids[first[b]]: tuple(points[b]) for b in range(len(points))}
    seen = {tuple(first)}
    # A large team next tries the assignment that follows the line-of-sight order (the matchings below differ from
    # the first by a few barrels; in a long formation, seen at a grazing angle, the order decides).
    sight = line_of_sight_assignment(ends, np.asarray(points, float), cost, cfg) if len(ids) > SMALL_TEAM else None
    if sight is not None and tuple(sight) not in seen:
        seen.add(tuple(sight))
        yield {ids[sight[b]]: tuple(points[b]) for b in range(len(points))}
    # The isolated bottleneck is not the team's makespan: a crossing it needs may cost more in coordination than
    # a period. Next, the shortest matchings that allow one, then two periods more per barrel.
    for extra in range(1, limit):
        allowed = np.where(cost <= bottleneck + extra * cfg.period + 1e-9, gaps, np.inf)
        rows, cols = linear_sum_assignment(allowed.T)
        assignment = np.empty(len(points), dtype=int)
        assignment[rows] = cols
        if tuple(assignment) not in seen:
            seen.add(tuple(assignment))
            yield {ids[assignment[b]]: tuple(points[b]) for b in range(len(points))}
    if len(ids) > SMALL_TEAM:                          # 8! orders: keep to the matchings above
        return
    # a small team: the other assignments in order of (slowest, total) travel time, as many as `small_limit`
    import itertools
    others = []
    for perm in itertools.permutations(range(len(ids)), len(points)):
        c = [cost[perm[b], b] for b in range(len(points))]
        if perm not in seen and np.all(np.isfinite(c)):
            others.append((max(c), sum(c), perm))
    for _, _, perm in sorted(others)[:small_limit]:
        yield {ids[perm[b]]: tuple(points[b]) for b in range(len(points))}


def _completion_costs(scenario: Scenario, cfg: PlannerConfig, starts: dict, ids: list, points, gaps: np.ndarray,
                      slack: float) -> np.ndarray:
    """cost[a, b] (s): barrel ids[a]'s completion time alone on its fastest path to points[b] (periods_alone),
    inf where it has none. In a convex work area the straight line after a turn in place is always a path, so
    1 + ceil(d / max_advance) periods bound every pair from above and ceil(d / max_advance) from below; the bottleneck
    of the upper bounds bounds the least bottleneck. Above SMALL_TEAM barrels, a pair whose lower bound is beyond that
    + `slack` (the assignments tried use no such pair) keeps its upper bound, the straight line's time; only the
    others are costed exactly."""
    work_area = scenario.world.work_area
    convex = polygon_is_convex(work_area)
    straight = np.vectorize(lambda d: straight_periods(d, cfg.max_advance), otypes=[int])(gaps)
    exact = np.ones(gaps.shape, bool)
    cost = np.full(gaps.shape, np.inf)
    if convex and len(ids) > SMALL_TEAM:
        upper = np.where(gaps < 1e-3, 0, straight + 1) * cfg.period
        guess = formation.bottleneck_assignment(upper)
        bound = float(upper[guess, np.arange(len(points))].max())
        exact = straight * cfg.period <= bound + slack + 1e-9
        cost = np.where(exact, np.inf, upper)
    for a, b in zip(*np.nonzero(exact), strict=True):
        try:
            cost[a, b] = cfg.period * periods_alone(ids[a], starts[ids[a]], points[b], work_area, cfg.max_advance,
                                                    table_step=COST_TABLE_STEP, track_width=cfg.track_width,
                                                    line_inside=True if convex else None)
        except NoPath:
            pass
    return cost


WAY_SAMPLES = 12       # points along each straight way the line-of-sight assignment checks


def line_of_sight_assignment(starts: np.ndarray, points: np.ndarray, cost: np.ndarray, cfg: PlannerConfig):
    """An assignment aware of the order (thesis 3.4.3-3.4.4): targets filled farthest from the laser first, each by
    the free barrel whose straight way the fewest barrels still standing at their starts, or already placed, hide or
    stand in; ties by its time alone. Returns assignment[target] = barrel row, or None if a target has no barrel."""
    n, m = len(starts), len(points)
    need = cfg.min_beams + cfg.beam_margin
    f = np.linspace(0.0, 1.0, WAY_SAMPLES)
    way = starts[:, None, None, :] * (1 - f)[:, None] + points[None, :, None, :] * f[:, None]    # (n, m, K, 2)
    lo, hi, rng = beam_span(cfg, way)
    occluders = np.vstack([starts, points])                                                   # (n + m, 2)
    olo, ohi, orng = beam_span(cfg, occluders, cfg.radius + cfg.occlusion_margin)
    # hides[a, b, o]: occluder o alone leaves some point of way a -> b fewer than `need` beams
    seen = visible_past_one((lo[..., None], hi[..., None], rng[..., None]), (olo, ohi, orng))
    hides = (seen < need).any(axis=2)                                                          # (n, m, n + m)
    # or stands in it: closer than the separation to a point past the way's start
    near = np.linalg.norm(way[:, :, 1:, None, :] - occluders, axis=-1) < separation(cfg)
    hides |= near.any(axis=2)
    rows = np.arange(n)
    hides[rows, :, rows] = False                                                                # not by itself
    lx, ly, _ = cfg.laser_pose
    fill = np.argsort(-np.hypot(points[:, 0] - lx, points[:, 1] - ly), kind="stable")     # the order of arrival
    standing = np.ones(n, bool)
    placed = np.zeros(m, bool)
    assignment = np.full(m, -1)
    for b in fill:
        free = np.flatnonzero(standing & np.isfinite(cost[:, b]))
        if not len(free):
            return None
        blocked = hides[free, b][:, np.concatenate([standing, placed])].sum(axis=1)
        a = free[np.lexsort((cost[free, b], blocked))[0]]
        assignment[b] = a
        standing[a] = False
        placed[b] = True
    return _swap_improve(assignment, hides, cost, fill)


def _swap_improve(assignment: np.ndarray, hides: np.ndarray, cost: np.ndarray, fill: np.ndarray,
                  sweeps: int = 4) -> np.ndarray:
    """Local search over the greedy's assignment: swap two targets' barrels while that lowers the count of ways
    hidden or crossed by barrels standing or placed at the time (the fill order kept), without a slower bottleneck."""
    n, m = hides.shape[0], hides.shape[1]
    pos = np.empty(m, int)
    pos[fill] = np.arange(m)
    placed_before = pos[None, :] < pos[:, None]                      # (m, m): b' is placed when b is filled
    cols = np.arange(m)

    def rows_blocked(asg):
        leave = np.full(n, np.inf)                                   # a barrel without a target never leaves
        leave[asg] = pos
        h = hides[asg, cols]                                         # (m, n + m)
        return (h[:, :n] & (leave[None, :] > pos[:, None])).sum(axis=1) + (h[:, n:] & placed_before).sum(axis=1)

    asg = assignment.copy()
    per = rows_blocked(asg)
    worst = float(cost[asg, cols].max())
    for _ in range(sweeps):
        improved = False
        for b in fill:
            if per[b] == 0:
                continue
            for c in cols:
                if c == b or max(cost[asg[c], b], cost[asg[b], c]) > worst:
                    continue
                trial = asg.copy()
                trial[b], trial[c] = asg[c], asg[b]
                rows = rows_blocked(trial)
                if rows.sum() < per.sum():
                    asg, per, improved = trial, rows, True
                    if per[b] == 0:
                        break
        if not improved:
            break
    return asg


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
    # Pass 1: the configured mode over the assignments; pass 2, for a prioritized refusal of a team at the
    # thesis's scale: the thesis's exhaustive search (the reference mode), with its fallback to the parabolas.
    passes = [cfg]
    if cfg.mode == "prioritized" and len(starts) <= EXHAUSTIVE_FALLBACK_N:
        passes.append(replace(cfg, mode="exhaustive"))
    plan, least = None, None
    # the assignments (made as they are needed) and each one's path options, built once for both passes
    assignments = _Lazy(target_assignments(scenario, cfg, starts))
    built: dict = {}
    for mode_cfg in passes:
        for n, targets in enumerate(assignments):
            if len(targets) > len(starts):
                raise ValueError(f"{len(targets)} targets but {len(starts)} barrels")
            if n not in built:
                built[n] = _path_options(scenario, cfg, starts, targets)
            paths, options = built[n]
            # The exhaustive search has one path per barrel: the fastest alone, then the thesis's own parabola
            # where that differs. The prioritized mode chooses among the options itself.
            path_sets = [paths]
            if mode_cfg.mode == "exhaustive":
                thesis = dict(paths)
                for i in paths:
                    try:
                        thesis[i] = plan_global_path(i, starts[i], targets.get(i, starts[i][:2]),
                                                     scenario.world.work_area, track_width=cfg.track_width)
                    except NoPath:
                        pass
                if any(thesis[i].turn != paths[i].turn or thesis[i].parabola != paths[i].parabola for i in paths):
                    path_sets.append(thesis)
            for ps in path_sets:
                try:
                    found = plan_velocities(ps, mode_cfg, options)
                except Infeasible as exc:
                    first_error = first_error or exc
                    continue
                if plan is None or found.makespan < plan.makespan - 1e-9:
                    plan, chosen = found, targets
                break
            # A small team tries its other assignments too, for a shorter makespan, until one reaches the least
            # any assignment can have (the bottleneck's periods alone); a large one keeps its first plan.
            least = executable_bound(paths, cfg) if least is None else least     # of the bottleneck assignment
            if plan is not None and (len(starts) > SMALL_TEAM or plan.makespan <= least + 1e-9):
                break
        if plan is not None:
            break
    if plan is None:
        raise first_error
    targets = chosen
    elapsed = time.perf_counter() - t0
    report = validate(plan, scenario.world.work_area, features=scenario.world.features if features is None
                      else features)
    return PlanResult(plan, targets, elapsed, report)


class _Lazy:
    """An iterable over a generator's items that makes each only when it is first reached, and keeps it."""

    def __init__(self, gen):
        self._gen, self._items = gen, []

    def __iter__(self):
        n = 0
        while True:
            if n == len(self._items):
                try:
                    self._items.append(next(self._gen))
                except StopIteration:
                    return
            yield self._items[n]
            n += 1


def _path_options(scenario: Scenario, cfg: PlannerConfig, starts: dict, targets: dict):
    """(id -> fastest path alone, id -> every path option by completion) for one assignment."""
    paths, options = {}, {}
    for i in sorted(starts):
        target = targets.get(i, starts[i][:2])             # a barrel without a target stays
        opts = path_options(i, starts[i], target, scenario.world.work_area, track_width=cfg.track_width)
        if not opts:                                       # the refusal names the barrel and the target
            fastest_path(i, starts[i], target, scenario.world.work_area, cfg.max_advance, track_width=cfg.track_width)
        options[i] = by_completion(opts, cfg.max_advance, cfg.track_width)
        paths[i] = options[i][0]
    return paths, options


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
            "combinations_tried": result.plan.combinations_tried, "mode": result.plan.config.mode,
            "plan_time_s": result.plan_time_s}
