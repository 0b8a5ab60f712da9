"""Argument parsing and dispatch of scripts/rsb; every command but `setup` runs inside .venv/."""
from __future__ import annotations

import argparse
import os
import sys
import time

from . import paths

EXPERIMENT_NAMES = ("rootlocus", "odometry", "response", "repeat")   # keys of experiments.EXPERIMENTS (a test keeps them equal)
BENCH_NAMES = ("sim", "localization", "plan", "fleet")          # keys of bench.BENCHES


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rsb", description="Robotic safety barrels on ROS 2 Jazzy: "
                                 "set up, run the node graph, record, play back and test.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("setup", help="create .venv/, install pinned wheels, build rsb_msgs (idempotent)")

    rl = sub.add_parser("reliability", help="run the fault suite (pytest -m faults) and print its table: fault, "
                                            "expected reaction, reaction time, distance moved, contacts, verdict")
    rl.add_argument("pytest_args", nargs="*", help="more pytest arguments (e.g. -k lead)")
    sub.add_parser("test", help="run the whole pytest suite (sets up first when needed); "
                   "further arguments go to pytest")

    d = sub.add_parser("demo", help="the main job: the chapter-6.3 field test through the full graph, recorded "
                                    "and analyzed")
    d.add_argument("--scenario", default=str(paths.FIELD_TEST_SCENARIO))
    d.add_argument("--seed", type=int, default=None, help="seed of the shoulder placement (default: the scenario's)")
    d.add_argument("--as-placed", action="store_true", help="keep the scenario's own barrel poses")
    d.add_argument("--highway", action="store_true",
                   help="instead, the full-size 45 mph closure (20 devices) with a lead that drives the shoulder "
                        "(scenarios/highway_45mph.yaml, or --scenario with a lead block)")
    d.add_argument("--drive", action="store_true", help="--highway: the lead drives through, stopping only where "
                   "it must, instead of standing at each station")
    d.add_argument("--duration", type=float, default=None, help="sim seconds at most (default: the scenario's)")
    d.add_argument("--live", action="store_true",
                   help="serve it on a Foxglove WebSocket at ws://127.0.0.1:PORT while it runs (docs/live-view.md)")
    d.add_argument("--port", type=int, default=8765, help="--live: the WebSocket port (default 8765; 0: any free one)")

    cp = sub.add_parser("campaign", help="the field test in process over N seeded shoulder placements (a scenario "
                        "with a lead block: its full-size closure over N seeds, station by station)")
    cp.add_argument("--runs", type=int, default=50)
    cp.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed + runs - 1 (default 1)")
    cp.add_argument("--scenario", default=str(paths.FIELD_TEST_SCENARIO))
    cp.add_argument("--max-time", type=float, default=150.0, help="sim seconds per run at most (default 150)")
    cp.add_argument("--shifts", type=int, default=2, help="a scenario with goal.moving_zone: shifts per run, each a "
                    "column further (default 2)")
    cp.add_argument("--drive", action="store_true", help="a scenario with a lead block: the lead drives through, "
                    "stopping only where it must (one step per barrel, each begun as the laser enters its interval)")
    cp.add_argument("--json", default=None)

    r = sub.add_parser("run", help="start sim, lead, N barrels and the recorder; stop them all at the end")
    r.add_argument("scenario", help="scenario YAML file")
    r.add_argument("--bag", required=True, help="bag directory to create (must not exist)")
    r.add_argument("--barrels", type=int, default=None, help="use the first N barrels (default: all)")
    r.add_argument("--duration", type=float, default=None, help="sim seconds at most (default: the scenario's; without one the run ends 3 s after "
                        "the deployment does, within a cap from the plan's makespan: see rsbtools/runend.py)")
    r.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    r.add_argument("--rtf", type=float, default=1.0, help="real-time factor of the simulation (default 1)")
    r.add_argument("--fleet", action="store_true",
                   help="run every barrel controller in one barrel_fleet process (for many barrels on few cores)")
    r.add_argument("--drive", action="store_true", help="a scenario with a lead block: the lead drives through, "
                   "stopping only where it must, instead of standing at each station (docs/moving-lead.md)")
    r.add_argument("--planner", choices=("prioritized", "exhaustive"), default="prioritized",
                   help="the lead's velocity planner (default prioritized; exhaustive: the thesis's search)")
    r.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free one)")
    r.add_argument("--quiet", action="store_true", help="do not stream node logs (they stay in the log folder)")
    r.add_argument("--idle", action="store_true",
                   help="the lead does not deploy (plumbing runs); without it the run ends when the deployment "
                        "does and exits 0 only if it completed")
    r.add_argument("--keep-going", action="store_true",
                   help="once sim time runs, a node that dies (or is killed) is recorded (log, run.json) and the "
                        "simulator and the other nodes run on, so the barrels' own watchdog acts; exits 1 at the end")
    r.add_argument("--hosts", default=None, metavar="FILE",
                   help="JSON: node name -> {netns, dds_profile}: run each named node in that network namespace with "
                        "that Fast DDS profile (the multi-host test bed, rsbtools/netbed.py); the lead then sends "
                        "straight to the barrels and the simulator is no radio")
    r.add_argument("--stay", action="store_true",
                   help="run on to --duration after the deployment ends (for operator commands: rsb lead ...); "
                        "without a duration, until Ctrl-C")
    r.add_argument("--live", action="store_true",
                   help="serve it on a Foxglove WebSocket at ws://127.0.0.1:PORT while it runs (docs/live-view.md)")
    r.add_argument("--port", type=int, default=8765, help="--live: the WebSocket port (default 8765; 0: any free one)")

    p = sub.add_parser("play", help="republish a bag with its original timing")
    p.add_argument("bag")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID to publish on (default: a free one)")
    p.add_argument("--delay", type=float, default=0.5,
                   help="seconds between creating the publishers and the first message (default 0.5)")
    p.add_argument("--wait-for", action="append", default=[], metavar="TOPIC",
                   help="before playing, wait until TOPIC has a matched subscriber (repeatable)")
    p.add_argument("--log-dir", default=None)
    p.add_argument("--live", action="store_true",
                   help="serve it on a Foxglove WebSocket at ws://127.0.0.1:PORT while it runs (docs/live-view.md)")
    p.add_argument("--port", type=int, default=8765, help="--live: the WebSocket port (default 8765; 0: any free one)")
    p.add_argument("--scenario", default=None, help="--live: the run's scenario (default: the one the run recorded)")

    pl = sub.add_parser("plan", help="plan a scenario's goal (chapter 3): targets, paths, velocities, validation")
    pl.add_argument("--drive", action="store_true", help="a scenario with a lead block: the lead stops only where "
                    "it must (steps begin as the laser enters their interval) instead of at every station")
    pl.add_argument("--retrieve", action="store_true", help="a scenario with a lead block: plan the retrieval "
                    "(the stations in reverse, every barrel back to its drop spot)")
    pl.add_argument("scenario", help="scenario YAML file")
    pl.add_argument("--json", default=None, help="write the plan to this JSON file (only when it is valid)")
    pl.add_argument("--mode", default="prioritized", choices=("prioritized", "exhaustive"),
                    help="velocity planner: prioritized (default, scales) or exhaustive (the thesis's search, N <= 6)")

    sc = sub.add_parser("scenario", help="generate a scenario file for N barrels (it passes the loader)")
    scs = sc.add_subparsers(dest="scenario_command", required=True, metavar="ACTION")
    g = scs.add_parser("generate", help="a lane closure (taper + tangent) or a seeded random scene")
    g.add_argument("--barrels", type=int, required=True, help="number of barrels N")
    g.add_argument("--kind", choices=("closure", "targets", "random", "highway"), default="closure",
                   help="closure: a MUTCD lane closure (default); targets: explicit targets on the same road; "
                        "random: seeded random starts and targets; highway: a full-size closure (scale 1, 3.6 m "
                        "lanes) for a lead that drives the shoulder, each barrel dropped beside its target")
    g.add_argument("--speed-mph", type=float, default=45.0, help="closure: posted speed (default 45)")
    g.add_argument("--lane-width", type=float, default=3.0, help="closure: m (default 3.0)")
    g.add_argument("--lanes", type=int, default=2, help="closure: lanes in the direction of travel (default 2)")
    g.add_argument("--side", choices=("right", "left"), default="right", help="closure: the lane closed (default right)")
    g.add_argument("--spacing", type=float, default=1.0,
                   help="closure: device spacing in the taper in m; sets the scale (default 1.0)")
    g.add_argument("--scale", type=float, default=None, help="closure: the scale itself, 0 < scale <= 1 (instead "
                                                             "of --spacing)")
    g.add_argument("--shoulder-width", type=float, default=None,
                   help="closure layout: a shoulder taper (L/3) for a shoulder this wide, m (full size)")
    g.add_argument("--buffer", type=float, default=None, help="closure layout: buffer length, m (full size)")
    g.add_argument("--tangent", type=float, default=None,
                   help="closure layout: tangent (activity area) length, m (full size); default: the barrels left")
    g.add_argument("--downstream-taper", type=float, default=None,
                   help="closure layout: downstream taper length, m (full size; MUTCD: 50-100 ft per lane)")
    g.add_argument("--zone-speed", type=float, default=None,
                   help="highway: a moving work zone (goal.moving_zone) advancing at this many m/min")
    g.add_argument("--zone-length", type=float, default=30.0, help="highway, --zone-speed: its activity area, m "
                                                                   "(default 30)")
    g.add_argument("--zone-shifts", type=int, default=4, help="highway, --zone-speed: the road reaches this many "
                                                              "columns further, for the shifts it runs (default 4)")
    g.add_argument("--targets", default=None, help="targets: a YAML file with a list of [x, y] (m, map frame)")
    g.add_argument("--staging", choices=("rows", "random"), default="rows",
                   help="closure, targets: barrels in rows on the shoulder (default) or at seeded random places there")
    g.add_argument("--resolution", type=float, default=0.25, help="laser resolution in deg (default 0.25)")
    g.add_argument("--seed", type=int, default=7, help="random: placement seed; both: the simulator's seed")
    g.add_argument("-o", "--output", required=True, help="file to write (must not exist)")

    ld = sub.add_parser("lead", help="operator interface of a running lead: deploy, retrieve, or advance a moving zone "
                                    "(the Deploy action, with a progress display; Ctrl-C cancels), stop, resume (at once)")
    ld.add_argument("action", choices=("deploy", "retrieve", "advance", "stop", "resume"))
    ld.add_argument("--shifts", type=int, default=1, help="advance: shifts of the moving zone (goal.moving_zone) to "
                                                          "run, each one column further when due (default 1)")
    ld.add_argument("--domain-id", type=int, required=True, help="the run's ROS_DOMAIN_ID (rsb run prints it)")

    bg = sub.add_parser("bag", help="bag tools: recover a bag cut short (a crash, a full disk)")
    bgs = bg.add_subparsers(dest="bag_command", required=True, metavar="ACTION")
    rc = bgs.add_parser("recover", help="rewrite every readable record of an MCAP bag into a new bag (as `mcap "
                                        "recover` does)")
    rc.add_argument("input", help="the damaged bag folder")
    rc.add_argument("output", help="the new bag folder (must not exist)")

    an = sub.add_parser("analyze", help="the field test's figures from a bag (thesis 6.3), with the Fig. 6-6 plot")
    an.add_argument("bag")
    an.add_argument("--json", default=None, help="write the figures to this JSON file")
    an.add_argument("--report", default=None, help="folder for the figure (PNG), an HTML index.html and analysis.json")
    an.add_argument("--scenario", default=None, help="scenario YAML (default: the one the run recorded)")

    i = sub.add_parser("info", help="print a bag's topics, types, counts and duration")
    i.add_argument("bag")

    # Names only: the modules need the venv's numpy, and the parser also runs before set-up.
    for name, registry, what in (("experiment", EXPERIMENT_NAMES, "in-process experiments"),
                                 ("bench", BENCH_NAMES, "benchmarks that print figures")):
        c = sub.add_parser(name, help=f"{what}: {', '.join(registry)}")
        c.add_argument("name", choices=sorted(registry))
        c.add_argument("--json", default=None, help="write the figures to this JSON file")
        if name == "bench":
            c.add_argument("--sizes", type=int, nargs="+", default=None,
                           help="plan: team sizes N (default 5 10 20 50 100); fleet: barrels N (default 5 20 40)")
        if name == "experiment":
            c.add_argument("--runs", type=int, default=100, help="repeat: number of runs (default 100)")
            c.add_argument("--scheme", default=None,
                           help="response, repeat: original, revised or tracking (default: all three)")
            c.add_argument("--period", type=float, default=None,
                           help="response, repeat: control period in s (default: barrel.yaml's, 0.05)")
            c.add_argument("--time-law", default=None,
                           help="response, repeat: cubic or trapezoid for every scheme (default: the thesis's "
                                "cubic for original and revised, the trapezoid for tracking)")
            c.add_argument("--seed", type=int, default=7, help="seed of the error sources (default 7)")
            c.add_argument("--coulomb-max", type=float, default=None,
                           help="odometry: upper bound of the fitted Coulomb friction in N m (default 6.0)")
            c.add_argument("--report", default=None, help="folder for the PNG figures and JSON (default: runs/NAME-TIME)")
    return ap


