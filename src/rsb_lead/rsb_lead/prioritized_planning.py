"""Prioritized planning in coordination space (thesis 3.4.5 with one order of the barrels instead of all 2^k priority combinations): each barrel in turn gets the fastest period-by-period motion along its path that the barrels before it, already planned, leave free.

ROS-free. Same constraints as the exhaustive search (coordination_space): the separation (with its
margin), the lead's clearance, and the line of sight: a moving or turning barrel keeps min_beams
(+ margin) beams that no nearer barrel blocks, and never hides a moving one. The method is classical
prioritized planning (Erdmann & Lozano-Perez 1987; Silver 2005), in coordination space:
1. an order from the conflict and occlusion structure: a barrel whose start lies in another's way
   (too close to its path, or hiding part of it) goes first; one whose target lies in another's way
   goes after it (conflict_order, a feedback-arc-set ordering);
2. barrel k is planned against the known motion of the barrels before it, period by period, and the
   later ones standing at their starts: a search over (period, progress s) that may wait anywhere it is
   safe to wait, keeping the farthest states of each period (a beam of `beam_width`); it ends when k has
   arrived and may stand there until every barrel before it has finished;
3. repair: when barrel k finds no motion, the barrels that blocked it are recorded; the first of them
   arrives later, or k moves ahead of it in the order (priority swap), or, last, it takes another of its
   path options; then planning restarts from there.
Only interacting pairs (coordination_space.interacting_pairs: a k-d tree and a bearing sweep) are ever
checked, so one barrel costs about periods x beam x candidates x its neighbours.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from rsb_common import time_law

from .coordination_space import (
    BarrelPlan,
    PlannerConfig,
    _grid,
    beam_span,
    interacting_pairs,
    interval_visible_beams,
    separation,
    visible_beams_behind,
    visible_past_one,
)
from .global_paths import by_completion, path_periods

BEAM_WIDTH = 8            # states kept per period: the farthest along, and the one that has not left
MOVE_STEPS = 10           # candidate moves per state: the longest allowed, and 9 shorter ones
MAX_DELAYS = 6            # repair: a blocker's arrival is put off at most this many periods


@dataclass
class Motion:
    """A planned barrel: its positions at the check instants of every period and whether it moves then."""
    xy: np.ndarray            # (T, Q, 2)
    moving: np.ndarray        # (T,) bool
    segments: list
    end: int                  # periods until it has arrived


@dataclass
class OrderResult:
    plans: dict | None        # id -> BarrelPlan
    order: list
    pairs: list               # the interacting pairs (i < j)
    simulations: int          # orders tried
    failed: int | None        # the barrel that found no motion in the last order tried
    blockers: set             # who kept it from moving


def _precedence(pairs: list, paths: dict, cfg: PlannerConfig) -> dict:
    """(a, b) -> votes that a should move before b: a's start lies in b's way (closer than the separation to b's
    path, or hiding part of it from the laser), or b's target lies in a's way."""
    apart = separation(cfg)
    wide = cfg.radius + cfg.occlusion_margin
    need = cfg.min_beams + cfg.beam_margin
    way = {i: paths[i].points(_grid(paths[i], 0.1)) for i in paths}

    def in_way(point, j) -> bool:
        if paths[j].length < 1e-6:
            return False
        pts = way[j][np.linalg.norm(way[j] - paths[j].points(0.0), axis=-1) > 1e-9] if len(way[j]) > 1 else way[j]
        return bool((np.linalg.norm(pts - point, axis=-1) < apart).any()
                    or (interval_visible_beams(cfg, pts, [np.asarray(point)], wide) < need).any())

    votes: dict = {}
    for a, b in pairs:
        for me, other in ((a, b), (b, a)):
            if in_way(paths[me].points(0.0), other):
                votes[(me, other)] = votes.get((me, other), 0) + 1
            if in_way(paths[me].points(paths[me].length), other):
                votes[(other, me)] = votes.get((other, me), 0) + 1
    return votes


def conflict_order(ids: list, pairs: list, paths: dict, cfg: PlannerConfig) -> list:
    """A total order from the precedence votes' net tournament by the greedy feedback-arc-set heuristic of Eades,
    Lin & Smyth (1993), so that the fewest votes are broken; ties: the longer path first."""
    votes = _precedence(pairs, paths, cfg)
    net = {(a, b): v - votes.get((b, a), 0) for (a, b), v in votes.items() if v > votes.get((b, a), 0)}
    left, head, tail = set(ids), [], []
    while left:
        changed = True
        while changed:
            changed = False
            for v in sorted(left):
                if not any((v, u) in net for u in left):
                    tail.insert(0, v)
                    left.discard(v)
                    changed = True
                elif not any((u, v) in net for u in left):
                    head.append(v)
                    left.discard(v)
                    changed = True
        if left:
            v = max(left, key=lambda v: (sum(net.get((v, u), 0) for u in left) - sum(net.get((u, v), 0) for u in left),
                                         paths[v].length, -v))
            head.append(v)
            left.discard(v)
    return head + tail


class _Team:
    """What planning one barrel needs to know of the others: neighbours, starts, planned motions."""

    def __init__(self, paths: dict, cfg: PlannerConfig, pairs: list, static, options: dict | None = None):
        self.paths, self.cfg, self.static = paths, cfg, static
        self.options = {i: by_completion(o, cfg.max_advance, cfg.track_width)
                        for i, o in (options or {i: [p] for i, p in paths.items()}).items()}
        self.chosen: dict = {}          # id -> the path option its motion follows
        self.chosen_index: dict = {}    # id -> that option's index in self.options[id]
        self.nb = {i: set() for i in paths}
        for a, b in pairs:
            self.nb[a].add(b)
            self.nb[b].add(a)
        self.start = {i: paths[i].points(0.0) for i in paths}
        self.planned: dict = {}
        self.frac = time_law.fraction(cfg.time_law, np.arange(1, cfg.samples + 1) / cfg.samples)
        self.T = cfg.max_periods
        self.apart = separation(cfg)
        self.wide = cfg.radius + cfg.occlusion_margin
        self.need = cfg.min_beams + cfg.beam_margin
        self._span_cache: dict = {}
        self._mask_cache: dict = {}     # (k, j, t) -> j's visible-beam mask behind the others, while k is planned
        self._block_cache: dict = {}    # (k, t) -> the beams k's occluders block, by how many of them are nearer
        self._static_from = 0           # while k is planned: the period from which every other barrel stands still
        self.nbeams = int(round(np.pi / cfg.laser_resolution)) + 1      # beam_span's beam indices

    def at(self, j: int, t: int) -> np.ndarray:
        """Barrel j's positions (Q, 2) in period t: planned, or standing at its start."""
        m = self.planned.get(j)
        if m is None:
            return np.broadcast_to(self.start[j], (self.cfg.samples, 2))
        return m.xy[min(t, len(m.xy) - 1)]

    def spans(self, j: int, t: int, wide: bool = True):
        """beam_span of barrel j's positions in period t (as an occluder, widened; or as a target), cached per motion."""
        m = self.planned.get(j)
        key = (j, -1 if m is None else min(t, len(m.xy) - 1), wide)
        hit = self._span_cache.get(key)
        if hit is None or hit[0] is not m:
            hit = (m, beam_span(self.cfg, self.at(j, t), self.wide if wide else None))
            self._span_cache[key] = hit
        return hit[1]

    def moving(self, j: int, t: int) -> bool:
        m = self.planned.get(j)
        return m is not None and t < len(m.moving) and bool(m.moving[t])

    def check(self, k: int, t: int, xy: np.ndarray, moving: np.ndarray, blame: dict | None = None) -> np.ndarray:
        """Which of k's candidate motions xy (C, Q, 2) in period t keep every rule against the others."""
        ok = np.ones(len(xy), bool)
        nb = sorted(self.nb[k])
        occ = [self.at(j, t) for j in nb]
        if occ:
            gaps = np.linalg.norm(xy[None] - np.stack(occ)[:, None], axis=-1)           # (J, C, Q)
            bad = (gaps < self.apart).any(axis=2)                                         # (J, C)
            if blame is not None and bad.any():
                for j, n in zip(nb, bad.sum(axis=1), strict=True):
                    if n:
                        blame[j] = blame.get(j, 0) + int(n)
            ok &= ~bad.any(axis=0)
        mine = beam_span(self.cfg, xy)
        if occ and moving.any():
            occ_spans = [self.spans(j, t) for j in nb]
            seen = self._visible_behind(k, t, nb, occ_spans, mine) >= self.need
            hidden = moving & ~seen.all(axis=1)
            if blame is not None and hidden.any():
                lo, hi, rng = (a[hidden] for a in mine)                                   # (C', Q)
                olo, ohi, orng = (np.stack([np.broadcast_to(sp[n], lo.shape[1:]) for sp in occ_spans])[:, None]
                                  for n in range(3))                                      # (J, 1, Q)
                alone = (visible_past_one((lo, hi, rng), (olo, ohi, orng)) < self.need).any(axis=(1, 2))  # (J,)
                for j in np.asarray(nb)[alone]:
                    blame[int(j)] = blame.get(int(j), 0) + 1
            ok &= ~hidden
        elif moving.any():
            ok &= ~moving | (visible_beams_behind(mine, []) >= self.need).all(axis=1)
        mine_wide = None
        for j in nb:                                   # a planned barrel moving now stays visible behind k
            if not self.moving(j, t):
                continue
            if mine_wide is None:
                mine_wide = beam_span(self.cfg, xy, self.wide)
            hides = ~(self._visible_past(k, j, t, mine_wide) >= self.need).all(axis=1)
            if blame is not None and hides.any():
                blame[j] = blame.get(j, 0) + int(hides.sum())
            ok &= ~hides
        if self.static is not None:
            ok &= (np.linalg.norm(xy - self.static[0], axis=-1) >= self.static[1]).all(axis=1)
        return ok

    def _visible_behind(self, k: int, t: int, nb: list, occ_spans: list, mine) -> np.ndarray:
        """visible_beams_behind(mine (C, Q), occ_spans) from a table cached for the planning of k: per sample, the
        occluders by range and the running count, over the beams, of those the nearest p of them block."""
        key = (k, min(t, self._static_from))
        hit = self._block_cache.get(key)
        if hit is None:
            q = self.cfg.samples
            olo, ohi, orng = (np.stack([np.broadcast_to(sp[n], (q,)) for sp in occ_spans]) for n in range(3))  # (J, Q)
            order = np.argsort(orng, axis=0)
            olo, ohi, orng = (np.take_along_axis(a, order, 0) for a in (olo, ohi, orng))
            beam = np.arange(self.nbeams)
            cover = np.zeros((q, len(occ_spans) + 1, self.nbeams), bool)
            for p in range(len(occ_spans)):
                cover[:, p + 1] = cover[:, p] | ((beam >= olo[p][:, None]) & (beam <= ohi[p][:, None]))
            cum = np.zeros((q, len(occ_spans) + 1, self.nbeams + 1), np.int16)
            np.cumsum(cover, axis=2, out=cum[:, :, 1:])
            hit = (orng, cum)
            self._block_cache[key] = hit
        orng, cum = hit
        lo, hi, rng = mine
        nearer = (orng[None] < rng[:, None]).sum(axis=1)                                # (C, Q): how many block
        rows = np.arange(cum.shape[0])
        lo_c = np.clip(lo, 0, self.nbeams)
        hi_c = np.clip(hi + 1, lo_c, self.nbeams)
        blocked = cum[rows, nearer, hi_c].astype(int) - cum[rows, nearer, lo_c]
        return np.maximum(hi - lo + 1, 0) - blocked

    def _visible_past(self, k: int, j: int, t: int, occluder) -> np.ndarray:
        """visible_beams_behind(j's span in period t, [every neighbour of j but k] + [occluder (C, Q)]) -> (C, Q): j's
        beams left visible behind the others, a mask over its beams cached for the planning of k, then the ones the
        occluder also blocks counted from the mask's running sum."""
        key = (k, j, t)
        hit = self._mask_cache.get(key)
        if hit is None:
            lo, hi, rng = self.spans(j, t, wide=False)
            width = int(max(1, (hi - lo + 1).max()))
            beam = lo[:, None] + np.arange(width)
            vis = beam <= hi[:, None]
            for m in self.nb[j]:
                if m != k:
                    olo, ohi, orng = self.spans(m, t)
                    vis &= ~((orng < rng)[:, None] & (beam >= olo[:, None]) & (beam <= ohi[:, None]))
            cum = np.concatenate([np.zeros((len(lo), 1), int), np.cumsum(vis, axis=1)], axis=1)
            hit = (lo, rng, width, cum)
            self._mask_cache[key] = hit
        lo, rng, width, cum = hit
        klo, khi, krng = occluder
        a = np.clip(klo - lo, 0, width)
        b = np.clip(khi - lo + 1, 0, width)
        rows = np.arange(len(lo))
        blocked = np.where((krng < rng) & (b > a), cum[rows, b] - cum[rows, a], 0)
        return cum[:, -1] - blocked

    def horizon(self) -> int:
        """Periods until every planned barrel has arrived."""
        return max((m.end for m in self.planned.values()), default=0)

    def plan_one(self, k: int, blame: dict, not_before: int = 0, banned=()) -> Motion | None:
        """The earliest arrival of barrel k over its path options but the `banned` ones (chosen by completion time,
        not by rule)."""
        best = None
        self._mask_cache.clear()                        # the others' motions are fixed while k is planned
        self._block_cache.clear()
        self._static_from = max((len(m.xy) for j, m in self.planned.items() if j != k), default=0)
        for n, path in enumerate(self.options[k]):      # sorted by the periods each takes alone: a lower bound
            if n in banned:
                continue
            if best is not None and path_periods(path, self.cfg.max_advance) >= best[0].end:
                break
            m = self._plan_path(k, path, blame, not_before)
            if m is not None and (best is None or m.end < best[0].end):
                best = (m, path, n)
        if best is None:
            return None
        self.chosen[k], self.chosen_index[k] = best[1], best[2]
        return best[0]

    def _plan_path(self, k: int, path, blame: dict, not_before: int = 0) -> Motion | None:
        """The earliest arrival of barrel k along `path`, at the end of period not_before - 1 or later, against the
        planned ones: a beam search over period and progress that keeps the farthest state in each of BEAM_WIDTH
        stretches of the path (places to wait all along it), and the one that has not left."""
        cfg = self.cfg
        turned0 = path.turn == 0.0
        # a state: (s, turned, parent index, segment)
        layers = [[(0.0, turned0, -1, None)]]
        steps = np.linspace(1.0, 0.0, MOVE_STEPS + 1)[:-1]
        static_from = max(self.horizon(), not_before)
        for t in range(self.T):
            cands = []                                   # (s0, s1, kind, parent)
            for p, (s, turned, _, _) in enumerate(layers[-1]):
                cands.append((s, s, "hold", p))
                if not turned:
                    cands.append((s, s, "turn", p))
                elif s < path.length - 1e-9:
                    e = path.move_end(s, cfg.max_advance)
                    if t + 1 < not_before:                   # not there yet: stop short of the target
                        e = min(e, path.length - 0.05)
                    cands += [(s, s + (e - s) * f, "move", p) for f in steps if s + (e - s) * f > s + 1e-9]
            s0 = np.array([c[0] for c in cands])
            s1 = np.array([c[1] for c in cands])
            xy = path.points(s0[:, None] + (s1 - s0)[:, None] * self.frac[None])     # (C, Q, 2)
            moving = np.array([c[2] != "hold" for c in cands])
            ok = self.check(k, t, xy, moving, blame)
            nxt = {}
            for c, good in zip(cands, ok, strict=True):
                if not good:
                    continue
                s_prev, turned_prev = layers[-1][c[3]][:2]
                turned = turned_prev or c[2] == "turn"
                key = (round(c[1], 4), turned)
                if key not in nxt:
                    nxt[key] = (c[1], turned, c[3], (c[2], c[0], c[1]))
            if not nxt:
                return None
            states = sorted(nxt.values(), key=lambda st: (-st[1], -st[0]))
            bins: dict = {}
            for st in states:                            # farthest first: the first in each stretch is its farthest
                bins.setdefault((st[1], min(int(st[0] / max(path.length, 1e-9) * BEAM_WIDTH), BEAM_WIDTH)), st)
            keep = list(bins.values())
            least = min(states, key=lambda st: st[0])
            if least not in keep:
                keep.append(least)                       # the one that waited longest: a safe place to wait
            # From the horizon on the others stand still and the search is a function of its last layer alone: a
            # layer equal to the one before it would repeat forever, so k has no motion (exact, not a cut-off).
            if t >= static_from and {st[:2] for st in keep} == {st[:2] for st in layers[-1]}:
                return None
            layers.append(keep)
            for idx, st in enumerate(keep):
                if st[1] and st[0] >= path.length - 1e-9 and self._may_stay(k, t + 1, path.points(path.length)):
                    return self._motion(path, layers, len(layers) - 1, idx)
        return None

    def _may_stay(self, k: int, t0: int, xy_end) -> bool:
        """Standing at its target from period t0 on does not stop any planned barrel."""
        hold = np.broadcast_to(xy_end, (1, self.cfg.samples, 2))
        return all(self.check(k, t, hold, np.zeros(1, bool))[0] for t in range(t0, max(t0, self.horizon())))

    def _motion(self, path, layers, t_end: int, idx: int) -> Motion:
        segs = []
        while t_end > 0:
            st = layers[t_end][idx]
            segs.append(st[3])
            idx = st[2]
            t_end -= 1
        segs.reverse()
        last = max((n for n, seg in enumerate(segs) if seg[0] != "hold"), default=-1)
        segs = segs[: last + 1]
        xy = np.array([path.points(s0 + (s1 - s0) * self.frac) for _, s0, s1 in segs]).reshape(-1, self.cfg.samples, 2)
        xy = np.concatenate([xy, np.broadcast_to(path.points(path.length), (1, self.cfg.samples, 2))])
        moving = np.array([seg[0] != "hold" for seg in segs] + [False])
        return Motion(xy, moving, segs, len(segs))


