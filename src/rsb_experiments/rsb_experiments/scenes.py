"""Scenario generation (thesis 6.3's field test, scaled up): a lane closure or a seeded random scene for N barrels, as a scenario document the loader accepts.

A closure scene is the field test's road (REP-103 map frame, x along the road, y to the left): curb
at y = -5 m, the closed right lane from y = -3 to 0, the open lane from 0 to 3. The barrels are staged
on the shoulder (one row 1.1 m apart along the road, two rows 0.95 m apart above 20 barrels), as a crew drops them, and
the goal is the MUTCD merging taper with its tangent (rsb_lead.formation), scaled so that the device
spacing is `spacing` m. The lead's laser stands across the road at the median, in the middle of the
formation, looking back across it. A random scene puts starts and targets at seeded random places in
the half disc that one laser sees with enough beams on every barrel.

Both kinds keep every barrel within the laser's `visible_range`: the range at which a barrel still
covers min_beams + 2 beams at the chosen resolution (a 0.5 m drum at 0.25 deg: 22.9 m). One fixed
LMS200 cannot see a longer formation; that needs a lead that moves along the road.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from rsb_common.scenario import ClosureLayout, LaneClosure, LeadSpec, RobotParams, load_scenario_dict
from rsb_lead import formation

CURB_Y, EDGE_Y = -5.0, -3.0     # m, the field test's road: the curb, the closed lane's edge line
STAGING_DX = 1.1                                             # m, along the road in a row
# the rows on the shoulder: the one by the lane 0.4 m inside the edge line, the other more than the planner's
# separation (safety distance + its 0.1 m margin) behind it, so a barrel may turn in place beside its neighbour
STAGING_ROWS_Y = (EDGE_Y - 0.4 - (RobotParams.safety_distance + 0.15), EDGE_Y - 0.4)
RANDOM_STAGING_DX = 1.6      # m of shoulder per barrel staged at random
ONE_ROW_MAX = 20              # barrels staged in one row; more in two (the row by the lane leaves first)
BEAMS_NEEDED = 3 + 2          # beams a moving barrel must cover: the lead's min_beams, +1 planner margin, +1 quantization


def visible_range(resolution_deg: float, radius: float = RobotParams.radius, beams: int = BEAMS_NEEDED) -> float:
    """Largest range (m) at which a barrel of `radius` spans `beams` beams of `resolution_deg` (thesis 3.4.4)."""
    return radius / math.sin(math.radians(beams * resolution_deg) / 2.0)


def _doc(name: str, seed: int, work_area, laser_pose, resolution_deg: float, barrels, goal: dict,
         features=()) -> dict:
    return {
        "name": name, "seed": int(seed),
        "world": {"work_area": [[round(float(x), 4), round(float(y), 4)] for x, y in work_area],
                  "features": list(features)},
        "laser": {"pose": [round(float(v), 4) for v in laser_pose], "resolution_deg": resolution_deg,
                  "max_range": 32.0},
        "robot": {"radius": RobotParams.radius, "max_speed": RobotParams.max_speed,
                  "safety_distance": RobotParams.safety_distance},
        "barrels": [{"id": i + 1, "pose": [round(float(x), 4), round(float(y), 4), round(float(yaw), 4)]}
                    for i, (x, y, yaw) in enumerate(barrels)],
        "goal": goal,
    }


def closure_scene(n: int, speed_mph: float = 45.0, lane_width: float = 3.0, spacing: float = 1.0,
                  resolution_deg: float = 0.25, per_row: int | None = None, seed: int = 7, side: str = "right",
                  lanes: int = 2, scale: float | None = None, layout: dict | None = None,
                  staging: str = "rows", explicit=None) -> dict:
    """N barrels staged on the shoulder close the right (or left) lane of `lanes`: the merging taper and its tangent
    (or the full layout: shoulder taper, buffer, tangent, downstream taper), `spacing` m between the taper's devices
    along the road (scale = spacing / S ft) unless `scale` is given. staging: 'rows' along the shoulder, or 'random'
    (seeded places on the shoulder strip beside the formation, any heading). explicit: N (x, y) targets (map frame,
    as for the right side; mirrored for the left) instead of the closure, each barrel's by the matching of least
    total distance."""
    if n < 2:
        raise ValueError(f"a closure scene needs at least 2 barrels, got {n}")
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    if staging not in ("rows", "random"):
        raise ValueError(f"staging must be 'rows' or 'random', got {staging!r}")
    if scale is None:
        scale = spacing / formation.device_spacing_m(speed_mph)
    if not 0.0 < scale <= 1.0:
        raise ValueError(f"scale {scale:g} (spacing {spacing:g} m at {speed_mph:g} mph, MUTCD spacing "
                         f"{formation.device_spacing_m(speed_mph):.2f} m) must be in (0, 1]")
    far_y = EDGE_Y + lane_width
    layout_spec = None if layout is None else ClosureLayout(**layout)
    # built for the right lane; a left closure is its mirror image across the road's centre line (y -> -y)
    closure = LaneClosure(side="right", lane_width=lane_width, speed_mph=speed_mph, start_x=0.0,
                          edge_y=EDGE_Y, lanes=lanes, scale=scale, layout=layout_spec)
    if explicit is None:
        targets = np.asarray(formation.merging_taper(closure, n))
    else:
        targets = np.asarray(explicit, float).reshape(-1, 2) * (1.0, 1.0 if side == "right" else -1.0)
        if len(targets) != n:
            raise ValueError(f"{len(targets)} explicit targets for {n} barrels")
    x0, x1 = float(targets[:, 0].min()), float(targets[:, 0].max())
    mid = (x0 + x1) / 2.0
    if staging == "rows":
        starts = _staging_rows(n, mid, per_row)
    else:
        half = max(x1 - x0, RANDOM_STAGING_DX * n) / 2.0       # a strip long enough for n at random
        starts = _staging_random(n, mid - half, mid + half, np.random.default_rng(seed))
    laser = (float(mid), EDGE_Y + lanes * lane_width, -math.pi / 2)       # across the road, at its far edge
    reach = visible_range(resolution_deg)
    pts = np.vstack([targets, starts[:, :2]])
    far = float(np.max(np.hypot(pts[:, 0] - laser[0], pts[:, 1] - laser[1])))
    if far > reach:
        raise ValueError(f"{n} barrels: the formation and the staging rows reach {far:.1f} m from the laser, beyond "
                         f"the {reach:.1f} m at which a barrel covers {BEAMS_NEEDED} beams of {resolution_deg} deg; "
                         f"one fixed laser cannot see it (a smaller spacing, a finer resolution, or a moving lead)")
    lo, hi = min(x0, float(starts[:, 0].min())) - 2.0, max(x1, float(starts[:, 0].max())) + 2.0
    shoulder = CURB_Y if layout_spec is None or layout_spec.shoulder_width is None else \
        min(CURB_Y, EDGE_Y - layout_spec.shoulder_width - 0.5)
    work_area = [(lo, shoulder), (hi, shoulder), (hi, far_y + 0.3), (lo, far_y + 0.3)]
    features = [{"kind": "line", "points": [[round(lo, 3), shoulder], [round(hi, 3), shoulder]], "label": "curb"}]
    goal = {"lane_closure": closure.to_dict()}
    if explicit is not None:                 # each barrel's target: the matching of least total distance
        from scipy.optimize import linear_sum_assignment
        _, match = linear_sum_assignment(np.linalg.norm(starts[:, None, :2] - targets[None], axis=-1))
        goal = {"targets": [{"id": i + 1, "position": [round(float(x), 4), round(float(y), 4)]}
                            for i, (x, y) in enumerate(targets[match])]}
    if side == "left":
        starts = starts * (1.0, -1.0, -1.0)
        laser = (laser[0], -laser[1], math.pi / 2)
        work_area = [(x, -y) for x, y in reversed(work_area)]
        for f in features:
            f["points"] = [[x, -y] for x, y in f["points"]]
        if explicit is None:
            goal["lane_closure"].update(side="left", edge_y=-EDGE_Y)
        else:
            for t in goal["targets"]:
                t["position"][1] = -t["position"][1]
    name = f"closure-{n}" if explicit is None else f"targets-{n}"
    return _doc(name, seed, work_area, laser, resolution_deg, starts, goal, features)


def _staging_rows(n: int, mid: float, per_row: int | None) -> np.ndarray:
    """Poses of n barrels in the shoulder's rows centred on x = mid, facing along the road."""
    rows = len(STAGING_ROWS_Y)
    per_row = per_row or (n if n <= ONE_ROW_MAX else math.ceil(n / rows))
    k = np.arange(n)
    row = k // per_row
    if row.max() >= rows:
        raise ValueError(f"{n} barrels do not fit {rows} staging rows of {per_row}")
    in_row = k % per_row
    count = np.minimum(per_row, n - row * per_row)
    xs = mid + STAGING_DX * (in_row - (count - 1) / 2.0)
    return np.column_stack([xs, np.asarray(STAGING_ROWS_Y)[row], np.zeros(n)])


