"""`rsb analyze BAG --json OUT --report DIR`: the field test's figures from a recorded run alone (thesis 6.3, Fig. 6-6 drawn on the road), and a one-page HTML report.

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
        from .bag import recorded_scenario
        recorded = recorded_scenario(bag)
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
    return {"figures": figs, "run": run, "plan": plan, "ids": ids, "times": times, "truth": truth,
            "scenario": scenario, "bag": Path(bag)}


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


MARGIN_M = 1.0           # around the work area in the field-test figure
ROAD_LABELS = ("laser field of view", "work area", "road edge line", "lane line", "curb", "laser")


def road_layer(ax, scenario) -> None:
    """The scenario's laser field of view, work area, road lines, curbs and laser beneath the paths (lowest first)."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Polygon

    from rsb_common.road import laser_fan, road_lines

    fan = laser_fan(scenario.laser.pose, scenario.laser.max_range)
    ax.add_patch(Polygon(fan, closed=True, fc=to_rgba("gold", 0.15), ec=to_rgba("goldenrod", 0.5), lw=0.8,
                         zorder=0, label="laser field of view"))
    ax.add_patch(Polygon(np.asarray(scenario.world.work_area, float), closed=True, fc=to_rgba("tab:green", 0.08),
                         ec=to_rgba("tab:green", 0.8), lw=1.2, zorder=0.5, label="work area"))
    styles = {"edge": dict(color="0.55", ls="-", lw=1.0, label="road edge line"),
              "lane": dict(color="0.55", ls=(0, (6, 4)), lw=1.0, label="lane line"),
              "curb": dict(color="0.15", ls="-", lw=2.5, label="curb")}
    drawn = set()
    for line in road_lines(scenario):
        style = dict(styles[line.kind])
        if line.kind in drawn:
            style.pop("label")
        drawn.add(line.kind)
        xy = np.asarray(line.points, float)
        ax.plot(xy[:, 0], xy[:, 1], zorder=1, **style)
    x, y, yaw = scenario.laser.pose
    ax.plot(x, y, marker=(3, 0, math.degrees(yaw) - 90.0), color="black", ms=10, ls="none", zorder=4, label="laser")


def view_limits(scenario, points: np.ndarray, margin: float = MARGIN_M) -> tuple:
    """((x0, x1), (y0, y1)): the work area and every drawn point, plus margin (m)."""
    xy = np.vstack([np.asarray(scenario.world.work_area, float), points.reshape(-1, 2)])
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    return (lo[0], hi[0]), (lo[1], hi[1])


def _path_key(ax) -> None:
    """Legend entries of the path styles (colour per barrel)."""
    ax.plot([], [], "--", color="0.3", lw=1, label="desired path")
    ax.plot([], [], "-", color="0.3", lw=1.5, label="actual path (ground truth)")
    ax.plot([], [], "o", color="0.3", ms=4, label="laser fix at a waypoint")
    ax.plot([], [], "x", color="0.3", ms=8, label="target")


def _figure_size(xlim, ylim, width: float = 12.0) -> tuple[float, float]:
    """(width, height) in inches for an equal-aspect plot of the limits with title, labels and legend rows below."""
    aspect = (ylim[1] - ylim[0]) / max(xlim[1] - xlim[0], 1e-9)
    return width, float(np.clip((width - 1.0) * aspect + 1.9, 4.0, 10.0))


def _draw_paths(ax, result: dict) -> np.ndarray:
    """The barrels' desired and actual paths, fixes and targets; returns every drawn point (m)."""
    plan, truth = result["plan"], result["truth"]
    drawn = [truth.reshape(-1, 2)]
    for k, i in enumerate(plan["ids"]):
        c = f"C{k % 10}"
        traj = plan["trajectory"][i]
        ax.plot(traj[:, 1], traj[:, 2], "--", color=c, lw=1, zorder=2)
        ax.plot(truth[:, k, 0], truth[:, k, 1], "-", color=c, lw=1.5, zorder=3, label=f"barrel {i}")
        fixes = result["run"]["fixes"].get(i, {})
        if fixes:
            f = np.array(list(fixes.values()))
            ax.plot(f[:, 1], f[:, 2], "o", color=c, ms=4, zorder=3)
        ax.plot(*plan["targets"][i], "x", color=c, ms=8, zorder=3)
        drawn += [traj[:, 1:3], np.asarray(plan["targets"][i], float).reshape(1, 2)]
    return np.vstack(drawn)