def _state(not_before: dict, banned: dict) -> tuple:
    return tuple(sorted(not_before.items())), tuple(sorted((i, tuple(sorted(b))) for i, b in banned.items()))


def plan_in_order(ids: list, paths: dict, cfg: PlannerConfig, static, budget_s: float,
                  max_orders: int, options: dict | None = None) -> OrderResult:
    """Plan the barrels one after another in the conflict order; on a failure move the failed barrel ahead of the
    first barrel that blocked it and plan again from there. options: id -> the paths the barrel may take (its
    default path first); the plan takes the one that arrives first."""
    t0 = time.perf_counter()
    options = options or {i: [paths[i]] for i in ids}
    pts = {i: np.vstack([p.points(_grid(p, 0.1)) for p in options[i]]) for i in ids}
    pairs = interacting_pairs(paths, cfg, pts, cfg.safety_distance + cfg.separation_margin + 0.2)
    order = conflict_order(ids, pairs, paths, cfg)
    team = _Team(paths, cfg, pairs, static, options)
    tried, seen = 0, set()
    failed, blockers = None, set()
    keep_prefix = 0
    delays: dict = {}                  # id -> times its arrival was put off
    not_before: dict = {}              # id -> earliest period end it may arrive at
    banned: dict = {}                  # id -> indices of its path options it may no longer take
    while tried < max_orders and time.perf_counter() - t0 < budget_s:
        tried += 1
        seen.add((tuple(order), _state(not_before, banned)))
        for j in list(team.planned):
            if j not in order[:keep_prefix]:
                del team.planned[j]
        kept = 0                                      # the prefix kept is only what is planned of it
        while kept < keep_prefix and order[kept] in team.planned:
            kept += 1
        for j in order[kept:]:
            team.planned.pop(j, None)
        keep_prefix = kept
        failed = None
        for pos in range(keep_prefix, len(order)):
            k = order[pos]
            blame: dict = {}
            m = team.plan_one(k, blame, not_before.get(k, 0), banned.get(k, ()))
            if m is None:
                failed, blockers = k, {j for j in blame if j in team.planned or j in team.nb[k]}
                break
            team.planned[k] = m
        if failed is None:
            plans = {i: BarrelPlan(team.chosen[i], team.planned[i].segments, cfg.period, cfg.time_law) for i in ids}
            return OrderResult(plans, order, pairs, tried, None, set())
        pos = order.index(failed)
        earlier = [order.index(j) for j in blockers if order.index(j) < pos]
        later = [order.index(j) for j in blockers if order.index(j) > pos]
        # first, the earliest blocker arrives a period later (it leaves its start for the failed barrel, and waits
        # on its way until that one has passed): the thesis's per-obstacle priorities, in time
        if earlier and delays.get(order[min(earlier)], 0) < MAX_DELAYS:
            j = order[min(earlier)]
            delays[j] = delays.get(j, 0) + 1
            not_before[j] = team.planned[j].end + 1
            keep_prefix = min(earlier)
            continue
        key = _state(not_before, banned)
        # then a priority swap: the failed barrel goes just before the first barrel that blocked it
        new = None
        for target in sorted(earlier):
            cand = order[:target] + [failed] + [x for x in order[target:] if x != failed]
            if (tuple(cand), key) not in seen:
                new, keep_prefix = cand, target
                break
        if new is None:
            for target in sorted(later):                # a later barrel standing in its way: let that one go first
                blocker = order[target]
                cand = order[:pos] + [blocker] + [x for x in order[pos:] if x != blocker]
                if (tuple(cand), key) not in seen:
                    new, keep_prefix = cand, pos
                    break
        if new is None and (tuple([failed] + [x for x in order if x != failed]), key) not in seen:
            new, keep_prefix = [failed] + [x for x in order if x != failed], 0       # it goes first of all
        if new is None:
            # last, the earliest blocker that has another way takes it (its way may cross the failed barrel's view or
            # way wherever it waits): a large-neighbourhood move over that pair's paths
            switch = next((order[e] for e in sorted(earlier)
                           if len(banned.get(order[e], ())) + 1 < len(team.options[order[e]])), None)
            if switch is None:
                break
            banned.setdefault(switch, set()).add(team.chosen_index[switch])
            keep_prefix = order.index(switch)
            continue
        order = new
    return OrderResult(None, order, pairs, tried, failed, blockers)
