"""`rsb demo --highway`: a full-size closure through the node graph with a lead that drives the shoulder (issue 13), recorded and analyzed.

The figures come from the bag alone: the barrels' true poses (/sim/ground_truth) against the targets of
every station's plan (/lead/plan, one per station), each station's deviation from its plan, the minimum
separation, contacts and work-area exits (rsb_lead.field_metrics, as the field test counts them), the
deployment's time from the lead's first move to its done state (/lead/state), and the lead's own pose
as it localized itself at each station (/lead/localized_pose) against its true pose
(/sim/lead/ground_truth).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import paths

HIGHWAY_SCENARIO = paths.REPO / "scenarios" / "highway_45mph.yaml"
SERIAL_CONE_MACHINE_S = 10.0           # s per device: a serial cone machine (issue 13's yardstick)


def read_highway(bag: Path) -> dict:
    """The messages the figures need, as plain data (times in s of sim time)."""
    from rsb_common import topics
    from rsb_common.ros_adapter import pose_to_planar
    from rsb_lead.lead_interfaces import from_time, plan_summary, state_summary

    from .bag import open_reader
    if not (Path(bag) / "metadata.yaml").exists():
        raise ValueError(f"{bag}: not a complete bag (no metadata.yaml)")
    out = {"times": [], "truth": [], "plans": [], "states": [], "lead": [], "localized": []}

    def planar(stamp, pose):
        return (from_time(stamp), *pose_to_planar(pose))

    wanted = {topics.GROUND_TRUTH, topics.LEAD_PLAN, topics.LEAD_STATE, topics.SIM_LEAD_TRUTH, topics.LEAD_LOCALIZED}
    with open_reader(Path(bag)) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == topics.GROUND_TRUTH:
                out["times"].append(from_time(msg.header.stamp))
                out["truth"].append([(p.position.x, p.position.y) for p in msg.poses])
            elif conn.topic == topics.LEAD_PLAN:
                out["plans"].append(plan_summary(msg))
            elif conn.topic == topics.LEAD_STATE:
                out["states"].append(state_summary(msg))
            elif conn.topic == topics.SIM_LEAD_TRUTH:
                out["lead"].append(planar(msg.header.stamp, msg.pose.pose))
            else:
                out["localized"].append(planar(msg.header.stamp, msg.pose.pose))
    return out


def highway_figures(bag: Path, scenario) -> dict:
    """The demo's figures from the bag (module docstring); ValueError if the bag lacks what they need. A run that
    also retrieved the closure (`rsb lead retrieve` after the deployment) gets its figures under "retrieval": the
    time from its start to its done state, its stations, and every device's true final error to its drop spot;
    the separation, contacts and exits are then the whole run's. With goal.moving_zone the run after the deployment
    is its moving zone instead (`rsb lead advance`), under "moving_zone": its time, every device's true final error to
    the nearest slot of the zone's lattice, and how long each device rode on the lead (NaN ground truth)."""
    from rsb_lead.field_metrics import field_figures, plan_deviation

    run = read_highway(bag)
    if not run["truth"]:
        raise ValueError(f"{bag}: no /sim/ground_truth messages")
    if not run["plans"]:
        raise ValueError(f"{bag}: the lead published no plan (/lead/plan): no station got that far")
    ids = scenario.barrel_ids()
    times, truth = np.array(run["times"]), np.array(run["truth"])          # (T,), (T, N, 2) ascending ids
    states = run["states"]
    final = states[-1] if states else {"phase": "unknown", "reason": "no /lead/state"}
    started = next((s["time"] for s in states if s["phase"] != "idle"), math.nan)
    done = next((s["time"] for s in states if s["phase"] == "done"), math.nan)
    deployed = [p for p in run["plans"] if not p["t0"] > done]             # all of them if it never got done
    upto = times <= done if not math.isnan(done) else np.ones(len(times), bool)
    xy = {i: truth[upto, k] for k, i in enumerate(ids)}
    targets, deviation = {}, {}
    for p in deployed:              # each station's barrels against that station's plan, while it executes
        targets.update(p["targets"])
        mine = plan_deviation(times[upto], {i: xy[i] for i in p["ids"]},
                              {i: p["trajectory"][i][:, 1:3] for i in p["ids"]}, (p["t0"], p["t0"] + p["makespan_s"]))
        for i, d in mine.items():
            deviation[i] = max(deviation.get(i, 0.0), d)
    figs = field_figures(times[upto], xy, {}, targets, (math.inf, math.inf), scenario.world.work_area,
                         scenario.robot.radius)
    lead = np.array(run["lead"]).reshape(-1, 4)
    lead_errors = []
    for t, x, y, _ in run["localized"]:          # the truth interpolated to that instant (the lead may be driving)
        if len(lead):
            lead_errors.append(math.hypot(x - np.interp(t, lead[:, 0], lead[:, 1]),
                                          y - np.interp(t, lead[:, 0], lead[:, 2])))
    n = len(ids)
    placed = [figs["final_error_m"][i] for i in ids if i in figs["final_error_m"]]
    phase = final["phase"] if len(deployed) == len(run["plans"]) else "done"
    out = {"phase": phase, "reason": final.get("reason", "") if phase != "done" else "", "devices": n,
           "stations": len(deployed), "deployment_s": done - started, "per_device_s": (done - started) / n,
           "serial_cone_machine_s": SERIAL_CONE_MACHINE_S * n, "placed": len(placed),
           "max_final_error_m": max(placed, default=math.nan), "final_error_m": figs["final_error_m"],
           "max_deviation_m": max(deviation.values(), default=math.nan),
           "min_separation_m": figs["min_separation_m"], "collisions": figs["collisions"],
           "work_area_violations": figs["work_area_violations"],
           "lead_pose_error_m": lead_errors, "max_lead_pose_error_m": max(lead_errors, default=math.nan)}
    back = [p for p in run["plans"] if p["t0"] > done]
    if back and scenario.moving_zone is not None:
        out["moving_zone"] = _zone_figures(scenario, states, done, times, truth, targets)
        whole = field_figures(times, {i: truth[:, k] for k, i in enumerate(ids)}, {}, {}, (math.inf, math.inf),
                              scenario.world.work_area, scenario.robot.radius)
        out.update(min_separation_m=whole["min_separation_m"], collisions=whole["collisions"],
                   work_area_violations=whole["work_area_violations"])
    elif back:
        began = next((s["time"] for s in states if s["time"] > done and s["phase"] not in ("done", "idle")), done)
        ended = next((s["time"] for s in states if s["time"] > began and s["phase"] == "done"), math.nan)
        drops = {b.id: tuple(b.pose[:2]) for b in scenario.barrels}
        whole = field_figures(times, {i: truth[:, k] for k, i in enumerate(ids)}, {}, drops, (math.inf, math.inf),
                              scenario.world.work_area, scenario.robot.radius)
        out["retrieval"] = {"phase": final["phase"], "reason": final.get("reason", ""), "stations": len(back),
                            "time_s": ended - began, "final_error_m": whole["final_error_m"],
                            "max_final_error_m": whole["max_final_error_m"]}
        out.update(min_separation_m=whole["min_separation_m"], collisions=whole["collisions"],
                   work_area_violations=whole["work_area_violations"])
    return out