def _staging_random(n: int, x0: float, x1: float, rng, min_gap: float = 1.2) -> np.ndarray:
    """Seeded poses of n barrels on the shoulder strip (between the rows' lines) along x0..x1, any heading,
    every two at least min_gap m apart."""
    y_lo, y_hi = min(STAGING_ROWS_Y), max(STAGING_ROWS_Y)
    pts = np.empty((0, 2))
    for _ in range(200):
        cand = np.column_stack([rng.uniform(x0, x1, 4 * n), rng.uniform(y_lo, y_hi, 4 * n)])
        for c in cand:
            if not len(pts) or np.min(np.hypot(*(pts - c).T)) >= min_gap:
                pts = np.vstack([pts, c])
                if len(pts) == n:
                    return np.column_stack([pts, rng.uniform(-math.pi, math.pi, n)])
    raise ValueError(f"cannot place {n} barrels {min_gap} m apart on the shoulder beside x {x0:.1f}..{x1:.1f}")


def random_scene(n: int, seed: int, resolution_deg: float = 0.25, min_gap: float = 1.2) -> dict:
    """N barrels with seeded random start poses and targets, every point at least `min_gap` m from every other, in
    the half disc in front of the laser where it sees a barrel with enough beams."""
    rng = np.random.default_rng(seed)
    reach = visible_range(resolution_deg) - 1.0
    near = 1.5                                     # m, clear of the lead robot at the laser
    pts = np.empty((0, 2))
    tries = 0
    while len(pts) < 2 * n:
        tries += 1
        if tries > 200:
            raise ValueError(f"cannot place {2 * n} points {min_gap} m apart within {reach:.1f} m of the laser")
        r = np.sqrt(rng.uniform(near**2, reach**2, 4 * n))
        a = rng.uniform(0.15, math.pi - 0.15, 4 * n)
        cand = np.column_stack([r * np.cos(a), r * np.sin(a)])
        for c in cand:
            if c[1] < near:
                continue
            if len(pts) and np.min(np.hypot(*(pts - c).T)) < min_gap:
                continue
            pts = np.vstack([pts, c])
            if len(pts) == 2 * n:
                break
    starts = np.column_stack([pts[:n], rng.uniform(-math.pi, math.pi, n)])
    # each barrel's target: the matching of least total distance (no two straight ways cross), as an operator
    # would give them, rather than a random pairing across the whole area
    from scipy.optimize import linear_sum_assignment
    _, match = linear_sum_assignment(np.linalg.norm(pts[:n, None] - pts[None, n:], axis=-1))
    targets = pts[n:][match]
    work_area = [(-reach - 1, 0.6), (reach + 1, 0.6), (reach + 1, reach + 1), (-reach - 1, reach + 1)]
    goal = {"targets": [{"id": i + 1, "position": [round(float(x), 4), round(float(y), 4)]}
                        for i, (x, y) in enumerate(targets)]}
    return _doc(f"random-{n}-seed{seed}", seed, work_area, (0.0, 0.0, math.pi / 2), resolution_deg, starts, goal)


