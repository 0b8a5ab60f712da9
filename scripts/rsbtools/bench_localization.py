"""`rsb bench localization`: speed and accuracy of the lead's barrel localization (rsb_lead.localization) on simulated LMS200 scans.

Speed: a straight road (the curb at y = -5.5 m, the median barrier at y = 5.1 m, the scanner at
(0, -4.5) looking along +x) with 10 and 100 barrels placed at random, at least the 0.8 m safety
distance apart, over x 2 .. 25 m and the road's width. Each scan goes through the whole pipeline
(`Localizer.process`: filter, segment, fit, associate to predictions 3 cm off the truth); the
figure is wall time per scan in this process, the median of 5 passes over the same scans. The
stages are also timed one by one.

Accuracy: the field-test scenario's scanner and world (curb, median barrier, a worker, a parked
car). In each scan one barrel is at exactly 5, 10, 15 or 20 m from the scanner at a random bearing
in view (clear of the features, not behind a wall), with 3 more barrels at random in view between
1 m and the range + 3 m as occluders; the scan has the LMS200's 5 mm noise and 10 mm steps.
The RMS is over the scans in which that barrel was detected and associated (gate 0.5 m); the
detection rate and the reasons for the others are reported beside it.
"""
from __future__ import annotations

import json
import math
import statistics
import time
from pathlib import Path

import numpy as np

SIZES = (10, 100)
RANGES = (5.0, 10.0, 15.0, 20.0)
GOAL_MS = {10: 2.0, 100: 10.0}        # ms per scan, whole pipeline
GOAL_RMS_M = 0.02                     # m, up to 15 m
GOAL_RMS_RANGE = 15.0
REPO = Path(__file__).resolve().parents[2]


def random_barrels(rng, n: int, x_range, y_range, min_distance: float = 0.8, fixed=()) -> np.ndarray:
    """n positions uniform in the box, each at least min_distance from the others and from `fixed`."""
    pts = [np.asarray(p, dtype=float) for p in fixed]
    out = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 200_000:
            raise RuntimeError(f"cannot place {n} barrels {min_distance} m apart in {x_range} x {y_range}")
        p = np.array([rng.uniform(*x_range), rng.uniform(*y_range)])
        if all(math.hypot(*(p - q)) >= min_distance for q in pts):
            pts.append(p)
            out.append(p)
    return np.array(out).reshape(-1, 2)


def _scan_args(laser):
    a = laser.angles()
    return float(a[0]), float(a[-1]), float(a[1] - a[0]), laser.min_range, laser.max_range


def bench_speed(n: int, scans: int = 200, seed: int = 1) -> dict:
    from rsb_common.raycast import polyline_segments
    from rsb_lead.localization import Localizer, associate, filter_scan, fit_barrels, segment_scan
    from rsb_sim.laser import LaserParams, scan

    rng = np.random.default_rng(seed)
    laser = LaserParams(resolution_deg=0.5)
    pose = (0.0, -4.5, 0.0)
    segments = np.vstack([polyline_segments([[-2.0, y], [40.0, y]]) for y in (-5.5, 5.1)])   # curb, median barrier
    xy = random_barrels(rng, n, (2.0, 25.0), (-5.2, 4.8))
    circles = np.column_stack([xy, np.full(n, 0.25)])
    ranges = [scan(pose, laser, circles, segments, rng) for _ in range(scans)]
    predictions = {i + 1: tuple(p + rng.normal(0.0, 0.03, 2)) for i, p in enumerate(xy)}
    fields = _scan_args(laser)
    loc = Localizer(pose)
    loc.process(ranges[0], *fields, predictions)             # warm up
    passes = []
    for _ in range(5):
        t0 = time.perf_counter()
        for r in ranges:
            res = loc.process(r, *fields, predictions)
        passes.append((time.perf_counter() - t0) / scans * 1e3)
    stages = {"filter": 0.0, "segment": 0.0, "fit": 0.0, "associate": 0.0}
    detected = matched = 0
    for r in ranges:
        t0 = time.perf_counter()
        fs = filter_scan(r, *fields, pose)
        t1 = time.perf_counter()
        seg = segment_scan(fs, loc.params.jump_fixed_m, loc.params.jump_frac)
        t2 = time.perf_counter()
        det, _ = fit_barrels(fs, seg, loc.params)
        t3 = time.perf_counter()
        assoc = associate(det, predictions, loc.gate_m)
        t4 = time.perf_counter()
        for key, dt in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            stages[key] += dt
        detected += len(det)
        matched += len(assoc.matches)
    reasons = {}
    for reason in res.association.not_visible.values():
        reasons[reason] = reasons.get(reason, 0) + 1
    return {"n": n, "scans": scans, "ms_per_scan": statistics.median(passes), "ms_passes": passes,
            "stage_ms": {k: v / scans * 1e3 for k, v in stages.items()},
            "detections_per_scan": detected / scans, "matched_per_scan": matched / scans,
            "not_visible_last_scan": reasons, "goal_ms": GOAL_MS.get(n)}


