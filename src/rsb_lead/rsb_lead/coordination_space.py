"""The Velocity Planning Problem (thesis 3.4): virtual coordination spaces with collision and invisible regions, priorities per interacting pair, and a time-stepped search for the fastest feasible combination.

ROS-free. Each barrel follows its global path (global_paths.py); only its progress s(t) is
planned. Time runs in the lead's command periods T (thesis: 5 s, 0.2 Hz): in each period a barrel
holds, turns in place (its first move, when the path needs it) or moves from s_a to s_b along its
path under the barrels' time law (rsb_common.time_law: the thesis's cubic, eq. 4-8, or the trapezoid),
whose peak speed, peak_factor x (s_b - s_a)/T, must stay within peak_speed_fraction of the maximum
speed. The commands tell the barrels the same law, so this is how they will really move, and the
plan's checks hold for the executed motion, not only at waypoints.

Obstacles (thesis 3.4.3, 3.4.4), checked at `samples` instants inside every period:
- collision region: centre distance below the safety distance;
- invisible region: a moving (or turning) barrel must keep at least `min_beams` laser beams on
  it that no nearer barrel blocks, so the lead can keep localizing it; a stationary barrel may be
  hidden.

Thesis 3.4.5, as implemented: every separated obstacle of every pair's coordination space (its
connected areas on a coarse grid) gets a priority, i over j or j over i; the combinations are
tried (up to `max_combinations`). For one combination a time-stepped simulation runs period by
period: the priority in force for a pair is that of its first obstacle not yet passed; the
barrels, in the order those give (a cycle is a deadlock), each move as far along their paths as the
obstacles allow against the barrels already moved this period and the others where they stand
(the thesis's "move at maximum velocity, then replan the lower priority"), and a barrel never
parks in the remaining path of one above it. The feasible combination with the smallest completion
time wins (ties: smallest total time).
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from rsb_common import time_law
from rsb_common.raycast import angular_extent
from rsb_common.scenario import RobotParams

from .global_paths import GlobalPath, path_periods


class Infeasible(ValueError):
    """No priority combination gives a plan that meets every constraint."""


@dataclass(frozen=True)
class PlannerConfig:
    period: float = 5.0              # s, one segment per command period (thesis: 0.2 Hz)
    max_speed: float = 0.5           # m/s, peak speed of a barrel
    safety_distance: float = 0.8     # m, minimum centre distance
    radius: float = RobotParams.radius            # m, barrel radius (for the laser's view)
    track_width: float = RobotParams.track_width  # m, of the barrels (turn in place: wheel speed = yaw rate D/2)
    laser_pose: tuple = (0.0, 0.0, 0.0)
    laser_resolution: float = math.radians(0.5)
    laser_max_range: float = 32.0
    min_beams: int = 3               # beams on a moving barrel for a fix (thesis 3.4.4)
    beam_margin: int = 1             # the planner asks this many more: its beam intervals are within 1 of exact
    occlusion_margin: float = 0.1    # m, the planner widens occluding barrels by this: the barrels stray from the plan
    separation_margin: float = 0.1   # m, the planner keeps this much more than the safety distance, for the same reason
    s_step: float = 0.05             # m, grid of progress along a path
    samples: int = 8                 # checks per period
    max_periods: int = 60
    max_combinations: int = 256      # exhaustive mode: priority combinations tried at most
    mode: str = "prioritized"        # 'prioritized' (scales; prioritized_planning) or 'exhaustive' (thesis 3.4.5, N <= 6)
    search_budget: float = 30.0      # s: the search (either mode) stops after this
    max_simulations: int = 400       # prioritized mode: orders (with their delays) tried at most
    lead_clearance: float = 0.65     # m, barrel centre to the lead robot (at the laser) at least
    time_law: int = time_law.TRAPEZOID  # how the barrels spread each segment over the period (rsb_common.time_law)
    peak_speed_fraction: float = 0.75   # share of max_speed the barrels' peak may reach: the calibrated robot's
                                        # top speed on a straight is 0.47 m/s, so a peak at 0.5 m/s saturates it

    @property
    def peak_factor(self) -> float:
        """The time law's peak speed over its mean (cubic 1.5, trapezoid 1.11)."""
        return time_law.peak_factor(self.time_law)

    @property
    def max_advance(self) -> float:
        """Longest move (outer wheel travel) in one period so the time law's peak stays at peak_speed_fraction x
        max_speed."""
        return self.max_speed * self.peak_speed_fraction * self.period / self.peak_factor