# A full-size road for the moving lead (issue 13): 3.6 m (12 ft) lanes and a 3.6 m shoulder outside the closed
# lane's edge line. The lead is a small shoulder robot (about 1 m wide) that drives 0.6 m inside the curb, its laser
# on its left side looking across the road. It drops each barrel 0.6 m outside the edge line, beside its own target,
# as it passes it (a serial cone machine's way), so that a barrel drives only across the road and never crosses the
# lead's line, and deploys it from a station beyond the drop. A shoulder taper covers the shoulder's inner 1.5 m, the
# part the lead (and its clearance) does not drive on, so that every device is on the laser's side of its line.
HIGHWAY_LANE_WIDTH = 3.6
HIGHWAY_SHOULDER = 3.6
HIGHWAY_LEAD_INSET = 0.6              # m, the lead's line inside the curb
HIGHWAY_LASER_MOUNT = (0.0, 0.5, math.pi / 2)   # on the vehicle's left side, looking across the road
HIGHWAY_DROP_OFFSET = 0.6
HIGHWAY_UPSTREAM = 20.0               # m: the lead starts this far before the first device
# The lead's own localization: an RTK GNSS/INS with a dual-antenna heading (docs/moving-lead.md). Its fix is the RTK
# solution's, 2 cm per axis and 0.1 deg of heading, with no odometry drift (the 10-Hz fix bounds it). Placing devices
# to 10 cm in the map frame needs that: with an uncorrected receiver (PoseNoiseSpec's defaults, 0.5 m and 0.5 deg)
# the lead is 0.3-0.6 m off at its first stations, and so is every device it places from them.
HIGHWAY_POSE_NOISE = {"gnss_sigma": 0.02, "yaw_sigma": round(math.radians(0.1), 6), "scale_error_sigma": 0.0,
                      "heading_walk": 0.0}
