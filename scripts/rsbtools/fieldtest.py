"""`rsb demo` (the chapter-6.3 field test through the full graph) and `rsb campaign --runs N` (the same test in process over N seeded shoulder placements)."""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import yaml

from . import paths

FIELD_TEST = paths.REPO / "scenarios" / "lane_closure_field_test.yaml"


def placed_scenario(base: Path, seed: int, out: Path) -> Path:
    """The base scenario with its barrels at seeded random shoulder poses, written to out (YAML)."""
    from rsb_common.scenario import load_scenario
    from rsb_lead.placement import random_shoulder
    sc = random_shoulder(load_scenario(base), seed)
    doc = sc.to_dict()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"# {base.name} with its barrels placed at random on the shoulder, seed {seed} (rsb demo)\n"
                   + yaml.safe_dump(doc, sort_keys=False))
    return out


def main_demo(args) -> int:
    from . import analysis, runner
    stamp = time.strftime("%Y%m%d-%H%M%S")
    folder = paths.RUNS / f"demo-{stamp}"
    base = Path(args.scenario)
    seed = args.seed
    try:
        if seed is None:
            from rsb_common.scenario import load_scenario
            seed = load_scenario(base).seed
        scenario = placed_scenario(base, seed, folder / "scenario.yaml") if not args.as_placed else base
    except (OSError, ValueError) as exc:
        print(f"rsb demo: error: {exc}", file=sys.stderr)
        return 1
    print(f"[rsb demo] the chapter-6.3 field test: {base.name}, barrels placed at random on the shoulder "
          f"(seed {seed}) -> {scenario}")
    bag = folder / "bag"
    run_args = argparse.Namespace(scenario=str(scenario), bag=str(bag), barrels=None, duration=args.duration,
                                  storage="mcap", rtf=1.0, domain_id=None, quiet=False, idle=False,
                                  live=getattr(args, "live", False), port=getattr(args, "port", 8765))
    code = runner.main_run(run_args)
    if (bag / "metadata.yaml").exists():
        try:
            res = analysis.analyze(bag, scenario)
            index = analysis.write_report(res, folder)
            print("\nfield test against the thesis (6.3):")
            print(analysis.format_figures(res["figures"]))
            print(f"figure: {folder / 'field_test_paths.png'}\nreport: {index}")
            (folder / "analysis.json").write_text(json.dumps({k: v for k, v in res["figures"].items()
                                                              if k not in ("deviation_m", "final_error_m", "thesis")},
                                                             indent=1))
        except ValueError as exc:
            print(f"rsb demo: no analysis: {exc}", file=sys.stderr)
        print(f"\ndemo bag: {bag}\n(inspect it with: scripts/rsb info {bag.relative_to(paths.REPO)}; "
              f"scripts/rsb analyze {bag.relative_to(paths.REPO)})")
    return code