def _registry_command(args, registry) -> int:
    """Run one entry of the experiment or bench registry; a bad input file or value ends with one line."""
    try:
        return registry[args.name](args)
    except (OSError, ValueError) as exc:
        print(f"rsb {args.command} {args.name}: error: {exc}", file=sys.stderr)
        return 1


def _demo(args) -> int:
    if args.drive and not args.highway:
        print("rsb demo: error: --drive is for --highway (a lead that drives the shoulder)", file=sys.stderr)
        return 1
    if args.highway:
        from .highway_run import main_demo_highway
        return main_demo_highway(args)
    from .fieldtest import main_demo
    return main_demo(args)


def _test(extra) -> int:
    import subprocess
    # No path given: pytest.ini's testpaths (every test); given paths or node ids: only those.
    cmd = [sys.executable, "-m", "pytest", *extra]
    return subprocess.call(cmd, cwd=paths.REPO)


def _scenario(args) -> int:
    from pathlib import Path

    from rsb_experiments import scenes
    try:
        layout = {k: v for k, v in (("shoulder_width", args.shoulder_width), ("buffer", args.buffer),
                                     ("tangent", args.tangent), ("downstream_taper", args.downstream_taper))
                  if v is not None}
        if args.kind in ("closure", "targets"):
            explicit = None
            if args.kind == "targets":
                import yaml
                if not args.targets:
                    raise ValueError("--kind targets needs --targets FILE (a YAML list of [x, y])")
                explicit = yaml.safe_load(Path(args.targets).read_text())
                if not isinstance(explicit, list) or not all(isinstance(p, list) and len(p) == 2 for p in explicit):
                    raise ValueError(f"{args.targets}: expected a YAML list of [x, y] pairs")
            doc = scenes.closure_scene(args.barrels, args.speed_mph, args.lane_width, args.spacing, args.resolution,
                                       seed=args.seed, side=args.side, lanes=args.lanes, scale=args.scale,
                                       layout=layout or None, staging=args.staging, explicit=explicit)
            parts = ("merging taper and tangent" if not layout else
                     "full closure (" + ", ".join(f"{k.replace('_', ' ')} {v:g} m" for k, v in layout.items()) + ")")
            what = (f"{args.barrels} barrels close the {args.side} lane at {args.speed_mph:g} mph: {parts}, scale "
                    f"{doc['goal']['lane_closure']['scale']:.4g}, staged on the shoulder ({args.staging})"
                    if explicit is None else f"{args.barrels} barrels to explicit targets, staged on the shoulder "
                                             f"({args.staging})")
        elif args.kind == "highway":
            zone = None if args.zone_speed is None else {"speed": args.zone_speed / 60.0, "length": args.zone_length}
            doc = scenes.highway_scene(args.speed_mph, args.barrels, layout or None, lanes=args.lanes, seed=args.seed,
                                       zone=zone, zone_shifts=args.zone_shifts if zone else 0)
            parts = ("merging taper and tangent" if not layout else
                     "full closure (" + ", ".join(f"{k.replace('_', ' ')} {v:g} m" for k, v in layout.items()) + ")")
            what = (f"{args.barrels} barrels close the right lane at {args.speed_mph:g} mph at full size: {parts}; "
                    f"the lead drives the shoulder and drops each barrel beside its target"
                    + ("" if zone is None else f"; a moving work zone of {args.zone_length:g} m at "
                                               f"{args.zone_speed:g} m/min, the road {args.zone_shifts} columns longer"))
        else:
            doc = scenes.random_scene(args.barrels, args.seed, args.resolution)
            what = f"{args.barrels} barrels, random starts and targets (seed {args.seed})"
        scenes.write_scene(doc, Path(args.output), f"rsb scenario generate: {what}.")
    except (OSError, ValueError) as exc:
        print(f"rsb scenario generate: error: {exc}", file=sys.stderr)
        return 1
    print(f"{args.output}: {what}")
    hidden = scenes.hidden_at_start(doc) if "pose" in doc["laser"] else []
    if hidden:
        print(f"rsb scenario generate: note: barrels {hidden} are hidden from the laser where they start, so the "
              f"lead cannot identify them in a run (plans are not affected); one row holds up to 20 barrels", file=sys.stderr)
    return 0


