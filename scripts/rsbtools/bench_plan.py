"""`rsb bench plan`: the coordination planner from 5 to 100 barrels, against the exhaustive search, serial deployment and the straight-line lower bound, in one process.

Scenes (rsb_experiments.scenes): lane closures (the merging taper and its tangent, devices 1.0 m apart,
staged on the shoulder in two rows) and seeded random scenes, every barrel within the range at which
the laser (0.25 deg, across the road in the middle) keeps enough beams on it. Per scene and mode: the
plan time (targets, paths and velocities; validation excluded), the makespan over the straight-line
lower bound, and the independent validator's verdict. Baselines: serial deployment (one barrel moves at
a time, each in its fewest periods; a cone machine's 10 s per device beside it) and straight lines at
full speed, all at once (the lower bound, with its collisions and hidden-while-moving intervals).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

SIZES = (5, 10, 20, 50, 100)
RANDOM_SEEDS = (1, 2)
EXHAUSTIVE_BUDGET_S = 60.0            # the exhaustive search stops here (and up to N = 10 only: 2^k)
EXHAUSTIVE_MAX_N = 10
CONE_MACHINE_S = 10.0                 # s per device: a serial cone machine (UK ACLM)
PACKED_SPACING = 0.9     # m: device spacing of a closure that does not fit one laser's view at 1.0 m
GOALS = "5: plan <= 0.05 s, makespan <= exhaustive; 20: <= 0.5 s; 100: <= 5 s; makespan <= 1.6 x LB (N <= 20), " \
        "<= 2.0 x (N = 100); 100: >= 5 x faster than serial"


def scenes(sizes=SIZES, seeds=RANDOM_SEEDS):
    """(label, n, scenario or the reason there is none) for every benchmark scene."""
    from rsb_experiments.scenes import closure_scene, random_scene, scenario_of
    for n in sizes:
        try:
            yield f"closure-{n}", n, scenario_of(closure_scene(n))
        except ValueError as exc:
            # packed as tightly as the planner's separation allows (0.8 m + its 0.1 m margin), if that fits the view
            try:
                yield f"closure-{n}-{PACKED_SPACING}m", n, scenario_of(closure_scene(n, spacing=PACKED_SPACING))
            except ValueError:
                yield f"closure-{n}", n, str(exc)
        for seed in seeds:
            yield f"random-{n}-s{seed}", n, scenario_of(random_scene(n, seed))


def straight_lines(scenario, targets: dict, dt: float = 0.1) -> dict:
    """Every barrel straight to its target at full speed, all at once: the lower bound (s), the pairs that collide
    and the intervals in which a moving barrel has fewer than min_beams beams on it (exact ray casting)."""
    from rsb_common.raycast import beam_angles, cast, circle_hits
    from rsb_lead.coordination_space import PlannerConfig
    ids = sorted(targets)
    poses = {b.id: b.pose for b in scenario.barrels}
    start = np.array([poses[i][:2] for i in ids])
    goal = np.array([targets[i] for i in ids])
    dist = np.linalg.norm(goal - start, axis=1)
    v = scenario.robot.max_speed
    bound = float(dist.max() / v) if len(ids) else 0.0
    t = np.arange(0.0, bound + dt, dt)
    frac = np.clip(t[:, None] * v / np.maximum(dist[None], 1e-9), 0.0, 1.0)          # (T, N)
    xy = start[None] + (goal - start)[None] * frac[..., None]                            # (T, N, 2)
    moving = frac < 1.0
    d = np.linalg.norm(xy[:, :, None] - xy[:, None, :], axis=-1)
    iu = np.triu_indices(len(ids), 1)
    collide = int((d[:, iu[0], iu[1]] < scenario.robot.safety_distance).any(axis=0).sum())
    lx, ly, lyaw = scenario.laser.pose
    angles = beam_angles(lyaw, math.radians(scenario.laser.resolution_deg))
    need = PlannerConfig.min_beams
    hidden = np.zeros((len(t), len(ids)), bool)
    for k in range(len(t)):
        circles = np.column_stack([xy[k], np.full(len(ids), scenario.robot.radius)])
        hit = circle_hits(lx, ly, angles, cast(lx, ly, angles, circles, np.zeros((0, 4))), circles)
        counts = np.bincount(hit[hit >= 0], minlength=len(ids))
        hidden[k] = moving[k] & (counts < need)
    starts_of = hidden & ~np.vstack([np.zeros((1, len(ids)), bool), hidden[:-1]])
    return {"lower_bound_s": bound, "colliding_pairs": collide, "hidden_intervals": int(starts_of.sum())}


def serial_makespan(plan) -> float:
    """One barrel moves at a time, each over its path in its fewest whole periods (turn in place included)."""
    from rsb_lead.coordination_space import executable_bound
    return float(sum(executable_bound({i: b.path}, plan.config) for i, b in plan.barrels.items()))


def run_mode(scenario, mode: str, budget: float) -> dict:
    from rsb_lead.coordination_space import Infeasible
    from rsb_lead.global_paths import NoPath
    from rsb_lead.planner import config_for, plan_scenario
    cfg = config_for(scenario, mode=mode, search_budget=budget)
    t0 = time.perf_counter()
    try:
        res = plan_scenario(scenario, cfg)
    except (Infeasible, NoPath, ValueError) as exc:
        return {"mode": mode, "ok": False, "plan_time_s": time.perf_counter() - t0, "refusal": str(exc)}
    v = res.validation
    return {"mode": mode, "ok": True, "plan_time_s": res.plan_time_s, "makespan_s": res.plan.makespan,
            "path_bound_s": res.plan.lower_bound(), "valid": v["ok"], "problems": v["problems"],
            "min_separation_m": v["min_separation_m"], "simulations": res.plan.combinations_tried,
            "serial_s": serial_makespan(res.plan), "targets": res.targets, "_plan": res.plan}


def bench_plan(args) -> int:
    sizes = tuple(int(x) for x in getattr(args, "sizes", None) or SIZES)
    rows = []
    print("rsb bench plan: scenes 1.0 m device spacing (closures) or random; laser 0.25 deg across the road / at the "
          "middle, every barrel within the range where it keeps 5 beams; one fixed laser: the 100-device closure "
          "(99 m long) is beyond it and needs a moving lead")
    print(f"goals: {GOALS}")
    header = (f"{'scene':16} {'N':>3} {'mode':11} {'plan s':>8} {'makespan':>8} {'/LB':>5} {'valid':>5} "
              f"{'serial':>7} {'cone':>6} {'LB s':>6} {'coll':>4} {'hid':>4}")
    print(header)
    for label, n, scenario in scenes(sizes):
        if isinstance(scenario, str):
            print(f"{label:16} {n:>3} {'-':11} no scene: {scenario}")
            rows.append({"scene": label, "n": n, "no_scene": scenario})
            continue
        modes = ["prioritized"] + (["exhaustive"] if n <= EXHAUSTIVE_MAX_N else [])
        for mode in modes:
            r = run_mode(scenario, mode, EXHAUSTIVE_BUDGET_S if mode == "exhaustive" else 60.0)
            r.update(scene=label, n=n)
            if r["ok"]:
                base = straight_lines(scenario, r.pop("targets"))
                r.update(base, ratio=r["makespan_s"] / base["lower_bound_s"] if base["lower_bound_s"] else math.nan,
                         cone_s=CONE_MACHINE_S * n)
                r.pop("_plan")
                print(f"{label:16} {n:>3} {mode:11} {r['plan_time_s']:8.3f} {r['makespan_s']:8.1f} {r['ratio']:5.2f} "
                      f"{'yes' if r['valid'] else 'NO':>5} {r['serial_s']:7.0f} {r['cone_s']:6.0f} "
                      f"{base['lower_bound_s']:6.1f} {base['colliding_pairs']:4d} {base['hidden_intervals']:4d}")
                if not r["valid"]:
                    print(f"    validator: {'; '.join(r['problems'])}")
            else:
                print(f"{label:16} {n:>3} {mode:11} {r['plan_time_s']:8.3f} refused: {r['refusal'][:300]}")
            rows.append(r)
    ok = [r for r in rows if r.get("ok") and r["mode"] == "prioritized"]
    fit = None
    if len({r["n"] for r in ok}) >= 2:
        ns = np.array([r["n"] for r in ok], float)
        ts = np.array([r["plan_time_s"] for r in ok], float)
        fit = float(np.polyfit(np.log(ns), np.log(ts), 1)[0])
        print(f"prioritized plan time ~ N^{fit:.2f} (least squares over {len(ok)} plans)")
    doc = {"date": time.strftime("%Y-%m-%d"), "goals": GOALS, "rows": rows, "time_exponent": fit}
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1, default=float))
        print(f"figures written to {args.json}")
    out = Path(args.json).with_suffix(".png") if args.json else None
    if out is not None and ok:
        _plot(ok, out)
        print(f"plot written to {out}")
    return 0


def _plot(rows, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for kind, marker in (("closure", "o"), ("random", "s")):
        sel = [r for r in rows if r["scene"].startswith(kind)]
        a.plot([r["n"] for r in sel], [r["makespan_s"] for r in sel], marker, label=f"{kind}: makespan")
        a.plot([r["n"] for r in sel], [r["serial_s"] for r in sel], marker, mfc="none", label=f"{kind}: serial")
        b.loglog([r["n"] for r in sel], [r["plan_time_s"] for r in sel], marker, label=kind)
    a.set_xlabel("barrels N")
    a.set_ylabel("time (s)")
    a.set_yscale("log")
    a.legend(fontsize=8)
    a.set_title("makespan (prioritized) and serial deployment")
    b.set_xlabel("barrels N")
    b.set_ylabel("plan time (s)")
    b.legend(fontsize=8)
    b.set_title("plan time")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)