def main_campaign(args) -> int:
    """N seeded random placements of the field test, in process (plant, laser, barrels' controllers, the lead's
    deployment: the nodes' code without DDS)."""
    import numpy as np
    from tqdm import tqdm

    from rsb_common.scenario import load_scenario
    from rsb_experiments.field_test import run_field_test
    from rsb_lead.deployment import DeployConfig
    from rsb_lead.placement import random_shoulder

    from .experiments import configured_controller, configured_plant
    if args.runs < 1:
        print(f"rsb campaign: error: --runs must be >= 1, got {args.runs}", file=sys.stderr)
        return 1
    base = load_scenario(args.scenario)
    if getattr(args, "drive", False) and (base.lead is None or base.moving_zone is not None):
        print(f"rsb campaign: error: --drive needs a scenario with a lead block and no goal.moving_zone: "
              f"{args.scenario} has {'no lead block' if base.lead is None else 'a moving zone'}", file=sys.stderr)
        return 1
    if base.moving_zone is not None:
        return _zone_campaign(base, args)
    if base.lead is not None:
        return _highway_campaign(base, args)
    rows = []
    seeds = range(args.first_seed, args.first_seed + args.runs)
    for seed in tqdm(seeds, desc="field tests", unit="run"):
        sc = random_shoulder(base, seed)
        plant, errors = configured_plant(seed=seed)
        r = run_field_test(sc, plant, errors, configured_controller(), max_time=args.max_time)
        rows.append({"seed": seed, "phase": r.phase, "reason": r.reason, "max_deviation_m": r.max_deviation_m,
                     "lead_deviation_m": r.lead_deviation_m,
                     "max_final_error_m": max(r.final_errors.values(), default=math.nan),
                     "min_separation_m": r.min_separation_m, "collisions": r.collisions,
                     "work_area_violations": r.work_area_violations, "completion_time_s": r.completion_time_s,
                     "lower_bound_s": r.lower_bound_s, "makespan_s": r.makespan_s})
    done = [r for r in rows if r["phase"] == "done"]
    ratios = [r["completion_time_s"] / r["lower_bound_s"] for r in done if r["lower_bound_s"]]
    summary = {"runs": len(rows), "completed": len(done), "collisions": sum(r["collisions"] for r in rows),
               "work_area_violations": sum(r["work_area_violations"] for r in rows),
               "min_separation_m": min(r["min_separation_m"] for r in rows),
               "max_deviation_m": max(r["max_deviation_m"] for r in rows),
               "max_lead_deviation_m": max(r["lead_deviation_m"] for r in rows),
               "max_final_error_m": max((r["max_final_error_m"] for r in done), default=math.nan),
               "completion_over_lower_bound_median": float(np.median(ratios)) if ratios else None,
               "completion_over_lower_bound_worst": max(ratios) if ratios else None}
    print(f"\n{summary['runs']} field tests ({base.name}, seeded shoulder placements {seeds[0]}..{seeds[-1]}):")
    print(f"  completed:              {summary['completed']} / {summary['runs']}")
    print(f"  collisions:             {summary['collisions']}")
    print(f"  work-area violations:   {summary['work_area_violations']}")
    print(f"  min separation:         {summary['min_separation_m']:.2f} m")
    print(f"  max deviation:          {summary['max_deviation_m'] * 100:.1f} cm (thesis 23)")
    print(f"  max lead deviation:     {summary['max_lead_deviation_m'] * 100:.1f} cm (fix to the planned position "
          f"at that time; the lead stops the team at {DeployConfig().deviation_limit * 100:.0f})")
    print(f"  max final error:        {summary['max_final_error_m'] * 100:.1f} cm (thesis 11)")
    if ratios:
        print(f"  completion / lower bound: median {summary['completion_over_lower_bound_median']:.2f}, "
              f"worst {summary['completion_over_lower_bound_worst']:.2f}")
    return _campaign_end(rows, summary, args)


def _highway_campaign(base, args) -> int:
    """A scenario with a lead that drives the shoulder: N seeds of its full-size closure deployed station by station
    in process (rsb_experiments.highway); the seed draws the plant's errors, the laser's noise and the drops."""
    from tqdm import tqdm

    from rsb_experiments.highway import SERIAL_CONE_MACHINE_S, run_highway

    from .experiments import configured_controller, configured_plant
    rows = []
    mode = "drive" if getattr(args, "drive", False) else "stop"
    seeds = range(args.first_seed, args.first_seed + args.runs)
    for seed in tqdm(seeds, desc="closures", unit="run"):
        plant, errors = configured_plant(seed=seed)
        r = run_highway(base, seed, plant, errors, controller=configured_controller(), mode=mode)
        rows.append({"seed": seed, "phase": r.phase, "reason": r.reason, "time_s": r.time_s,
                     "per_device_s": r.per_device_s, "stations": r.stations,
                     "max_final_error_m": max(r.final_errors.values()), "min_separation_m": r.min_separation_m,
                     "collisions": r.collisions, "work_area_violations": r.work_area_violations,
                     "max_lead_pose_error_m": r.max_lead_error_m})
    done = [r for r in rows if r["phase"] == "done"]
    summary = {"runs": len(rows), "completed": len(done), "collisions": sum(r["collisions"] for r in rows),
               "work_area_violations": sum(r["work_area_violations"] for r in rows),
               "min_separation_m": min(r["min_separation_m"] for r in rows),
               "max_final_error_m": max((r["max_final_error_m"] for r in done), default=math.nan),
               "time_s_max": max(r["time_s"] for r in rows), "per_device_s_max": max(r["per_device_s"] for r in rows),
               "max_lead_pose_error_m": max(r["max_lead_pose_error_m"] for r in rows)}
    n = len(base.barrels)
    how = "driving through, one step per device" if mode == "drive" else f"from {rows[0]['stations']} stations"
    print(f"\n{summary['runs']} closures ({base.name}, {n} devices {how}, seeds {seeds[0]}..{seeds[-1]}):")
    print(f"  completed:              {summary['completed']} / {summary['runs']}")
    print(f"  collisions:             {summary['collisions']}")
    print(f"  work-area violations:   {summary['work_area_violations']}")
    print(f"  min separation:         {summary['min_separation_m']:.2f} m")
    print(f"  max final error:        {summary['max_final_error_m'] * 100:.1f} cm (goal 10)")
    where = "at each step's start" if mode == "drive" else "where it localized itself"
    print(f"  the lead's own pose:    within {summary['max_lead_pose_error_m'] * 100:.1f} cm {where}")
    print(f"  deployment time:        at most {summary['time_s_max']:.1f} s, {summary['per_device_s_max']:.1f} s per "
          f"device (a serial cone machine: {SERIAL_CONE_MACHINE_S:g} s)")
    return _campaign_end(rows, summary, args)