def _info(args) -> int:
    from pathlib import Path

    from .bag import format_summary, summarize
    bag = Path(args.bag)
    if not (bag / "metadata.yaml").exists():
        hint = (f"; its MCAP file was never closed: `rsb bag recover {bag} OUT` rewrites its readable records into "
                "a new bag" if any(bag.glob("*.mcap")) else "")
        print(f"rsb info: error: {bag}: not a rosbag2 directory (no metadata.yaml{hint})", file=sys.stderr)
        return 1
    try:
        print(format_summary(summarize(bag)))
    except ValueError as exc:                    # bag.DamagedBag: a bag cut short
        print(f"rsb info: error: {exc}", file=sys.stderr)
        return 1
    return 0


def _bag(args) -> int:
    from pathlib import Path

    from .bag import DamagedBag, recover
    try:
        res = recover(Path(args.input), Path(args.output))
    except (DamagedBag, OSError) as exc:
        print(f"rsb bag recover: error: {exc}", file=sys.stderr)
        return 1
    end = f"; reading stopped at {res['stopped']}" if res["stopped"] else "; the whole file was readable"
    print(f"{args.output}: {res['messages']} messages on {res['topics']} topics recovered from {args.input}{end}")
    return 0


def main(argv) -> int:
    parser = _parser()
    args, extra = parser.parse_known_args(argv)
    if extra and args.command != "test":
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    started = float(os.environ.get("RSB_STARTED", time.time()))
    if not paths.in_venv():
        from .setup_env import SetupError, ensure
        try:
            ensure(quiet=False)
        except SetupError as exc:
            print(f"rsb setup: error: {exc}", file=sys.stderr)
            return 1
        if args.command == "setup":
            return 0
        env = dict(os.environ, RSB_STARTED=str(started))
        env.pop("PYTHONPATH", None)
        script = str(paths.REPO / "scripts" / "rsb")
        os.execve(str(paths.VENV_PYTHON), [str(paths.VENV_PYTHON), script, *argv], env)
    if args.command == "setup":
        from .setup_env import ensure
        ensure(quiet=False)
        return 0
    if args.command == "run":
        from .runner import main_run
        return main_run(args)
    if args.command == "demo":
        return _demo(args)
    if args.command == "play":
        from .playback import main_play
        return main_play(args)
    if args.command == "info":
        return _info(args)
    if args.command == "bench":
        from .bench import BENCHES
        return _registry_command(args, BENCHES)
    if args.command == "scenario":
        return _scenario(args)
    if args.command == "lead":
        from .lead_client import main_lead
        return main_lead(args)
    if args.command == "campaign":
        from .fieldtest import main_campaign
        return main_campaign(args)
    if args.command == "bag":
        return _bag(args)
    if args.command == "analyze":
        from .analysis import main_analyze
        return main_analyze(args)
    if args.command == "plan":
        from .planning import main_plan
        return main_plan(args)
    if args.command == "experiment":
        from .experiments import EXPERIMENTS
        return _registry_command(args, EXPERIMENTS)
    if args.command == "reliability":
        from .reliability import main_reliability
        return main_reliability(args)
    if args.command == "test":
        code = _test(extra)
        print(f"[rsb test] total time {time.time() - started:.1f} s (set-up included), exit {code}")
        return code
    raise AssertionError(args.command)
