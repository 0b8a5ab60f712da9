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
