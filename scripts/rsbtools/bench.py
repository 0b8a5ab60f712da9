"""`rsb bench sim`: simulator speed as a multiple of real time, ours beside ir-sim on the same scene, in one process.

Scene per size N: N barrels on a grid on the shoulder and lane of the default road, each driving
a slow arc (constant H-bridge inputs, changed every 0.05 s control period), the plant at 1 kHz,
one 361-beam LMS200 scan (0.5 deg) at the device's 37.5 Hz against every barrel, the curb and
the median barrier. Our figure is sim seconds per wall second of exactly what sim_node computes per step
(rsb_sim.dynamics + rsb_sim.laser), without DDS.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

SIZES = (5, 20, 100)
GOALS = {5: 200.0, 100: 20.0}      # goals: >= 200x real time for 5 barrels, >= 20x for 100


def scene_poses(n: int) -> np.ndarray:
    """N non-overlapping start poses: rows 1.5 m apart, 1.2 m spacing along the road."""
    per_row = 25
    k = np.arange(n)
    return np.column_stack([2.0 + 1.2 * (k % per_row), -4.5 + 1.5 * (k // per_row), np.zeros(n)])


def run_ours(n: int, sim_seconds: float, scan_rate: float | None = None) -> dict:
    """Our scene for sim_seconds; scan_rate None is the LMS200's 37.5 Hz (1000 scans every step, as ir-sim)."""
    from rsb_common.raycast import polyline_segments
    from rsb_sim.dynamics import BarrelPlant
    from rsb_sim.laser import SCAN_RATE_HZ, LaserParams, scan

    plant = BarrelPlant(scene_poses(n))
    laser = LaserParams(resolution_deg=0.5)
    segments = np.vstack([polyline_segments([[-2.0, y], [40.0, y]]) for y in (-5.5, 5.1)])   # curb, median barrier
    rng = np.random.default_rng(1)
    radius = np.full(n, 0.25)
    dt, control_steps = 0.001, 50
    scan_period = 1.0 / (scan_rate or SCAN_RATE_HZ[0.5])
    plant.command[:] = (4, 5)                                 # a slow left arc
    plant.advance(2, dt)                                      # compile / warm up outside the timing
    scan((0.0, -4.5, 0.0), laser, np.column_stack([plant.pose[:, :2], radius]), segments, rng)
    total = round(sim_seconds / dt)
    step, next_scan, scans = 0, 0.0, 0
    t0 = time.perf_counter()
    while step < total:
        if step % control_steps == 0:
            plant.command[:] = (4, 5) if (step // 5000) % 2 == 0 else (5, 4)
        next_ctl = (step // control_steps + 1) * control_steps
        next_scan_step = int(np.ceil(next_scan / dt - 1e-6))
        n_steps = max(1, min(next_ctl, next_scan_step, total) - step)
        plant.advance(n_steps, dt)
        step += n_steps
        if step >= next_scan_step:
            scan((0.0, -4.5, 0.0), laser, np.column_stack([plant.pose[:, :2], radius]), segments, rng)
            scans += 1
            next_scan += scan_period
    wall = time.perf_counter() - t0
    return {"n": n, "steps": total, "scans": scans, "wall_s": wall, "rtf": sim_seconds / wall}


def bench_sim(args) -> int:
    from . import bench_irsim

    rows = []
    have_peer = bench_irsim.irsim_available()
    print("Simulator speed, multiple of real time (1 kHz plant, 361-beam scan at 37.5 Hz), in one process\n")
    print(f"{'barrels':>8}  {'ours':>10}  {'ours, lidar 1 kHz':>18}  {'ir-sim':>10}  {'ours/ir-sim':>12}  {'goal':>8}")
    for n in SIZES:
        ours = run_ours(n, sim_seconds=20.0 if n <= 20 else 5.0)
        ours_1k = run_ours(n, sim_seconds=2.0 if n <= 20 else 0.5, scan_rate=1000.0)
        row = {"n": n, "rtf": ours["rtf"], "rtf_lidar_every_step": ours_1k["rtf"], "peer_rtf": None,
               "ratio": None, "ratio_lidar_every_step": None, "ours": ours}
        if have_peer:
            peer = bench_irsim.run_irsim(n, sim_seconds=0.5 if n <= 20 else 0.1)
            row.update(peer_rtf=peer["rtf"], ratio=ours["rtf"] / peer["rtf"],
                       ratio_lidar_every_step=ours_1k["rtf"] / peer["rtf"], peer=peer)
        goal = f">= {GOALS[n]:g}" if n in GOALS else "-"
        peer_txt = f"{row['peer_rtf']:10.3f}" if have_peer else f"{'n/a':>10}"
        ratio_txt = f"{row['ratio']:12.0f}" if have_peer else f"{'n/a':>12}"
        print(f"{n:>8}  {ours['rtf']:10.1f}  {ours_1k['rtf']:18.2f}  {peer_txt}  {ratio_txt}  {goal:>8}", flush=True)
        rows.append(row)
    if not have_peer:
        print("\nir-sim is not installed: no peer figures")
    elif any(r["peer"].get("lidar_every_step") for r in rows):
        print("\nnote: ir-sim updates its lidar every step (1 kHz); ours scans at the LMS200's 37.5 Hz. The column\n"
              "'ours, lidar 1 kHz' runs our scene with a scan every step too; ours/ir-sim compares the device-rate scene.")
    if args.json:
        Path(args.json).write_text(json.dumps({"sizes": rows}, indent=1))
        print(f"JSON written to {args.json}")
    return 0


def bench_localization(args) -> int:
    from . import bench_localization as bl
    return bl.run(args)


def bench_plan(args) -> int:
    from . import bench_plan as bp
    return bp.bench_plan(args)


def bench_fleet(args) -> int:
    from . import bench_fleet as bf
    return bf.bench_fleet(args)


BENCHES = {"sim": bench_sim, "localization": bench_localization, "plan": bench_plan, "fleet": bench_fleet}
