"""`rsb bench fleet`: many barrels in the real node graph on this machine: the real-time factor, the CPU of each process and the lead-to-barrel command latency, at N = 5, 20 and 40.

Each size runs SIM_WINDOW_S of sim time (or to the deployment's end) of a generated lane closure (rsb_experiments.scenes.closure_scene: the merging taper and its
tangent, devices 1.0 m apart, or 0.9 m when that does not fit the laser's view) through `rsb run` at the
default real-time factor 1.0, the barrels in one `barrel_fleet` process (`--fleet`); at N = 5 and 20 also
one `barrel_node` process per barrel, the baseline the fleet replaces. Figures, over the time sim time ran:
- real-time factor: sim s per wall s (lock-step: the simulator waits for every barrel's answer each 50-ms
  control period, so a barrel process that cannot keep up slows sim time rather than missing periods);
- lock-step timeouts: control periods the simulator gave up waiting for (2 s): 0 means the 20 Hz cycle held;
- CPU per process in cores (1.00 = one core of the 2), each with its helpers (the lead's planner worker);
- command latency, from the barrels' /diagnostics (barrel_node.latency_diagnostics): end to end on sim time
  (the lead's stamp to the barrel's callback, through the simulated radio, which delivers on the 10-ms world
  tick), and the last hop on the wall clock (the DDS writer's source timestamp to the callback).
"""
from __future__ import annotations

import json
import statistics
import tempfile
from pathlib import Path

SIZES = (5, 20, 40)
SEPARATE_MAX_N = 20          # the per-process baseline runs up to this size
SIM_WINDOW_S = 40.0          # s of sim time per run: identification (one barrel at a time, about 5 s each) and,
                             # for small N, the deployment; the control load of every barrel runs throughout


from .bench_plan import PACKED_SPACING  # noqa: E402  (m: a closure that does not fit the view at 1.0 m)


def scene(n: int) -> dict:
    """The closure scene of N barrels staged in one row on the shoulder (1.0 m spacing, else packed at 0.9 m), each
    barrel detectable at its start (in two rows, the lane-side row hides a quarter of a 40-barrel group)."""
    from rsb_experiments.scenes import closure_scene, hidden_at_start
    try:
        doc = closure_scene(n, per_row=n)
    except ValueError:
        doc = closure_scene(n, spacing=PACKED_SPACING, per_row=n)
    hidden = hidden_at_start(doc)
    if hidden:
        raise ValueError(f"{n} barrels: barrels {hidden} are not detectable at their starts")
    return doc


def latency_figures(bag: Path) -> dict:
    """The newest latency summary of each barrel process in the bag's /diagnostics: per kind, the median of the
    processes' medians, the largest p99 and max, and the sample count."""
    from rsb_barrel.barrel_node import END_TO_END, LAST_HOP
    from rsb_common import topics

    from .bag import open_reader
    newest, lockstep = {}, None
    with open_reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topics.DIAGNOSTICS]
        for conn, _, raw in reader.messages(connections=conns):
            for st in reader.deserialize(raw, conn.msgtype).status:
                values = {kv.key: kv.value for kv in st.values}
                if st.name == "sim" and "lockstep_timeouts" in values:
                    lockstep = int(values["lockstep_timeouts"])
                if f"{END_TO_END}_count" in values:
                    newest[st.name] = values
    out = {"latency_sources": len(newest), "lockstep_timeouts": lockstep}
    for kind in (END_TO_END, LAST_HOP):
        rows = [v for v in newest.values() if int(v[f"{kind}_count"]) > 0]
        out[kind] = {"count": sum(int(v[f"{kind}_count"]) for v in rows),
                     "p50_ms": statistics.median(float(v[f"{kind}_p50_ms"]) for v in rows) if rows else None,
                     "p99_ms": max((float(v[f"{kind}_p99_ms"]) for v in rows), default=None),
                     "max_ms": max((float(v[f"{kind}_max_ms"]) for v in rows), default=None)}
    return out