def _zone_figures(scenario, states, done: float, times, truth, targets: dict) -> dict:
    """The moving zone's part of a run (highway_figures)."""
    from rsb_lead.moving_zone import plan_moving_zone

    lat = plan_moving_zone(scenario, targets).lattice
    began = next((s["time"] for s in states if s["time"] > done and s["phase"] not in ("done", "idle")), done)
    ended = next((s["time"] for s in states if s["time"] > began and s["phase"] in ("done", "failed", "stopped")),
                 math.nan)
    final = states[-1] if states else {"phase": "unknown"}
    last = truth[-1]                                                     # (N, 2)
    cols = np.round((last[:, 0] - lat.start_x) / lat.spacing)
    slot_x = lat.start_x + cols * lat.spacing
    dy = np.min(np.abs(last[:, 1, None] - np.asarray(lat.ys)[None, :]), axis=1)
    err = np.hypot(last[:, 0] - slot_x, dy)
    dt = np.diff(times, append=times[-1])
    aboard = np.isnan(truth[:, :, 0])
    ids = scenario.barrel_ids()
    return {"phase": final["phase"], "reason": final.get("reason", ""), "time_s": ended - began,
            "final_error_m": {i: float(err[k]) for k, i in enumerate(ids)}, "max_final_error_m": float(np.nanmax(err)),
            "aboard_s": {i: float(dt[aboard[:, k]].sum()) for k, i in enumerate(ids) if aboard[:, k].any()},
            "on_road_at_end": int((~aboard[-1]).sum())}