# -- the laser's view --------------------------------------------------------------------------

SEPARATION_SLACK = 1e-6   # m: centres exactly the separation apart keep it (a layout's rounding must not decide)


def separation(cfg: PlannerConfig) -> float:
    """The centre distance the planner keeps (thesis 3.4.3's safety distance + its margin), less the rounding slack."""
    return cfg.safety_distance + cfg.separation_margin - SEPARATION_SLACK


def beam_span(cfg: PlannerConfig, xy, radius: float | None = None):
    """(first, last beam index hit, range) of a barrel (radius, default the barrels') at xy (..., 2); first > last
    when none is hit."""
    radius = cfg.radius if radius is None else radius
    lx, ly, lyaw = cfg.laser_pose
    rng, bearing, half = angular_extent(lx, ly, lyaw, xy, radius)
    start = -np.pi / 2
    nbeams = int(round(np.pi / cfg.laser_resolution)) + 1
    lo = np.ceil((bearing - half - start) / cfg.laser_resolution - 1e-9).astype(int)
    hi = np.floor((bearing + half - start) / cfg.laser_resolution + 1e-9).astype(int)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, nbeams - 1)
    far = rng - radius > cfg.laser_max_range
    lo = np.where(far, 1, lo)
    hi = np.where(far, 0, hi)
    return lo, hi, rng


def interval_visible_beams(cfg: PlannerConfig, target, occluders, occluder_radius: float | None = None) -> np.ndarray:
    """Beams that hit `target` (..., 2) and no nearer occluder (list of (..., 2) arrays broadcasting with it), the
    occluders `occluder_radius` wide (default the barrels' radius)."""
    return visible_beams_behind(beam_span(cfg, target), [beam_span(cfg, occ, occluder_radius) for occ in occluders])


def visible_past_one(target_span, occluder_span) -> np.ndarray:
    """visible_beams_behind(target_span, [occluder_span]) for one occluder, by broadcasting alone (no sort): the
    target's beams less those the occluder blocks where it is nearer. Many occluders at once along an axis of
    their own give each one's count separately."""
    lo, hi, rng = target_span
    olo, ohi, orng = occluder_span
    over = np.where(orng < rng, (np.minimum(hi, ohi) - np.maximum(lo, olo) + 1).clip(min=0), 0)
    return np.maximum(hi - lo + 1, 0) - over


def visible_beams_behind(target_span, occluder_spans) -> np.ndarray:
    """interval_visible_beams from beam spans already computed (beam_span of the target, and of each occluder)."""
    lo, hi, rng = target_span
    count = np.maximum(hi - lo + 1, 0)
    # blocked beams: union of the nearer occluders' spans within [lo, hi]; spans are few, so merge them
    spans = []
    for olo, ohi, orng in occluder_spans:
        nearer = orng < rng
        spans.append((np.where(nearer, np.maximum(olo, lo), 1), np.where(nearer, np.minimum(ohi, hi), 0)))
    if not spans:
        return count
    shape = np.broadcast_shapes(count.shape, *(s[0].shape for s in spans))
    los = np.stack([np.broadcast_to(s[0], shape) for s in spans], axis=-1)
    his = np.stack([np.broadcast_to(s[1], shape) for s in spans], axis=-1)
    order = np.argsort(los, axis=-1)
    los, his = np.take_along_axis(los, order, -1), np.take_along_axis(his, order, -1)
    blocked = np.zeros(shape, dtype=int)
    reach = np.full(shape, -1)                      # last blocked beam so far
    for k in range(los.shape[-1]):
        a, b = los[..., k], his[..., k]
        valid = b >= a
        a2 = np.maximum(a, reach + 1)
        blocked += np.where(valid & (b >= a2), b - a2 + 1, 0)
        reach = np.where(valid, np.maximum(reach, b), reach)
    return np.broadcast_to(count, shape) - blocked