def _zone_campaign(base, args) -> int:
    """A scenario with goal.moving_zone: N seeds of its closure advanced --shifts times in process
    (rsb_experiments.moving_zone), from the deployed closure; the figures from the plant's true positions."""
    from tqdm import tqdm

    from rsb_experiments.moving_zone import TOLERANCE_M, run_moving_zone

    from .experiments import configured_controller, configured_plant
    if args.shifts < 1:
        print(f"rsb campaign: error: --shifts must be >= 1, got {args.shifts}", file=sys.stderr)
        return 1
    rows = []
    seeds = range(args.first_seed, args.first_seed + args.runs)
    for seed in tqdm(seeds, desc="moving zones", unit="run"):
        plant, errors = configured_plant(seed=seed)
        r = run_moving_zone(base, seed, args.shifts, plant, errors, controller=configured_controller())
        cycles = [s.cycle_s for s in r.shifts if s.phase == "done"]
        rows.append({"seed": seed, "phase": r.phase, "reason": r.reason, "shifts_done": len(cycles),
                     "zone_s": r.zone_s, "moved": r.moved, "moved_per_min": r.per_minute,
                     "taper_out_s": r.taper_out_s, "taper_out_id": r.taper_out_id,
                     "min_buffer_m": r.min_buffer_m, "min_cover_m": r.min_cover_m,
                     "min_separation_m": r.min_separation_m, "collisions": r.contacts,
                     "work_area_violations": r.work_area_violations,
                     "max_final_error_m": max(r.final_errors.values()), "cycle_s_max": max(cycles, default=math.nan),
                     "sustainable_m_per_min": r.sustainable_m_per_min})
    done = [r for r in rows if r["phase"] == "done"]
    z = base.moving_zone
    summary = {"runs": len(rows), "completed": len(done), "collisions": sum(r["collisions"] for r in rows),
               "work_area_violations": sum(r["work_area_violations"] for r in rows),
               "shifts": args.shifts, "zone_speed_m_per_min": z.speed * 60.0, "zone_length_m": z.length,
               "moved_per_min": min(r["moved_per_min"] for r in rows),
               "taper_out_s_max": max(r["taper_out_s"] for r in rows),
               "min_buffer_m": min(r["min_buffer_m"] for r in rows), "min_cover_m": min(r["min_cover_m"] for r in rows),
               "min_separation_m": min(r["min_separation_m"] for r in rows),
               "max_final_error_m": max((r["max_final_error_m"] for r in done), default=math.nan),
               "cycle_s_max": max(r["cycle_s_max"] for r in rows),
               "sustainable_m_per_min": min(r["sustainable_m_per_min"] for r in rows)}
    from rsb_lead.deployment import DeployConfig
    period = DeployConfig().period
    print(f"\n{summary['runs']} moving zones ({base.name}, {len(base.barrels)} devices, the activity area "
          f"{z.length:g} m at {z.speed * 60:.2f} m/min, {args.shifts} shifts each, seeds {seeds[0]}..{seeds[-1]}):")
    print(f"  completed:              {summary['completed']} / {summary['runs']}")
    print(f"  devices moved:          {summary['moved_per_min']:.2f} per minute (each step across, each leapfrog)")
    print(f"  taper out of place:     at most {summary['taper_out_s_max']:.2f} s (a device over "
          f"{TOLERANCE_M * 100:.0f} cm from both its slots; goal: one command period, {period:g} s)")
    print(f"  buffer, cover:          at least {summary['min_buffer_m']:.1f} m and {summary['min_cover_m']:.1f} m "
          f"(taper's end to the activity area, the activity area to the tangent's front)")
    print(f"  min separation:         {summary['min_separation_m']:.2f} m; contacts {summary['collisions']}, "
          f"work-area exits {summary['work_area_violations']}")
    print(f"  max final error:        {summary['max_final_error_m'] * 100:.1f} cm (true, the last layout's slots)")
    print(f"  a shift's cycle:        at most {summary['cycle_s_max']:.0f} s: the lead keeps up with a zone of up to "
          f"{summary['sustainable_m_per_min']:.2f} m/min")
    return _campaign_end(rows, summary, args)


def _campaign_end(rows: list, summary: dict, args) -> int:
    """A campaign's last lines: each seed that did not finish and why, the JSON if asked; 0 if all done, no contact."""
    for r in rows:
        if r["phase"] != "done":
            print(f"  seed {r['seed']}: {r['phase']}: {r['reason']}")
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "runs": rows}, indent=1))
        print(f"JSON written to {args.json}")
    return 0 if summary["completed"] == summary["runs"] and not summary["collisions"] else 1
