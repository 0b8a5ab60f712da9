"""Prioritized planning in coordination space (thesis 3.4.5 with one priority combination, chosen first come first served and repaired by priority swaps, instead of all 2^k).

ROS-free. The obstacles and the period-by-period simulation are those of coordination_space (the
same separation, work-area path, lead-clearance and line-of-sight rules); only the choice of the
combination differs. The exhaustive search tries every priority per obstacle, 2^k for k obstacles;
this module:
1. orders the barrels from the conflict and occlusion structure (a barrel whose start lies in another's
   way leaves first, one whose target lies in it arrives last; conflict_order) and gives every obstacle
   of a pair to the earlier barrel;
2. repairs a combination that deadlocks: the simulation reports where the barrels stood and which
   could not go on; an unresolved obstacle that a stuck barrel loses is swapped, first one whose
   winner cannot get out of the way (it has arrived inside it, or is stuck too), and a swapped obstacle
   is never swapped back (a tabu list; priority swaps as in Bennewitz, Burgard & Thrun 2002);
3. improves a feasible plan with the time left in its budget: swaps on the obstacles of the barrel that
   finishes last are kept when the makespan (then the total) drops.
Each simulation costs about one period step per barrel against its neighbours only (a spatial
filter in the simulation), so the search grows with the number of interacting pairs, not as 2^k.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .coordination_space import PlannerConfig, Region, _active_order, _simulate


@dataclass
class SearchResult:
    plans: dict | None             # id -> BarrelPlan, None when no repair found one
    prio: list                     # [(Region, winner)] of the plan (or of the last attempt)
    simulations: int
    failure: dict                  # the last failed simulation's report (where the barrels stood, who was stuck)


def _reach(path, s: float, cfg: PlannerConfig) -> float:
    """Periods a barrel needs at full speed to reach arc length s of its path (its turn in place first)."""
    return (1.0 if path.turn != 0.0 else 0.0) + float(path.wheel_at(s)) / cfg.max_advance


def _precedence(regions: list, paths: dict, cfg: PlannerConfig) -> dict:
    """(a, b) -> votes that a should move before b, from the geometry of each interacting pair: a barrel whose start
    lies in the other's way (closer to its path than the separation, or hiding part of it from the laser) should
    leave first; one whose target lies in the other's way should arrive after it has passed."""
    from .coordination_space import _grid, interval_visible_beams
    apart = cfg.safety_distance + cfg.separation_margin
    wide = cfg.radius + cfg.occlusion_margin
    need = cfg.min_beams + cfg.beam_margin
    way = {i: paths[i].points(_grid(paths[i], 0.1)) for i in paths}
    votes: dict = {}

    def in_way(point, j) -> bool:
        if paths[j].length < 1e-6:
            return False
        pts = way[j]
        return bool((np.linalg.norm(pts - point, axis=-1) < apart).any()
                    or (interval_visible_beams(cfg, pts, [np.asarray(point)], wide) < need).any())

    for a, b in sorted({(r.i, r.j) for r in regions}):
        for me, other in ((a, b), (b, a)):
            if in_way(paths[me].points(0.0), other):
                votes[(me, other)] = votes.get((me, other), 0) + 1
            if in_way(paths[me].points(paths[me].length), other):
                votes[(other, me)] = votes.get((other, me), 0) + 1
    return votes


def conflict_order(ids: list, regions: list, paths: dict, cfg: PlannerConfig) -> list:
    """A total order of the barrels from the conflict and occlusion structure: the precedence votes' net tournament,
    ordered by the greedy feedback-arc-set heuristic of Eades, Lin & Smyth (1993), so the fewest votes are broken;
    ties by the longer path first."""
    votes = _precedence(regions, paths, cfg)
    net = {}
    for (a, b), v in votes.items():
        w = v - votes.get((b, a), 0)
        if w > 0:
            net[(a, b)] = w
    left = set(ids)
    head, tail = [], []
    while left:
        changed = True
        while changed:
            changed = False
            for v in sorted(left):
                if not any((v, u) in net for u in left):          # a sink: last
                    tail.insert(0, v)
                    left.discard(v)
                    changed = True
                elif not any((u, v) in net for u in left):        # a source: first
                    head.append(v)
                    left.discard(v)
                    changed = True
        if left:
            def delta(v):
                return (sum(net.get((v, u), 0) for u in left) - sum(net.get((u, v), 0) for u in left),
                        paths[v].length, -v)
            v = max(left, key=delta)
            head.append(v)
            left.discard(v)
    return head + tail