# -- execution model ---------------------------------------------------------------------------

@dataclass
class BarrelPlan:
    """A barrel's periods: ('hold' | 'turn' | 'move', s_from, s_to) for period k = 0, 1, ..."""
    path: GlobalPath
    segments: list = field(default_factory=list)
    period: float = 5.0
    time_law: int = time_law.TRAPEZOID

    @property
    def completion_periods(self) -> int:
        """Periods until it has arrived (after its last non-hold period)."""
        last = [k for k, (kind, *_rest) in enumerate(self.segments) if kind != "hold"]
        return last[-1] + 1 if last else 0

    def state(self, t):
        """(x, y, yaw, moving) at times t (array) of the executed motion."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        T = self.period
        k = np.floor(t / T).astype(int)
        tau = t / T - k
        s = np.zeros_like(t)
        yaw_extra = np.zeros_like(t)
        moving = np.zeros(t.shape, bool)
        for idx, (kind, s0, s1) in enumerate(self.segments):
            here = k == idx
            if kind == "turn":
                yaw_extra = np.where(here, self.path.turn * (time_law.fraction(self.time_law, tau) - 1.0), yaw_extra)
                moving |= here
                s = np.where(here, 0.0, s)
            elif kind == "move":
                s = np.where(here, s0 + (s1 - s0) * time_law.fraction(self.time_law, tau), s)
                moving |= here
            else:
                s = np.where(here, s0, s)
        beyond = k >= len(self.segments)
        final_s = self.segments[-1][2] if self.segments else 0.0
        s = np.where(beyond, final_s, s)
        turned = any(kind == "turn" for kind, *_ in self.segments)
        before_turn = np.zeros(t.shape, bool)
        if turned:
            turn_k = next(i for i, (kind, *_) in enumerate(self.segments) if kind == "turn")
            before_turn = k < turn_k
        xy = self.path.points(s)
        yaw = self.path.yaw(s) + yaw_extra - np.where(before_turn, self.path.turn, 0.0)
        return xy[..., 0], xy[..., 1], yaw, moving

@dataclass
class Plan:
    config: PlannerConfig
    barrels: dict                    # id -> BarrelPlan
    priorities: list                 # [(higher id, lower id), ...] of the chosen combination
    combinations_tried: int = 0

    @property
    def makespan(self) -> float:
        return self.config.period * max((b.completion_periods for b in self.barrels.values()), default=0)

    def lower_bound(self) -> float:
        """max over barrels of path length / max speed plus the turn in place at the wheels' max speed."""
        c = self.config
        return max((b.path.length / c.max_speed + abs(b.path.turn) * c.track_width / 2.0 / c.max_speed
                    for b in self.barrels.values()), default=0.0)

    def sample(self, dt: float = 0.1) -> dict:
        """id -> array (k, 4) of (t, x, y, yaw) from 0 to the makespan."""
        times = np.arange(0.0, self.makespan + dt / 2, dt)
        out = {}
        for i, b in self.barrels.items():
            x, y, yaw, _ = b.state(times)
            out[i] = np.column_stack([times, x, y, yaw])
        return out


# -- planning ----------------------------------------------------------------------------------

def _grid(path: GlobalPath, step: float) -> np.ndarray:
    g = np.arange(0.0, path.length, step)
    return np.append(g, path.length) if path.length - (g[-1] if len(g) else 0.0) > 1e-9 else g


def executable_bound(paths: dict, cfg: PlannerConfig) -> float:
    """The smallest makespan any plan of whole periods can have: the longest path in moves of max_advance, plus a
    period for a turn in place."""
    return cfg.period * max((path_periods(p, cfg.max_advance) for p in paths.values()), default=0)


@dataclass(frozen=True)
class Region:
    """One separated obstacle of the coordination space VCS(i, j) (thesis 3.4.5 step 2): its extent in s_i, s_j."""
    i: int
    j: int
    i_span: tuple                     # (first, last) s_i it covers, m
    j_span: tuple

    def passed(self, s_i: float, s_j: float) -> bool:
        """Resolved: one of the two barrels is beyond it."""
        return s_i > self.i_span[1] or s_j > self.j_span[1]