HIGHWAY_LAYOUTS = {                   # MUTCD 6K.01 parts, full size (m); the 65 mph tangent takes the barrels left
    45: None,
    65: {"shoulder_width": 1.5, "buffer": 60.0, "downstream_taper": 30.0},
}


def highway_scene(speed_mph: float, n: int, layout: dict | None = None, lanes: int = 2, seed: int = 7,
                  resolution_deg: float = 0.25, zone: dict | None = None, zone_shifts: int = 0) -> dict:
    """A full-size closure of the right lane (scale 1) for a lead that drives the shoulder: the merging taper with
    its tangent (or `layout`), each barrel dropped on the shoulder beside its target facing across the road, and a
    `lead` block whose laser looks across the road; every barrel's start and target lie within one station's view
    (rsb_lead.stations, checked here), so none is handed over on its way out.

    zone: goal.moving_zone ({speed m/s, length m}); the closure is then one lattice (the tangent at the taper's
    interval) and the road and work area reach zone_shifts columns further downstream, for the shifts it runs."""
    from rsb_lead.stations import plan_stations
    if n < 2:
        raise ValueError(f"a closure needs at least 2 barrels, got {n}")
    layout_spec = None if layout is None else ClosureLayout(**layout)
    closure = LaneClosure(side="right", lane_width=HIGHWAY_LANE_WIDTH, speed_mph=float(speed_mph), start_x=0.0,
                          edge_y=EDGE_Y, lanes=lanes, scale=1.0, layout=layout_spec)
    targets = np.asarray(formation.merging_taper(closure, n, uniform=zone is not None))
    curb_y = EDGE_Y - HIGHWAY_SHOULDER
    drop_y, lead_y = EDGE_Y - HIGHWAY_DROP_OFFSET, curb_y + HIGHWAY_LEAD_INSET
    starts = np.column_stack([targets[:, 0], np.full(n, drop_y), np.full(n, math.pi / 2)])
    x0, x1 = float(targets[:, 0].min()), float(targets[:, 0].max())
    # stations see each barrel from at most the range at which it covers BEAMS_NEEDED beams
    usable = math.floor(visible_range(resolution_deg) * 10.0) / 10.0
    spec = LeadSpec(start_x=x0 - HIGHWAY_UPSTREAM, shoulder_y=lead_y, laser_mount=HIGHWAY_LASER_MOUNT,
                    usable_range=usable)
    laser_y, laser_yaw = spec.laser_pose_at(spec.start_x)[1:]
    points = np.stack([targets, starts[:, :2]], axis=1)
    plan_stations(points, laser_y, laser_yaw, spec.start_x, x1 + HIGHWAY_UPSTREAM, usable_range_m=spec.usable_range)
    far_y = EDGE_Y + HIGHWAY_LANE_WIDTH
    ahead = 0.0 if zone is None else zone_shifts * float(np.diff(targets[:, 0]).mean())
    lo, hi = spec.start_x - 5.0, x1 + ahead + HIGHWAY_UPSTREAM + 5.0
    work_area = [(lo, curb_y), (hi, curb_y), (hi, far_y + 0.3), (lo, far_y + 0.3)]
    features = [{"kind": "line", "points": [[round(lo, 3), curb_y], [round(hi, 3), curb_y]], "label": "curb"}]
    goal = {"lane_closure": closure.to_dict()}
    if zone is not None:
        goal["moving_zone"] = {k: float(v) for k, v in zone.items()}
    name = f"highway-{speed_mph:g}mph-{n}" + ("" if zone is None else "-moving-zone")
    doc = _doc(name, seed, work_area, (0.0, 0.0, 0.0), resolution_deg, starts, goal, features)
    del doc["laser"]["pose"]
    doc["laser"]["max_range"] = 80.0                    # the LMS200's reach; the stations plan within usable_range
    doc["lead"] = {"start_x": round(spec.start_x, 4), "shoulder_y": round(spec.shoulder_y, 4),
                   "laser_mount": [round(v, 6) for v in spec.laser_mount], "usable_range": usable,
                   "pose_noise": dict(HIGHWAY_POSE_NOISE)}
    return doc