def field_scene(scenario_path: Path | None = None):
    """(laser pose, LaserParams, world circles, world segments, barrel radius) of the field-test scenario."""
    from rsb_common.raycast import world_geometry
    from rsb_common.scenario import load_scenario
    from rsb_sim.laser import LaserParams

    sc = load_scenario(scenario_path or REPO / "scenarios" / "lane_closure_field_test.yaml")
    circles, segments = world_geometry(sc.world.features)
    laser = LaserParams(resolution_deg=sc.laser.resolution_deg, max_range=sc.laser.max_range)
    return tuple(sc.laser.pose), laser, circles, segments, sc.robot.radius


def _segment_distance(p, segments) -> np.ndarray:
    a, b = segments[:, :2], segments[:, 2:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    return np.hypot(*(a + t[:, None] * ab - p).T)


def _crosses(p, q, segments) -> bool:
    """Whether the segment p-q crosses any of the segments (x0 y0 x1 y1)."""
    a, b = segments[:, :2], segments[:, 2:]

    def side(u, v, w):
        return np.sign((v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0]))

    return bool(np.any((side(a, b, p) != side(a, b, q)) & (side(p, q, a) != side(p, q, b))))


def place_in_view(rng, pose, range_lo, range_hi, world_circles, world_segments, radius, fixed=(), n=1,
                  min_distance=0.8, clearance=0.05) -> np.ndarray:
    """n barrel positions at a range in [range_lo, range_hi] and a bearing within +-85 deg of the scanner's heading,
    clear of the world features by `clearance`, not behind a wall from the scanner, min_distance from each other and `fixed`."""
    x0, y0, yaw = pose
    out, pts = [], [np.asarray(p, dtype=float) for p in fixed]
    for _ in range(100_000):
        if len(out) == n:
            break
        rng_m, bearing = rng.uniform(range_lo, range_hi), yaw + rng.uniform(-1.48, 1.48)
        p = np.array([x0 + rng_m * math.cos(bearing), y0 + rng_m * math.sin(bearing)])
        if len(world_segments) and (np.min(_segment_distance(p, world_segments)) < radius + clearance
                                    or _crosses(np.array([x0, y0]), p, world_segments)):
            continue
        if len(world_circles) and np.any(np.hypot(*(world_circles[:, :2] - p).T) < world_circles[:, 2] + radius + clearance):
            continue
        if all(math.hypot(*(p - q)) >= min_distance for q in pts):
            pts.append(p)
            out.append(p)
    if len(out) < n:
        raise RuntimeError(f"cannot place {n} barrels at {range_lo}..{range_hi} m in view")
    return np.array(out).reshape(-1, 2)