def format_highway(f: dict) -> str:
    rows = [("deployment", f"{f['phase']}" + (f" ({f['reason']})" if f["reason"] else "")),
            ("devices placed", f"{f['placed']} of {f['devices']}, from {f['stations']} stations"),
            ("deployment time", f"{f['deployment_s']:.1f} s ({f['per_device_s']:.1f} s per device)"),
            ("serial cone machine, 10 s each", f"{f['serial_cone_machine_s']:.0f} s"),
            ("max final error (true)", f"{f['max_final_error_m'] * 100:.1f} cm (goal 10)"),
            ("max deviation from the plan", f"{f['max_deviation_m'] * 100:.1f} cm"),
            ("min separation", f"{f['min_separation_m']:.2f} m"),
            ("contacts / work-area exits", f"{f['collisions']} / {f['work_area_violations']}"),
            ("the lead's own pose error", f"at most {f['max_lead_pose_error_m'] * 100:.1f} cm over "
                                          f"{len(f['lead_pose_error_m'])} stations")]
    z = f.get("moving_zone")
    if z:
        rows[6:6] = [("moving zone", f"{z['phase']}" + (f" ({z['reason']})" if z["reason"] else "")
                      + f", {z['time_s']:.1f} s; devices aboard the lead: "
                      + (", ".join(f"{i} for {s:.0f} s" for i, s in z["aboard_s"].items()) or "none")),
                     ("max final error to the zone's slots", f"{z['max_final_error_m'] * 100:.1f} cm (true)")]
        rows[8] = ("min separation (whole run)", rows[8][1])
        rows[9] = ("contacts / work-area exits (whole run)", rows[9][1])
    r = f.get("retrieval")
    if r:
        rows[6:6] = [("retrieval", f"{r['phase']}" + (f" ({r['reason']})" if r["reason"] else "")
                      + f", {r['time_s']:.1f} s from {r['stations']} stations"),
                     ("max final error to the drop spots", f"{r['max_final_error_m'] * 100:.1f} cm (true)")]
        rows[8] = ("min separation (whole run)", rows[8][1])
        rows[9] = ("contacts / work-area exits (whole run)", rows[9][1])
    return "\n".join(f"  {name:<40}{value}" for name, value in rows)


def moving_lead_scenario(bag: Path, scenario_path: Path | None):
    """The run's scenario (given, or the one the bag recorded) if it has a lead block, else None."""
    from rsb_common.scenario import load_scenario

    if scenario_path is None:
        from .bag import recorded_scenario
        recorded = recorded_scenario(bag)
        scenario_path = Path(recorded) if recorded else None
    if scenario_path is None or not scenario_path.exists():
        return None
    sc = load_scenario(scenario_path)
    return sc if sc.lead is not None else None


def main_analyze_highway(args, scenario) -> int:
    """`rsb analyze` of a run with a lead that drives the shoulder: the table of format_highway, --json its figures."""
    try:
        figs = highway_figures(Path(args.bag), scenario)
    except (OSError, ValueError, KeyError) as exc:
        print(f"rsb analyze: error: {exc}", file=sys.stderr)
        return 1
    print(f"{scenario.name}: a lead that drives the shoulder")
    print(format_highway(figs))
    if args.json:
        Path(args.json).write_text(json.dumps(_jsonable(figs), indent=1))
        print(f"JSON written to {args.json}")
    if getattr(args, "report", None):
        print("rsb analyze: --report draws the fixed-laser field test only; not written for this run", file=sys.stderr)
    return 0


def _jsonable(figs: dict) -> dict:
    out = dict(figs)
    out["final_error_m"] = {str(k): v for k, v in figs["final_error_m"].items()}
    if "retrieval" in figs:
        out["retrieval"] = dict(figs["retrieval"], final_error_m={str(k): v for k, v in
                                                                  figs["retrieval"]["final_error_m"].items()})
    return out


def main_demo_highway(args) -> int:
    """The 45 mph closure (20 devices) through the graph, the barrels' controllers in one barrel_fleet process."""
    from rsb_common.scenario import load_scenario

    from . import runner
    scenario_path = Path(args.scenario) if args.scenario != str(paths.FIELD_TEST_SCENARIO) else HIGHWAY_SCENARIO
    try:
        scenario = load_scenario(scenario_path)
    except ValueError as exc:
        print(f"rsb demo --highway: error: {exc}", file=sys.stderr)
        return 1
    if scenario.lead is None:
        print(f"rsb demo --highway: error: {scenario_path}: no lead block (a lead that drives the shoulder)",
              file=sys.stderr)
        return 1
    folder = paths.RUNS / f"demo-highway-{time.strftime('%Y%m%d-%H%M%S')}"
    bag = folder / "bag"
    print(f"[rsb demo] a full-size closure with a lead that drives the shoulder: {scenario_path.name}, "
          f"{len(scenario.barrels)} devices")
    run_args = argparse.Namespace(scenario=str(scenario_path), bag=str(bag), barrels=None, duration=args.duration,
                                  storage="mcap", rtf=1.0, domain_id=None, quiet=False, idle=False, fleet=True,
                                  live=getattr(args, "live", False), port=getattr(args, "port", 8765),
                                  drive=getattr(args, "drive", False))
    code = runner.main_run(run_args)
    if (bag / "metadata.yaml").exists():
        try:
            figs = highway_figures(bag, scenario)
        except ValueError as exc:
            print(f"rsb demo --highway: no analysis: {exc}", file=sys.stderr)
            return code or 1
        print("\nthe closure, from the bag:")
        print(format_highway(figs))
        (folder / "analysis.json").write_text(json.dumps(_jsonable(figs), indent=1))
        print(f"\ndemo bag: {bag}")
    return code
