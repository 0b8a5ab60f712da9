"""`rsb run`: start sim, lead, N barrels and the recorder as separate processes, supervise them, stop them all.

Order of a run: pre-flight checks (nothing is started if one fails) -> lease a ROS_DOMAIN_ID ->
start every process with the loopback DDS environment -> wait until every node and every
recorder subscription is in the ROS graph -> call /sim/start (sim time begins at 0) -> run
until `duration` seconds of sim time -> stop the sim, then lead and barrels, then the recorder
(SIGINT, SIGTERM, SIGKILL by PID) -> print a summary.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import paths, rosenv
from .procs import Child, stop_all
from .recorder import READY_SERVICE

DEFAULT_DURATION = 20.0
STARTUP_TIMEOUT = 90.0     # s wall, for every node and the recorder to appear in the graph
STALL_TIMEOUT = 15.0       # s wall without a /clock message while running


class RunError(RuntimeError):
    """A run could not be started or did not complete; the message is one line."""


@dataclass
class RunConfig:
    scenario_path: Path
    bag: Path
    barrel_ids: list
    duration: float
    storage: str = "mcap"
    real_time_factor: float = 1.0
    domain_id: int | None = None
    echo: bool = True
    scenario_name: str = ""
    idle: bool = False           # the lead does not deploy (plumbing runs); else the run ends when it is done
    stay: bool = False           # run to the duration even after the deployment ended (operator commands follow)

    @property
    def log_dir(self) -> Path:
        return self.bag.parent / f"{self.bag.name}.logs"


@dataclass
class RunResult:
    config: RunConfig
    domain_id: int
    wall_s: float
    sim_s: float
    endings: dict = field(default_factory=dict)
    returncodes: dict = field(default_factory=dict)
    pids: dict = field(default_factory=dict)
    deployment: dict | None = None   # the lead's last /lead/state


def _writable_dir_for(path: Path) -> Path | None:
    """Nearest existing ancestor of path, if we can create entries in it."""
    p = path.parent
    while not p.exists():
        p = p.parent
    return p if p.is_dir() and os.access(p, os.W_OK | os.X_OK) else None


def preflight(scenario: str, bag: str, barrels: int | None, duration: float | None, storage: str = "mcap",
              real_time_factor: float = 1.0, domain_id: int | None = None, echo: bool = True) -> RunConfig:
    """Validate every input of a run; raise RunError with one line naming the problem."""
    from rsb_common.scenario import ScenarioError, load_scenario

    try:
        sc = load_scenario(scenario)
    except ScenarioError as exc:
        raise RunError(f"scenario: {exc}") from None
    if barrels is not None:
        if barrels < 1:
            raise RunError(f"--barrels must be >= 1, got {barrels}")
        try:
            sc = sc.with_barrel_count(barrels)
        except ScenarioError as exc:
            raise RunError(f"--barrels: {exc}") from None
    dur = duration if duration is not None else (sc.duration or DEFAULT_DURATION)
    if not dur > 0 or dur != dur:
        raise RunError(f"--duration must be > 0 s, got {dur}")
    if not real_time_factor >= 0:
        raise RunError(f"--rtf must be >= 0 (0 = lock-step, as fast as the barrels keep up), got {real_time_factor}")
    if storage not in ("mcap", "sqlite3"):
        raise RunError(f"--storage must be mcap or sqlite3, got {storage!r}")
    bag_path = Path(bag).expanduser().absolute()
    if bag_path.exists():
        raise RunError(f"--bag {bag_path}: already exists (rosbag2 never overwrites a bag)")
    if _writable_dir_for(bag_path) is None:
        raise RunError(f"--bag {bag_path}: cannot create it (parent directory missing or not writable)")
    if domain_id is not None and domain_id not in rosenv.DOMAIN_RANGE:
        raise RunError(f"--domain-id must be in {rosenv.DOMAIN_RANGE.start}..{rosenv.DOMAIN_RANGE.stop - 1}")
    try:
        rosenv.dds_profile()
    except rosenv.EnvError as exc:
        raise RunError(str(exc)) from None
    return RunConfig(Path(scenario).absolute(), bag_path, sc.barrel_ids(), float(dur), storage,
                     float(real_time_factor), domain_id, echo, sc.name)


def _commands(cfg: RunConfig) -> list[tuple[str, list]]:
    from rsb_common import topics
    bin_ = paths.VENV / "bin"
    n = len(cfg.barrel_ids)
    scen = str(cfg.scenario_path)
    cmds = [("rsb_recorder", [paths.VENV_PYTHON, "-m", "rsbtools.recorder", "--bag", cfg.bag,
                              "--scenario", scen, "--barrels", n, "--storage", cfg.storage])]
    for i in cfg.barrel_ids:
        cmds.append((f"barrel_{i}", [bin_ / "barrel_node", "--ros-args",
                                     "--params-file", paths.SRC / "rsb_barrel" / "config" / "barrel.yaml",
                                     "-p", f"barrel_id:={i}", "-p", "use_sim_time:=true"]))
    cmds.append(("lead_node", [bin_ / "lead_node", "--ros-args",
                               "--params-file", paths.SRC / "rsb_lead" / "config" / "lead.yaml",
                               "-p", f"scenario:={scen}", "-p", f"barrel_count:={n}", "-p", "use_sim_time:=true",
                               "-p", f"command_topic_prefix:={topics.RADIO_PREFIX}",
                               "-p", f"autostart:={'false' if cfg.idle else 'true'}"]))
    cmds.append(("sim_node", [bin_ / "sim_node", "--ros-args",
                              "--params-file", paths.SRC / "rsb_sim" / "config" / "sim.yaml",
                              "-p", f"scenario:={scen}", "-p", f"barrel_count:={n}", "-p", "autostart:=false",
                              "-p", f"real_time_factor:={cfg.real_time_factor}", "-p", "radio_relay:=true"]))
    return cmds


class Interrupted(RunError):
    """Ctrl-C or SIGTERM reached the supervisor; every child was stopped in order."""


def run(cfg: RunConfig, log=print) -> RunResult:
    """Execute a validated run; raises RunError on failure after stopping every child."""
    lease = rosenv.DomainLease(cfg.domain_id)
    cfg.log_dir.mkdir(parents=True, exist_ok=True)
    env = rosenv.enter(cfg.log_dir, lease.domain_id)
    children: list[Child] = []
    t0 = time.monotonic()
    sim_t = 0.0
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def interrupt(signum, frame):
        raise Interrupted(f"interrupted by {signal.Signals(signum).name}")

    for s in previous:
        signal.signal(s, interrupt)
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import Trigger

    from rsb_common import topics
    from rsb_common.ros_adapter import qos_profile
    from rsb_lead.lead_interfaces import state_summary
    from rsb_msgs.msg import LeadState

    failure = None
    result = RunResult(cfg, lease.domain_id, 0.0, 0.0)
    context = rclpy.Context()
    try:
        log(f"[rsb run] domain {lease.domain_id}, barrels {cfg.barrel_ids}, {cfg.duration:g} s sim time, "
            f"bag {cfg.bag} ({cfg.storage}), logs {cfg.log_dir}")
        for name, argv in _commands(cfg):
            children.append(Child(name, argv, env, cfg.log_dir, echo=cfg.echo))
        result.pids = {c.name: c.pid for c in children}
        # For tools and tests that watch a run from outside (domain to join, PIDs to inspect).
        (cfg.log_dir / "run.json").write_text(json.dumps(
            {"domain_id": lease.domain_id, "pids": result.pids, "bag": str(cfg.bag), "scenario": str(cfg.scenario_path),
             "barrel_ids": cfg.barrel_ids, "supervisor_pid": os.getpid()}, indent=1))
        rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        sup = Node("rsb_supervisor", context=context)
        clock = {"t": None, "wall": time.monotonic()}

        def on_clock(msg):
            clock["t"] = msg.clock.sec + msg.clock.nanosec * 1e-9
            clock["wall"] = time.monotonic()

        sup.create_subscription(Clock, topics.CLOCK, on_clock, qos_profile("reliable"))
        lead_state = {"doc": None, "end": None}

        def on_state(msg):
            lead_state["doc"] = state_summary(msg)

        sup.create_subscription(LeadState, topics.LEAD_STATE, on_state, qos_profile("latched"))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(sup)

        def check_children():
            for c in children:
                if not c.alive:
                    raise RunError(f"{c.name} exited with code {c.poll()} during the run; "
                                   f"last lines:\n{c.tail()}")

        expected_nodes = {name for name, _ in _commands(cfg)}
        recorded = {t.name for t in topics.topic_table(cfg.barrel_ids)}
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while True:
            executor.spin_once(timeout_sec=0.1)
            check_children()
            names = {n for n, _ in sup.get_node_names_and_namespaces()}
            if expected_nodes <= names:
                subs = {t for t, _ in sup.get_subscriber_names_and_types_by_node("rsb_recorder", "/")}
                if recorded <= subs:
                    break
            if time.monotonic() > deadline:
                raise RunError(f"not ready after {STARTUP_TIMEOUT:.0f} s: missing nodes "
                               f"{sorted(expected_nodes - names)}")
        def call(service: str) -> Trigger.Response:
            client = sup.create_client(Trigger, service)
            if not client.wait_for_service(timeout_sec=30.0):
                raise RunError(f"{service} not available")
            fut = client.call_async(Trigger.Request())
            while not fut.done():
                executor.spin_once(timeout_sec=0.1)
                check_children()
            sup.destroy_client(client)
            return fut.result()

        # The recorder is ready when each of its subscriptions has matched its publisher.
        while not (answer := call(READY_SERVICE)).success:
            if time.monotonic() > deadline:
                raise RunError(f"recorder not ready after {STARTUP_TIMEOUT:.0f} s: {answer.message}")
            time.sleep(0.1)
        log(f"[rsb run] all {len(expected_nodes)} nodes up and matched after {time.monotonic() - t0:.1f} s; "
            "starting sim time")
        call(topics.SIM_START_SERVICE)
        t_start = time.monotonic()
        clock["wall"] = t_start
        while clock["t"] is None or clock["t"] < cfg.duration:
            executor.spin_once(timeout_sec=0.1)
            check_children()
            if time.monotonic() - clock["wall"] > STALL_TIMEOUT:
                raise RunError(f"no /clock for {STALL_TIMEOUT:.0f} s (sim time {clock['t']})")
            doc = lead_state["doc"]
            if not cfg.idle and doc and doc["phase"] in ("done", "failed", "stopped") and lead_state["end"] is None \
                    and lead_state.get("logged") != (doc["phase"], doc["plan_t0"]):
                lead_state["logged"] = (doc["phase"], doc["plan_t0"])  # once per ending (LeadState repeats at 1 Hz)
                if cfg.stay:
                    log(f"[rsb run] deployment {doc['phase']} at {clock['t']:.1f} s sim time; running on "
                        f"to {cfg.duration:g} s")
                    continue
                lead_state["end"] = clock["t"]
                log(f"[rsb run] deployment {doc['phase']} at {clock['t']:.1f} s sim time"
                    + (f": {doc['reason']}" if doc.get("reason") else "") + "; stopping in 3 s")
            if lead_state["end"] is not None and clock["t"] >= lead_state["end"] + 3.0:
                break
        result.deployment = lead_state["doc"]
        sim_t = clock["t"]
        log(f"[rsb run] reached {sim_t:.2f} s sim time in {time.monotonic() - t_start:.1f} s wall; stopping")
        executor.shutdown()
        sup.destroy_node()
    except RunError as exc:
        failure = exc
    finally:
        # Ignore further Ctrl-C while stopping: the order below matters for a complete bag.
        for s in previous:
            signal.signal(s, signal.SIG_IGN)
        by_name = {c.name: c for c in children}
        groups = [["sim_node"], ["lead_node"] + [f"barrel_{i}" for i in cfg.barrel_ids], ["rsb_recorder"]]
        for g in groups:
            result.endings.update(stop_all([by_name[n] for n in g if n in by_name],
                                           sigint_wait=10.0 if g == ["rsb_recorder"] else 5.0))
        result.returncodes = {c.name: c.proc.returncode for c in children}
        rclpy.try_shutdown(context=context)
        lease.release()
        for s, h in previous.items():
            signal.signal(s, h)
    result.wall_s, result.sim_s = time.monotonic() - t0, sim_t
    if failure is not None:
        raise failure
    bad = {n: rc for n, rc in result.returncodes.items() if rc not in (0, None)}
    if bad:
        tails = "".join(f"\n--- last lines of {n}.log ---\n{by_name[n].tail()}" for n in bad)
        raise RunError(f"processes ended with errors: {bad}; logs in {cfg.log_dir}{tails}")
    return result


def format_result(r: RunResult) -> str:
    ended = ", ".join(f"{n}: {how}" for n, how in sorted(r.endings.items()))
    return (f"run:       {r.config.scenario_name} ({r.config.scenario_path.name}), barrels {r.config.barrel_ids}\n"
            f"domain:    {r.domain_id}\n"
            f"sim time:  {r.sim_s:.2f} s in {r.wall_s:.1f} s wall (including start-up and shutdown)\n"
            f"stopped:   {ended}\n"
            f"logs:      {r.config.log_dir}")


def main_run(args) -> int:
    from .bag import format_summary, summarize
    try:
        cfg = preflight(args.scenario, args.bag, args.barrels, args.duration, args.storage, args.rtf,
                        args.domain_id, echo=not args.quiet)
        cfg.idle = bool(getattr(args, "idle", False))
        cfg.stay = bool(getattr(args, "stay", False))
    except (RunError, rosenv.EnvError) as exc:
        print(f"rsb run: error: {exc}", file=sys.stderr)
        return 1
    try:
        result = run(cfg)
    except (RunError, rosenv.EnvError) as exc:
        print(f"rsb run: error: {exc}", file=sys.stderr)
        if (cfg.bag / "metadata.yaml").exists():   # everything was stopped in order: the bag is complete
            print(format_summary(summarize(cfg.bag)))
        return 130 if isinstance(exc, Interrupted) else 1
    print(format_result(result))
    print(format_summary(summarize(cfg.bag)))
    if cfg.idle:
        return 0
    dep = result.deployment or {"phase": "unknown", "reason": "no state from the lead"}
    if dep["phase"] != "done":
        print(f"rsb run: deployment not completed: {dep['phase']}" + (f" ({dep['reason']})" if dep.get("reason") else "")
              + f" after {result.sim_s:.1f} s sim time", file=sys.stderr)
        return 1
    print(f"deployment completed: final fixes within tolerance ({', '.join(f'{k}: {v * 100:.1f} cm' for k, v in dep['final_errors_m'].items())})")
    return 0
