"""`rsb analyze BAG --json OUT --report DIR`: the field test's figures from a recorded run alone (thesis 6.3, Fig. 6-6).

Reads the bag with rosbags: the true poses (/sim/ground_truth), the lead's plan (/lead/plan,
rsb_msgs/Plan stamped with its start time t0 in sim time), its state (/lead/state, rsb_msgs/LeadState)
and the commands it sent (their measured poses are the waypoint fixes drawn as symbols). The figures come from rsb_lead.field_metrics, the same code
as the in-process field test and the campaign.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np


def read_run(bag: Path) -> dict:
    from rsb_common import topics
    from rsb_lead.lead_interfaces import plan_summary, state_summary
    from rsb_msgs.msg import BarrelCommand

    from .bag import open_reader
    if not (Path(bag) / "metadata.yaml").exists():
        raise ValueError(f"{bag}: not a complete bag (no metadata.yaml)")
    out = {"times": [], "truth": [], "plan": None, "states": [], "fixes": {}}
    with open_reader(Path(bag)) as reader:
        wanted = {topics.GROUND_TRUTH, topics.LEAD_PLAN, topics.LEAD_STATE}
        conns = [c for c in reader.connections if c.topic in wanted or c.topic.startswith(topics.RADIO_PREFIX + "/barrel_")]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == topics.GROUND_TRUTH:
                out["times"].append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
                out["truth"].append([(p.position.x, p.position.y) for p in msg.poses])
            elif conn.topic == topics.LEAD_PLAN:
                out["plan"] = plan_summary(msg)
            elif conn.topic == topics.LEAD_STATE:
                out["states"].append(state_summary(msg))
            elif msg.mode == BarrelCommand.MODE_MOVE and not msg.relative:    # with a laser fix as the measured pose
                t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                out["fixes"].setdefault(msg.barrel_id, {})[msg.seq] = (t, msg.measured_pose.x, msg.measured_pose.y)
    return out


def analyze(bag: Path, scenario_path: Path | None = None) -> dict:
    from rsb_common.scenario import load_scenario
    from rsb_lead.field_metrics import THESIS, field_figures

    run = read_run(bag)
    if not run["truth"]:
        raise ValueError(f"{bag}: no /sim/ground_truth messages")
    if scenario_path is None:                          # the one the run recorded
        logs = Path(str(bag) + ".logs") / "run.json"
        recorded = json.loads(logs.read_text()).get("scenario") if logs.exists() else None
        scenario_path = Path(recorded) if recorded else None
    plan = run["plan"]
    if plan is None:
        raise ValueError(f"{bag}: the lead published no plan (/lead/plan): the deployment never got that far")
    ids = plan["ids"]
    truth = np.array(run["truth"])                                    # (T, N, 2), ascending ids
    times = np.array(run["times"])
    t0 = plan["t0"]
    paths = {i: plan["trajectory"][i][:, 1:3] for i in ids}
    targets = plan["targets"]
    final_state = _final_state(run["states"])
    done_t = final_state["time"] if final_state.get("phase") == "done" else None
    scenario = load_scenario(scenario_path) if scenario_path else None
    work_area = scenario.world.work_area if scenario else [(-1e9, -1e9), (1e9, -1e9), (1e9, 1e9), (-1e9, 1e9)]
    radius = scenario.robot.radius if scenario else 0.25
    figs = field_figures(times, {i: truth[:, k] for k, i in enumerate(ids)}, paths, targets,
                         (t0, t0 + plan["makespan_s"]), work_area, radius,
                         None if done_t is None else done_t - t0, plan["lower_bound_s"])
    figs.update({"phase": final_state.get("phase"), "reason": final_state.get("reason", ""), "t0_s": t0,
                 "makespan_s": plan["makespan_s"], "thesis": THESIS})
    return {"figures": figs, "run": run, "plan": plan, "ids": ids, "times": times, "truth": truth}


def _final_state(states: list) -> dict:
    """The last state, timed at the change into its phase (LeadState repeats at diagnostics_rate)."""
    if not states:
        return {"phase": "unknown", "reason": ""}
    last = dict(states[-1])
    for s in reversed(states):
        if s["phase"] != last["phase"]:
            break
        last["time"] = s["time"]
    return last


def figure_6_6(result: dict, out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plan, truth = result["plan"], result["truth"]
    fig, ax = plt.subplots(figsize=(9, 5))
    for k, i in enumerate(plan["ids"]):
        c = f"C{k % 10}"
        traj = plan["trajectory"][i]
        ax.plot(traj[:, 1], traj[:, 2], "--", color=c, lw=1)
        ax.plot(truth[:, k, 0], truth[:, k, 1], "-", color=c, lw=1.5, label=f"barrel {i}")
        fixes = result["run"]["fixes"].get(i, {})
        if fixes:
            f = np.array(list(fixes.values()))
            ax.plot(f[:, 1], f[:, 2], "o", color=c, ms=4)
        ax.plot(*plan["targets"][i], "x", color=c, ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x along the road (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    f = result["figures"]
    ax.set_title(f"Desired (dashed) and actual (solid) paths, fixes at waypoints (o), targets (x), cf. Fig. 6-6\n"
                 f"max deviation {f['max_deviation_m'] * 100:.1f} cm (thesis 23), max final error "
                 f"{f['max_final_error_m'] * 100:.1f} cm (thesis 11)")
    path = out / "field_test_paths.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def format_figures(f: dict) -> str:
    th = f["thesis"]
    rows = [f"{'figure':<34}{'ours':>10}{'thesis':>10}",
            f"{'max deviation from the path (cm)':<34}{f['max_deviation_m'] * 100:>10.1f}{th['max_deviation_m'] * 100:>10.0f}",
            f"{'max final error (cm)':<34}{f['max_final_error_m'] * 100:>10.1f}{th['max_final_error_m'] * 100:>10.0f}",
            f"{'min separation (m)':<34}{f['min_separation_m']:>10.2f}{'-':>10}",
            f"{'collisions':<34}{f['collisions']:>10d}{'-':>10}",
            f"{'work-area violations':<34}{f['work_area_violations']:>10d}{'-':>10}",
            f"{'completion time (s)':<34}{(f['completion_time_s'] or math.nan):>10.1f}{'-':>10}",
            f"{'lower bound (s)':<34}{f['lower_bound_s']:>10.1f}{'-':>10}"]
    return "\n".join(rows)


def main_analyze(args) -> int:
    try:
        res = analyze(Path(args.bag), Path(args.scenario) if args.scenario else None)
    except (OSError, ValueError, KeyError) as exc:
        print(f"rsb analyze: error: {exc}", file=sys.stderr)
        return 1
    f = res["figures"]
    print(f"deployment: {f['phase']}" + (f" ({f['reason']})" if f["reason"] else ""))
    print(format_figures(f))
    keys = ("max_deviation_m", "max_final_error_m", "min_separation_m", "work_area_violations", "collisions",
            "completion_time_s", "lower_bound_s", "deviation_m", "final_error_m", "phase", "reason", "makespan_s")
    doc = {k: f[k] for k in keys}
    doc["deviation_m"] = {str(k): v for k, v in doc["deviation_m"].items()}
    doc["final_error_m"] = {str(k): v for k, v in doc["final_error_m"].items()}
    if args.report:
        out = Path(args.report)
        out.mkdir(parents=True, exist_ok=True)
        png = figure_6_6(res, out)
        (out / "analysis.json").write_text(json.dumps(doc, indent=1))
        print(f"figure: {png}")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1))
        print(f"JSON written to {args.json}")
    return 0