def hidden_at_start(doc: dict) -> list[int]:
    """Ids of the barrels of a fixed-laser scene that the lead cannot detect where they start: fewer than min_beams
    beams reach them past the others (identification would fail). Two staging rows hide part of the far row."""
    from rsb_lead.localization.params import DEFAULTS
    from rsb_lead.localization.visibility import cast_visible_beams
    xy = np.array([b["pose"][:2] for b in doc["barrels"]], dtype=float)
    res = math.radians(doc["laser"]["resolution_deg"])
    beams = [cast_visible_beams(doc["laser"]["pose"], xy[i], np.delete(xy, i, axis=0), require_centre=True,
                                resolution=res, max_range=doc["laser"].get("max_range", 32.0))
             for i in range(len(xy))]
    return [int(b["id"]) for b, n in zip(doc["barrels"], beams, strict=True) if n < DEFAULTS.min_beams]


def scenario_of(doc: dict, source: str = "<generated>"):
    """The loader's Scenario of a generated document (it must pass every check a file does)."""
    return load_scenario_dict(doc, source)


def write_scene(doc: dict, path: Path, header: str) -> None:
    """Write the document as YAML after the loader has accepted it; refuses to overwrite."""
    scenario_of(doc, str(path))
    path = Path(path)
    if path.exists():
        raise ValueError(f"{path}: already exists")
    text = "".join(f"# {line}\n" for line in header.splitlines()) + yaml.safe_dump(doc, sort_keys=False)
    path.write_text(text)