def field_test_axes(result: dict):
    """Fig. 6-6 as (fig, ax): the road beneath the desired and actual paths, fixes and targets."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenario = result.get("scenario")
    fig, ax = plt.subplots(layout="constrained")
    if scenario is not None:
        road_layer(ax, scenario)
    _path_key(ax)
    points = _draw_paths(ax, result)
    if scenario is not None:
        xlim, ylim = view_limits(scenario, points)
    else:
        lo, hi = points.min(axis=0) - MARGIN_M, points.max(axis=0) + MARGIN_M
        xlim, ylim = (lo[0], hi[0]), (lo[1], hi[1])
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    fig.set_size_inches(*_figure_size(xlim, ylim))
    ax.set_aspect("equal")
    ax.set_xlabel("x along the road (m)")
    ax.set_ylabel("y across the road (m)")
    ax.grid(True, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda n: labels[n] in ROAD_LABELS)      # the paths' entries first
    ax.legend([handles[n] for n in order], [labels[n] for n in order], fontsize=8, ncol=6, loc="upper center",
              bbox_to_anchor=(0.5, -0.14))
    f = result["figures"]
    ax.set_title(f"Desired and actual paths on the road, cf. thesis Fig. 6-6: max deviation "
                 f"{f['max_deviation_m'] * 100:.1f} cm (thesis 23), max final error "
                 f"{f['max_final_error_m'] * 100:.1f} cm (thesis 11)", fontsize=10)
    return fig, ax


def figure_6_6(result: dict, out: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, _ = field_test_axes(result)
    path = out / "field_test_paths.png"
    fig.savefig(path, dpi=120, bbox_inches="tight", pad_inches=0.1)
    plt.close(fig)
    return path


def _num(v) -> float:
    return math.nan if v is None else float(v)


def _cm(v) -> float:
    return _num(v) * 100


# (label, key, unit, scale, format, thesis key): the field test's figures, in the order they are shown
FIGURES = (("max deviation from the path", "max_deviation_m", "cm", _cm, ".1f", "max_deviation_m"),
           ("max final error", "max_final_error_m", "cm", _cm, ".1f", "max_final_error_m"),
           ("min separation", "min_separation_m", "m", _num, ".2f", None),
           ("collisions", "collisions", "", int, "d", None),
           ("work-area violations", "work_area_violations", "", int, "d", None),
           ("completion time", "completion_time_s", "s", _num, ".1f", None),
           ("lower bound", "lower_bound_s", "s", _num, ".1f", None))


def figure_rows(f: dict) -> list[tuple[str, str, str, str]]:
    """(name, value, unit, thesis baseline or '-') of each field-test figure, formatted."""
    rows = []
    for label, key, unit, scale, fmt, thesis in FIGURES:
        base = format(scale(f["thesis"][thesis]), ".0f") if thesis else "-"
        rows.append((label, format(scale(f[key]), fmt), unit, base))
    return rows


def format_figures(f: dict) -> str:
    rows = [f"{'figure':<34}{'ours':>10}{'thesis':>10}"]
    for name, value, unit, base in figure_rows(f):
        rows.append(f"{name + (f' ({unit})' if unit else ''):<34}{value:>10}{base:>10}")
    return "\n".join(rows)


def barrel_rows(f: dict) -> list[tuple[str, str, str]]:
    """(barrel id, max deviation from its path cm, final error cm) per barrel."""
    ids = sorted(set(f["deviation_m"]) | set(f["final_error_m"]))
    return [(str(i), format(_cm(f["deviation_m"].get(i)), ".1f"), format(_cm(f["final_error_m"].get(i)), ".1f"))
            for i in ids]


def run_name(bag: Path) -> str:
    """The run's folder name: the bag's, or its parent's for a bag named 'bag' (rsb demo's runs/demo-STAMP/bag)."""
    bag = Path(bag).resolve()
    return bag.parent.name if bag.name == "bag" else bag.name


def write_report(res: dict, out: Path) -> Path:
    """The figure (PNG) and a one-page HTML index of the run: figures table, per-barrel table, the images."""
    from .report import write_index

    out.mkdir(parents=True, exist_ok=True)
    png = figure_6_6(res, out)
    f = res["figures"]
    scenario = res.get("scenario")
    name = run_name(res["bag"])
    notes = [f"bag: {res['bag']}", f"scenario: {scenario.name if scenario else 'unknown (no --scenario)'}",
             f"deployment: {f['phase']}" + (f" ({f['reason']})" if f["reason"] else "")
             + f", planned makespan {f['makespan_s']:.1f} s"]
    tables = [("Field-test figures (thesis 6.3)", ("figure", "value", "unit", "thesis"), figure_rows(f)),
              ("Per barrel", ("barrel", "max deviation from the path (cm)", "final error (cm)"), barrel_rows(f))]
    figures = [(png.name, "Fig. 6-6: desired and actual paths on the road, the work area and the laser's view")]
    return write_index(out / "index.html", f"Field test report: {name}", notes, tables, figures)


def main_analyze(args) -> int:
    from .highway_run import main_analyze_highway, moving_lead_scenario
    try:
        highway = moving_lead_scenario(Path(args.bag), Path(args.scenario) if args.scenario else None)
    except (OSError, ValueError) as exc:
        print(f"rsb analyze: error: {exc}", file=sys.stderr)
        return 1
    if highway is not None:                  # a lead that drives the shoulder: one plan per station
        return main_analyze_highway(args, highway)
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
        index = write_report(res, out)
        (out / "analysis.json").write_text(json.dumps(doc, indent=1))
        print(f"figure: {out / 'field_test_paths.png'}")
        print(f"report: {index}")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1))
        print(f"JSON written to {args.json}")
    return 0