def bench_accuracy(range_m: float, scans: int = 1000, seed: int = 2, occluders: int = 3) -> dict:
    """RMS position error of a barrel at range_m in the field-test world with `occluders` more barrels in view."""
    from rsb_lead.localization import Localizer
    from rsb_sim.laser import scan

    pose, laser, world_circles, world_segments, radius = field_scene()
    rng = np.random.default_rng(seed + int(range_m * 10))
    fields = _scan_args(laser)
    loc = Localizer(pose)
    errors, reasons = [], {}
    for _ in range(scans):
        target = place_in_view(rng, pose, range_m, range_m, world_circles, world_segments, radius)[0]
        others = place_in_view(rng, pose, 1.0, range_m + 3.0, world_circles, world_segments, radius, fixed=[target],
                               n=occluders)
        xy = np.vstack([target, others])
        circles = np.vstack([np.column_stack([xy, np.full(len(xy), radius)]), world_circles])
        ranges = scan(pose, laser, circles, world_segments, rng)
        predictions = {k + 1: tuple(p) for k, p in enumerate(xy)}
        res = loc.process(ranges, *fields, predictions)
        if 1 in res.association.matches:
            d = res.detections[res.association.matches[1]]
            errors.append(math.hypot(d.x - target[0], d.y - target[1]))
        else:
            reason = res.association.not_visible[1]
            reasons[reason] = reasons.get(reason, 0) + 1
    e = np.asarray(errors)
    return {"range_m": range_m, "scans": scans, "detected": len(e), "detection_rate": len(e) / scans,
            "rms_m": float(np.sqrt(np.mean(e ** 2))) if len(e) else None,
            "max_m": float(e.max()) if len(e) else None, "not_detected": reasons}


def run(args) -> int:
    print("Barrel localization (rsb_lead.localization) on simulated LMS200 scans, 0.5 deg, one process\n")
    print("Speed: whole pipeline per scan (filter, segment, fit, associate), a straight road, barrels at random")
    print(f"{'barrels':>8}  {'ms/scan':>8}  {'goal':>7}  {'filter':>7}  {'segment':>8}  {'fit':>7}  {'assoc':>7}  "
          f"{'detected':>9}  {'matched':>8}")
    sizes = []
    for n in SIZES:
        row = bench_speed(n)
        s = row["stage_ms"]
        print(f"{n:>8}  {row['ms_per_scan']:8.3f}  {'<= ' + format(GOAL_MS[n], 'g'):>7}  {s['filter']:7.3f}  "
              f"{s['segment']:8.3f}  {s['fit']:7.3f}  {s['associate']:7.3f}  {row['detections_per_scan']:9.1f}  "
              f"{row['matched_per_scan']:8.1f}", flush=True)
        sizes.append(row)
    print("\nAccuracy: one barrel at a fixed range, 3 more barrels at random, field-test world (curb, median, "
          "worker, parked car)")
    print(f"{'range m':>8}  {'scans':>6}  {'detected':>9}  {'RMS mm':>7}  {'max mm':>7}  {'goal':>9}  not detected")
    by_range = []
    for range_m in RANGES:
        row = bench_accuracy(range_m)
        goal = f"<= {GOAL_RMS_M * 1e3:g}" if range_m <= GOAL_RMS_RANGE else "-"
        rms = f"{row['rms_m'] * 1e3:7.2f}" if row["rms_m"] is not None else f"{'-':>7}"
        mx = f"{row['max_m'] * 1e3:7.1f}" if row["max_m"] is not None else f"{'-':>7}"
        why = ", ".join(f"{k}: {v}" for k, v in sorted(row["not_detected"].items())) or "-"
        print(f"{range_m:8.0f}  {row['scans']:6d}  {row['detection_rate']:9.1%}  {rms}  {mx}  {goal:>9}  {why}",
              flush=True)
        by_range.append(row)
    if args.json:
        Path(args.json).write_text(json.dumps({"sizes": sizes, "rms_by_range": by_range}, indent=1))
        print(f"\nJSON written to {args.json}")
    return 0