def run_size(n: int, fleet: bool, workdir: Path) -> dict:
    """One closure run of N barrels through the graph; its figures."""
    from rsb_experiments.scenes import write_scene

    from . import runner
    path = workdir / f"closure{n}-{'fleet' if fleet else 'nodes'}.yaml"
    write_scene(scene(n), path, f"{n} barrels close the right lane (rsb bench fleet)")
    bag = workdir / f"bag-{n}-{'fleet' if fleet else 'nodes'}"
    cfg = runner.preflight(str(path), str(bag), None, SIM_WINDOW_S, echo=False)
    cfg.fleet = fleet
    row = {"n": n, "processes": "barrel_fleet" if fleet else "barrel_node x N"}
    try:
        result = runner.run(cfg, log=lambda line: None)
    except runner.Interrupted:
        raise                      # Ctrl-C ends the benchmark, not just this size
    except runner.RunError as exc:
        row["error"] = str(exc).splitlines()[0]
        return row
    barrel_cpu = [c for name, c in result.cpu.items() if name == "barrel_fleet" or name.startswith("barrel_")]
    row.update(rtf=result.real_time_factor, sim_s=result.sim_s, phase=(result.deployment or {}).get("phase"),
               cpu={k: v for k, v in result.cpu.items() if not k.startswith("barrel_") or k == "barrel_fleet"},
               barrel_cpu=sum(barrel_cpu), cpu_total=sum(result.cpu.values()), **latency_figures(bag))
    return row


def _fmt(v, spec=".1f") -> str:
    return "-" if v is None else format(v, spec)


def bench_fleet(args) -> int:
    from rsb_barrel.barrel_node import END_TO_END, LAST_HOP
    sizes = tuple(args.sizes) if getattr(args, "sizes", None) else SIZES
    print(f"Barrels in the node graph (rsb run, real-time factor 1.0, lock-step, {SIM_WINDOW_S:g} s of sim time or "
          "the deployment's end), 2-core machine\n")
    head = (f"{'N':>3}  {'barrels in':<16} {'phase':<8} {'RTF':>5} {'timeouts':>8}  {'CPU sim':>7} {'lead':>5} "
            f"{'barrels':>7} {'rec':>5} {'total':>5}  {'e2e p50':>7} {'p99':>6}  {'hop p50':>7} {'p99':>6}  (ms)")
    print(head)
    rows = []
    with tempfile.TemporaryDirectory(prefix="rsb-bench-fleet-") as tmp:
        for n in sizes:
            for fleet in (False, True) if n <= SEPARATE_MAX_N else (True,):
                row = run_size(n, fleet, Path(tmp))
                rows.append(row)
                if "error" in row:
                    print(f"{n:>3}  {row['processes']:<16} error: {row['error']}", flush=True)
                    continue
                e2e, hop, cpu = row[END_TO_END], row[LAST_HOP], row["cpu"]
                print(f"{n:>3}  {row['processes']:<16} {row['phase'] or '-':<8} {row['rtf']:5.2f} "
                      f"{_fmt(row['lockstep_timeouts'], 'd'):>8}  {cpu.get('sim_node', 0):7.2f} "
                      f"{cpu.get('lead_node', 0):5.2f} {row['barrel_cpu']:7.2f} {cpu.get('rsb_recorder', 0):5.2f} "
                      f"{row['cpu_total']:5.2f}  {_fmt(e2e['p50_ms']):>7} {_fmt(e2e['p99_ms']):>6}  "
                      f"{_fmt(hop['p50_ms'], '.2f'):>7} {_fmt(hop['p99_ms'], '.2f'):>6}", flush=True)
    print("\nRTF: sim s per wall s while sim time ran; timeouts: lock-step periods the simulator gave up on (0: the\n"
          "20 Hz cycle held); CPU in cores, each process with its helpers; e2e: the lead's stamp to the barrel's\n"
          "callback on sim time (through the simulated radio, 10-ms world tick); hop: DDS source timestamp to the\n"
          "callback on the wall clock. Latency over each process's newest 4096 commands; N barrel_node processes:\n"
          "the median of their medians and the largest p99.")
    if args.json:
        Path(args.json).write_text(json.dumps({"sizes": rows}, indent=1))
        print(f"JSON written to {args.json}")
    return 0 if all("error" not in r for r in rows) else 1