def obstacle_regions(paths: dict, cfg: PlannerConfig, step: float = 0.1) -> list:
    """The separated obstacles of every pair's coordination space, on a coarse grid: the collision region (centres
    closer than the safety distance, with a margin of the grid) and the invisible regions (a barrel that moves
    hidden by the other), split into connected areas (8-connected)."""
    from scipy import ndimage

    ids = sorted(paths)
    grids = {i: _grid(paths[i], step) for i in ids}
    pts = {i: paths[i].points(grids[i]) for i in ids}
    regions = []
    for i, j in interacting_pairs(paths, cfg, pts, cfg.safety_distance + cfg.separation_margin + 2 * step):
        a, b = pts[i][:, None, :], pts[j][None, :, :]
        occupied = np.linalg.norm(a - b, axis=-1) < cfg.safety_distance + cfg.separation_margin + 2 * step
        if paths[i].length > 1e-6 or paths[i].turn != 0.0:
            occupied |= interval_visible_beams(cfg, a, [b], cfg.radius + cfg.occlusion_margin) < cfg.min_beams + cfg.beam_margin
        if paths[j].length > 1e-6 or paths[j].turn != 0.0:
            occupied |= interval_visible_beams(cfg, b, [a], cfg.radius + cfg.occlusion_margin) < cfg.min_beams + cfg.beam_margin
        labels, n = ndimage.label(occupied, structure=np.ones((3, 3)))
        for k in range(1, n + 1):
            ai, bj = np.nonzero(labels == k)
            regions.append(Region(i, j, (float(grids[i][ai.min()]), float(grids[i][ai.max()])),
                                  (float(grids[j][bj.min()]), float(grids[j][bj.max()]))))
    return regions


def _relative_bearing(cfg: PlannerConfig, xy) -> tuple:
    """(bearing in the laser's frame, (-pi, pi], range) of points xy (..., 2)."""
    lx, ly, lyaw = cfg.laser_pose
    dx, dy = xy[..., 0] - lx, xy[..., 1] - ly
    bearing = np.mod(np.arctan2(dy, dx) - lyaw + np.pi, 2 * np.pi) - np.pi
    return bearing, np.hypot(dx, dy)


def _angular_intervals(cfg: PlannerConfig, centres: np.ndarray, reach: np.ndarray) -> tuple:
    """(low, high) bearing of every disc (centre (N, 2), radius reach (N,)) as seen from the laser; a disc around
    the laser gets the whole circle."""
    bearing, rng = _relative_bearing(cfg, centres)
    half = np.where(rng > reach, np.arcsin(np.clip(reach / np.maximum(rng, 1e-9), 0.0, 1.0)), 2 * np.pi)
    return bearing - half, bearing + half


