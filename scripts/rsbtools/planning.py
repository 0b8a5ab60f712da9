"""`rsb plan SCENARIO --json OUT`: the lead's global plan of a scenario, validated, as JSON."""
from __future__ import annotations

import json
import sys
from pathlib import Path


def main_plan(args) -> int:
    from rsb_common.scenario import ScenarioError, load_scenario
    from rsb_lead.coordination_space import Infeasible
    from rsb_lead.global_paths import NoPath
    from rsb_lead.planner import plan_document, plan_scenario

    try:
        from rsb_lead.planner import config_for
        scenario = load_scenario(args.scenario)
        if scenario.lead is not None:
            return _stationed(scenario, args)
        result = plan_scenario(scenario, config_for(scenario, mode=getattr(args, "mode", "prioritized")))
    except (ScenarioError, Infeasible, NoPath, ValueError, OSError) as exc:
        print(f"rsb plan: infeasible or invalid request: {exc}", file=sys.stderr)
        return 1
    v = result.validation
    if not v["ok"]:
        print("rsb plan: the plan fails validation: " + "; ".join(v["problems"]), file=sys.stderr)
        return 1
    doc = plan_document(result)
    print(f"plan of {scenario.name}: {len(doc['barrels'])} barrels, makespan {doc['makespan_s']:.1f} s "
          f"(lower bound {doc['lower_bound_s']:.1f} s), min separation {doc['min_separation_m']:.2f} m, "
          f"{doc['combinations_tried']} simulations ({doc['mode']}) in {doc['plan_time_s']:.2f} s")
    for b in doc["barrels"]:
        moves = sum(1 for s in b["segments"] if s[1] == "move")
        print(f"  barrel {b['id']}: to ({b['target'][0]:.2f}, {b['target'][1]:.2f}), path {b['path_length_m']:.2f} m, "
              f"turn {b['turn_in_place_rad']:+.2f} rad, {moves} moves in {len(b['segments'])} periods")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1))
        print(f"plan written to {args.json}")
    return 0


SERIAL_CONE_MACHINE_S = 10.0     # s per device: a serial cone machine (issue 13's yardstick)


def _stationed(scenario, args) -> int:
    """A scenario with a lead that drives the shoulder: the stationed plan (rsb_lead.station_plan), printed as a table
    of stations and, with --json, written with every step's plan."""
    from rsb_lead.planner import plan_document
    from rsb_lead.station_plan import plan_with_stations
    retrieve = bool(getattr(args, "retrieve", False))
    mode = "drive" if getattr(args, "drive", False) else "stop"
    p = plan_with_stations(scenario, retrieve=retrieve, mode=mode)     # its errors: main_plan's, in one line
    r = p.report
    if not r["ok"]:
        print("rsb plan: the stationed plan fails validation: " + "; ".join(r["problems"]), file=sys.stderr)
        return 1
    n = len(p.targets)
    what = "retrieval" if retrieve else "deployment"
    how = "stopping only where it must" if mode == "drive" else "standing at each"
    print(f"{what} of {scenario.name} from {r['stations']} stations ({how}): {n} barrels in {p.duration_s:.1f} s "
          f"({p.duration_s / n:.1f} s per device; a serial cone machine: {SERIAL_CONE_MACHINE_S:g} s), the lead "
          f"driving {p.lead_drive_s:.1f} s of it; min separation {r['min_separation_m']:.2f} m, at least "
          f"{r['min_beams_on_moving']} beams on every moving barrel")
    print("  station  laser x at its start (m)  drive before (s)  starts (s)  dwell (s)  barrels")
    for st in p.steps:
        laser_x = scenario.lead.laser_pose_at(st.vehicle_x)[0]
        drive = f"{st.drive_s:16.1f}" if mode == "stop" else f"{'-':>16}"
        print(f"  {st.station:7d}  {laser_x:24.1f}  {drive}  {st.start_s:10.1f}  "
              f"{st.result.plan.makespan:9.1f}  {', '.join(map(str, st.barrels))}")
    if args.json:
        doc = {"scenario": scenario.name, "retrieve": retrieve, "mode": mode, "duration_s": p.duration_s,
               "lead_drive_s": p.lead_drive_s, "stations": r["stations"], "min_separation_m": r["min_separation_m"],
               "min_beams_on_moving": r["min_beams_on_moving"],
               "steps": [{"station": st.station, "laser_pose": list(st.laser_pose), "vehicle_x": st.vehicle_x,
                          "drive_s": st.drive_s, "start_s": st.start_s, "barrels": list(st.barrels),
                          "plan": plan_document(st.result)} for st in p.steps]}
        Path(args.json).write_text(json.dumps(doc, indent=1))
        print(f"plan written to {args.json}")
    return 0