def order_priorities(regions: list, order: list) -> dict:
    """Region -> winner: the barrel earlier in the order (every obstacle of a pair alike, so no cycle)."""
    rank = {i: k for k, i in enumerate(order)}
    return {r: (r.i if rank[r.i] < rank[r.j] else r.j) for r in regions}


def arrival_priorities(regions: list, paths: dict, cfg: PlannerConfig) -> dict:
    """Region -> winner: first come, first served at full speed; a tie goes to the barrel with more path left."""
    prio = {}
    for r in regions:
        key_i = (_reach(paths[r.i], r.i_span[0], cfg), -(paths[r.i].length - r.i_span[1]), r.i)
        key_j = (_reach(paths[r.j], r.j_span[0], cfg), -(paths[r.j].length - r.j_span[1]), r.j)
        prio[r] = r.i if key_i <= key_j else r.j
    return prio


def _progress(report: dict, paths: dict) -> tuple:
    """How far a failed simulation got: (barrels arrived, -path left in total); larger is better."""
    s = report.get("s", {})
    left = [paths[i].length - s.get(i, 0.0) for i in paths]
    return (sum(1 for x in left if x < 1e-9), -sum(left))


def _makespan_key(plans: dict) -> tuple:
    periods = [b.completion_periods for b in plans.values()]
    return (max(periods, default=0), sum(periods))


def _swap(r: Region, winner: int) -> int:
    return r.j if winner == r.i else r.i


def search(ids: list, paths: dict, cfg: PlannerConfig, regions: list, static, budget_s: float,
           max_simulations: int, bound_periods: int | None = None) -> SearchResult:
    """Find a feasible combination (repair) and improve it within budget_s and max_simulations."""
    t0 = time.perf_counter()
    prio = order_priorities(regions, conflict_order(ids, regions, paths, cfg))
    sims = 0

    def run(p):
        nonlocal sims
        sims += 1
        report = {}
        return _simulate(ids, paths, cfg, list(p.items()), static, report), report

    plans, report = run(prio)
    tabu: set = set()
    while plans is None and sims < max_simulations and time.perf_counter() - t0 < budget_s:
        s, stuck = report["s"], set(report["stuck"])
        arrived = {i for i in ids if paths[i].length - s[i] < 1e-9}
        # obstacles a stuck barrel loses, first those whose winner cannot get out of the way (it has arrived and
        # stands in it, or is stuck too), then the nearest to where the two stand
        blockers = report.get("blockers", {})
        blocking = {(min(a, b), max(a, b)) for a, bs in blockers.items() for b in bs}
        cands = [r for r in regions if r not in tabu and not r.passed(s[r.i], s[r.j])
                 and ((r.i, r.j) in blocking or _swap(r, prio[r]) in stuck)]
        # the obstacles between a stuck barrel and the one that keeps it from moving first, then those a stuck
        # barrel loses to one that cannot get out of the way, the nearest to where they stand first
        cands.sort(key=lambda r: ((r.i, r.j) not in blocking, prio[r] not in arrived | stuck,
                                  max(r.i_span[0] - s[r.i], 0.0) + max(r.j_span[0] - s[r.j], 0.0)))
        trial = None
        for r in cands:
            tabu.add(r)
            flipped = dict(prio)
            flipped[r] = _swap(r, prio[r])
            if _active_order(ids, list(flipped.items()), {i: 0.0 for i in ids}) is not None:   # no cycle at start
                trial = flipped
                break
        if trial is None:
            break
        prio = trial                                           # a swap is kept (tabu: never undone)
        plans, report = run(prio)
    if plans is None:
        return SearchResult(None, list(prio.items()), sims, report)
    # improve: swaps on the obstacles of the barrels that finish last
    best = _makespan_key(plans)
    tried: set = set()
    while sims < max_simulations and time.perf_counter() - t0 < budget_s:
        if bound_periods is not None and best[0] <= bound_periods:
            break                                             # cannot do better
        last = max(b.completion_periods for b in plans.values())
        critical = {i for i, b in plans.items() if b.completion_periods == last}
        cands = [r for r in regions if _swap(r, prio[r]) in critical and r not in tried]
        if not cands:
            break
        r = cands[0]
        tried.add(r)
        trial = dict(prio)
        trial[r] = _swap(r, prio[r])
        new_plans, _ = run(trial)
        if new_plans is not None and _makespan_key(new_plans) < best:
            prio, plans, best = trial, new_plans, _makespan_key(new_plans)
            tried = set()
    return SearchResult(plans, list(prio.items()), sims, {})