def interacting_pairs(paths: dict, cfg: PlannerConfig, pts: dict, apart: float) -> list:
    """The pairs (i, j), i < j, whose coordination space can hold an obstacle (thesis 3.4.3, 3.4.4): their paths
    come within `apart` (a k-d tree over the path points), or one of them moves and their sweeps overlap in
    bearing from the laser (a sort of the bearing intervals). A superset: the grid decides."""
    from scipy.spatial import cKDTree

    ids = sorted(paths)
    owner = np.concatenate([np.full(len(pts[i]), k) for k, i in enumerate(ids)])
    tree = cKDTree(np.vstack([pts[i] for i in ids]))
    close = tree.query_pairs(apart, output_type="ndarray")
    a, b = owner[close[:, 0]], owner[close[:, 1]]
    keys = np.unique((np.minimum(a, b) * len(ids) + np.maximum(a, b))[a != b])
    pairs = {(int(k // len(ids)), int(k % len(ids))) for k in keys}
    wide = cfg.radius + cfg.occlusion_margin
    lo, hi, moves = np.empty(len(ids)), np.empty(len(ids)), np.empty(len(ids), bool)
    for k, i in enumerate(ids):
        bearing, rng = _relative_bearing(cfg, pts[i])
        half = np.arcsin(np.clip(wide / np.maximum(rng, 1e-9), 0.0, 1.0))
        lo[k], hi[k] = float(np.min(bearing - half)), float(np.max(bearing + half))
        if hi[k] - lo[k] > np.pi or np.any(rng <= wide):      # across the back of the laser or around it
            lo[k], hi[k] = -4.0, 4.0
        moves[k] = paths[i].length > 1e-6 or paths[i].turn != 0.0
    order = np.argsort(lo)
    active: list = []
    for k in order:                                            # sweep: intervals open at lo[k]
        active = [m for m in active if hi[m] >= lo[k]]
        for m in active:
            if moves[k] or moves[m]:
                pairs.add((min(k, m), max(k, m)))
        active.append(k)
    return [(ids[a], ids[b]) for a, b in sorted(pairs)]


def _orders(ids, regions, limit):
    """Priority combinations, one priority per separated obstacle (thesis 3.4.5 step 3): [(region, winner), ...].
    Combinations whose priorities cannot hold together at the start (a cycle among the first regions of the
    pairs) are skipped; the rest is checked period by period by the simulation."""
    seen = 0
    for bits in itertools.product((0, 1), repeat=len(regions)):
        prio = [(r, r.i if bit == 0 else r.j) for r, bit in zip(regions, bits, strict=True)]
        if _active_order(ids, prio, {i: 0.0 for i in ids}) is None:
            continue
        yield prio
        seen += 1
        if seen >= limit:
            return


def _active(prio, s_now):
    """The priorities in force: per pair, that of its first obstacle not yet passed -> [(winner, loser)]."""
    first = {}
    for r, winner in prio:
        if r.passed(s_now[r.i], s_now[r.j]):
            continue
        key = (r.i, r.j)
        corner = min(r.i_span[0] - s_now[r.i], r.j_span[0] - s_now[r.j])
        if key not in first or corner < first[key][0]:
            first[key] = (corner, winner, r.j if winner == r.i else r.i)
    return [(w, loser) for _, w, loser in first.values()]


def _active_order(ids, prio, s_now):
    return _topological(ids, _active(prio, s_now))


def _topological(ids, edges):
    indeg = {i: 0 for i in ids}
    out = {i: [] for i in ids}
    for a, b in edges:
        out[a].append(b)
        indeg[b] += 1
    ready = sorted(i for i in ids if indeg[i] == 0)
    order = []
    while ready:
        i = ready.pop(0)
        order.append(i)
        for b in out[i]:
            indeg[b] -= 1
            if indeg[b] == 0:
                ready.append(b)
                ready.sort()
    return order if len(order) == len(ids) else None


def _simulate(ids: list, paths: dict, cfg: PlannerConfig, prio: list, static=None):
    """Thesis 3.4.5 for one priority combination: period by period, each barrel in priority order moves as far
    along its path as the obstacles allow (against the higher barrels' motion in this period and the lower ones
    where they stand), else holds. A barrel does not stop within the safety distance of a higher barrel's
    remaining path (it would block it: the thesis's back-tracking of the lower priority's waypoints). Returns
    {id: BarrelPlan} or None when the barrels deadlock within max_periods. The priorities in force change as the
    barrels pass their obstacles (one priority per separated obstacle); a cycle among them is a deadlock."""
    order = list(ids)
    frac = time_law.fraction(cfg.time_law, np.arange(1, cfg.samples + 1) / cfg.samples)   # (Q,)
    need = cfg.min_beams + cfg.beam_margin
    wide = cfg.radius + cfg.occlusion_margin
    apart = separation(cfg)
    steps = np.linspace(1.0, 0.0, 21)                                   # candidate advances, largest first
    s_now = {i: 0.0 for i in order}
    turned = {i: paths[i].turn == 0.0 for i in order}
    segs = {i: [] for i in order}
    corridor = {i: paths[i].points(_grid(paths[i], cfg.s_step)) for i in order}
    grid_s = {i: _grid(paths[i], cfg.s_step) for i in order}

    def done(i):
        return turned[i] and paths[i].length - s_now[i] < 1e-9

    for _period in range(cfg.max_periods):
        if all(done(i) for i in order):
            return {i: BarrelPlan(paths[i], segs[i], cfg.period, cfg.time_law) for i in order}
        edges = _active(prio, s_now)
        order = _topological(ids, edges)
        if order is None:
            break
        higher = {i: set() for i in order}
        for a, b in edges:
            higher[b].add(a)
        motion = {}                                                     # decided this period: (xy (Q, 2), moving)
        progressed = False
        here = {j: paths[j].points(s_now[j]) for j in ids}
        near = _neighbours(ids, here, cfg, apart, wide)

        def now_xy(j, motion=motion, here=here):
            return motion[j] if j in motion else (np.broadcast_to(here[j], (cfg.samples, 2)), False)

        for i in order:
            path = paths[i]
            others = [now_xy(j) for j in near[i]]
            if done(i):
                cands = [("hold", s_now[i], s_now[i])]
            elif not turned[i]:
                cands = [("turn", 0.0, 0.0), ("hold", 0.0, 0.0)]
            else:
                # the outer wheel's travel bounds a period's move (its peak speed is 1.5 x its mean)
                s1 = path.move_end(s_now[i], cfg.max_advance)
                ends = s_now[i] + (s1 - s_now[i]) * steps[:-1]
                cands = [("move", s_now[i], float(e)) for e in ends] + [("hold", s_now[i], s_now[i])]
            chosen = None
            s_k = np.array([[s0, s1] for _, s0, s1 in cands])
            xy = path.points(s_k[:, :1] + (s_k[:, 1:] - s_k[:, :1]) * frac[None])   # (K, Q, 2): holds stay put
            moving = np.array([kind != "hold" for kind, *_ in cands])
            ok = np.ones(len(cands), bool)
            if others:
                occ = np.stack([o[0] for o in others])                          # (M, Q, 2)
                ok &= (np.linalg.norm(occ[None] - xy[:, None], axis=-1) >= apart).all(axis=(1, 2))
                ok &= ~moving | (interval_visible_beams(cfg, xy, [o for o in occ], wide) >= need).all(axis=1)
                for j, (oxy, omoving) in zip(near[i], others, strict=True):
                    if omoving:                                         # j stays visible behind i's move
                        rest = [now_xy(m)[0] for m in near[j] if m != i] + [xy]
                        ok &= (interval_visible_beams(cfg, oxy, rest, wide) >= need).all(axis=1)
            else:
                ok &= ~moving | (interval_visible_beams(cfg, xy, []) >= need).all(axis=1)
            if static is not None:
                ok &= (np.linalg.norm(xy - static[0], axis=-1) >= static[1]).all(axis=1)
            # do not park in a higher barrel's way: where it would block it, or hide it from the laser there
            ways = [corridor[j][grid_s[j] >= s_now[j]] for j in higher[i] if not done(j)]
            if ways:
                way = np.vstack(ways)
                ends_xy = xy[:, -1]                                            # (K, 2)
                parks = (np.linalg.norm(ends_xy[:, None] - way[None], axis=-1) < apart).any(axis=1)
                hides = (interval_visible_beams(cfg, way[None], [ends_xy[:, None]], wide) < need).any(axis=1)
                ok &= ~((parks | hides) & np.array([kind == "move" for kind, *_ in cands]))
            first = np.flatnonzero(ok)
            if len(first):
                k = first[0]
                chosen = cands[k]
                motion[i] = (xy[k], bool(moving[k]))
            if chosen is None:                                          # even holding is unsafe: infeasible
                if _DEBUG:
                    print(f"period {_period}: barrel {i} cannot even hold at s={s_now[i]:.2f}; states {s_now}")
                return None
            segs[i].append(chosen)
            progressed |= chosen[0] != "hold"
            if chosen[0] == "turn":
                turned[i] = True
            s_now[i] = chosen[2] if chosen[0] == "move" else s_now[i]
        if not progressed and not all(done(i) for i in order):
            break                         # nobody moved: the next period is this one again, a deadlock
    if _DEBUG:
        print(f"deadlock: {s_now} turned {turned}")
    return None


def _neighbours(ids: list, here: dict, cfg: PlannerConfig, apart: float, wide: float) -> dict:
    """id -> the barrels that can interact with it within one period (a barrel moves at most max_advance in one):
    closer than apart + 2 max_advance, or overlapping in bearing from the laser (occlusion). A superset."""
    centres = np.array([here[j] for j in ids]).reshape(len(ids), 2)
    reach = np.full(len(ids), cfg.max_advance + wide)
    lo, hi = _angular_intervals(cfg, centres, reach)
    mid, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    gap = np.abs(np.mod(mid[:, None] - mid[None, :] + np.pi, 2 * np.pi) - np.pi)
    overlap = gap <= half[:, None] + half[None, :]
    close = np.linalg.norm(centres[:, None] - centres[None, :], axis=-1) < apart + 2 * cfg.max_advance
    link = overlap | close
    np.fill_diagonal(link, False)
    return {i: [ids[m] for m in np.flatnonzero(link[k])] for k, i in enumerate(ids)}


_DEBUG = False


MODES = ("prioritized", "exhaustive")


def plan_velocities(paths: dict, cfg: PlannerConfig, options: dict | None = None) -> Plan:
    """Thesis 3.4.5: a feasible priority combination (the fastest found) and every barrel's periods. options (the
    prioritized mode): id -> other paths a barrel may take instead (global_paths.path_options)."""
    if cfg.mode not in MODES:
        raise ValueError(f"planner mode must be one of {', '.join(MODES)}, got {cfg.mode!r}")
    ids = sorted(paths)
    static = None
    if cfg.lead_clearance > 0.0:
        static = (np.asarray(cfg.laser_pose[:2], float), cfg.lead_clearance)
    if cfg.mode == "prioritized":
        return _plan_prioritized(ids, paths, cfg, static, options)
    regions = obstacle_regions(paths, cfg)
    pairs = sorted({(r.i, r.j) for r in regions})
    bound = executable_bound(paths, cfg)
    best = None
    tried = 0
    t0 = time.perf_counter()
    for prio in _orders(ids, regions, cfg.max_combinations):
        if time.perf_counter() - t0 > cfg.search_budget:
            break
        tried += 1
        plans = _simulate(ids, paths, cfg, prio, static)
        if plans is None:
            continue
        cand = Plan(cfg, {i: plans[i] for i in ids}, [(r.i, r.j, w, *r.i_span, *r.j_span) for r, w in prio], tried)
        key = (cand.makespan, sum(b.completion_periods for b in cand.barrels.values()))
        if best is None or key < best[0]:
            best = (key, cand)
        if cand.makespan <= bound + 1e-9:                      # cannot do better: stop searching
            break
    if best is None:
        raise Infeasible(f"no priority combination over the {len(regions)} obstacles of the {len(pairs)} interacting "
                         f"pairs {', '.join(f'{a}-{b}' for a, b in pairs) or '(none)'} gives a plan within "
                         f"{cfg.max_periods} periods of {cfg.period} s that keeps {cfg.safety_distance} m apart "
                         f"and {cfg.min_beams} beams on every moving barrel ({tried} combinations tried)")
    plan = best[1]
    plan.combinations_tried = tried
    return plan


def _plan_prioritized(ids, paths, cfg, static, options) -> Plan:
    from .prioritized_planning import plan_in_order

    if options is not None:
        options = {i: [paths[i]] + [p for p in options.get(i, []) if p is not paths[i]] for i in ids}
    else:
        options = {i: [paths[i]] for i in ids}
    res = plan_in_order(ids, paths, cfg, static, cfg.search_budget, cfg.max_simulations, options)
    if res.plans is None:
        by = ", ".join(map(str, sorted(res.blockers))) or "none of the others (the laser's own view or the lead)"
        raise Infeasible(f"prioritized planning found no motion for barrel {res.failed} in {res.simulations} orders "
                         f"of the {len(ids)} barrels: blocked by barrels {by}; constraints: "
                         f"{cfg.safety_distance} m apart, {cfg.min_beams} beams on every moving barrel, "
                         f"{cfg.lead_clearance} m from the lead, within {cfg.max_periods} periods of {cfg.period} s")
    # one priority per interacting pair, over its whole coordination space: the earlier barrel in the order
    rank = {i: n for n, i in enumerate(res.order)}
    prio = [(a, b, a if rank[a] < rank[b] else b, 0.0, res.plans[a].path.length, 0.0, res.plans[b].path.length)
            for a, b in res.pairs]
    return Plan(cfg, {i: res.plans[i] for i in ids}, prio, res.simulations)
