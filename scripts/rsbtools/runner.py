"""`rsb run`: start sim, lead, N barrels and the recorder as separate processes, supervise them, stop them all.

Order of a run (the steps of Supervisor): preflight (nothing is started if a check fails) ->
lease_domain (a free ROS_DOMAIN_ID) -> start_children (every process with the loopback DDS
environment) -> wait_ready (every node and every recorder subscription in the ROS graph) ->
start_sim (/sim/start: sim time begins at 0) -> watch (until the run's end in sim time) -> stop
(the sim, then lead and barrels, then the recorder: SIGINT, SIGTERM, SIGKILL by PID).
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
from .procs import Child, session_cpu_seconds, stop_all
from .recorder import DRAIN_LIMIT, READY_SERVICE
from .runend import ABSOLUTE_LIMIT_S, RunEnd

ANSWER_TIMEOUT = 10.0      # s wall for an answer to one request to a run's Trigger service (_call)
ANSWER_TRIES = 3
STARTUP_TIMEOUT = 90.0     # s wall, for every node and the recorder to appear in the graph
STALL_TIMEOUT = 15.0       # s wall without a /clock message while running


class RunError(RuntimeError):
    """A run could not be started or did not complete; the message is one line."""


@dataclass
class RunConfig:
    scenario_path: Path
    bag: Path
    barrel_ids: list
    duration: float | None       # s of sim time at most; None: until the deployment ends (runend.RunEnd)
    storage: str = "mcap"
    real_time_factor: float = 1.0
    domain_id: int | None = None
    echo: bool = True
    scenario_name: str = ""
    idle: bool = False           # the lead does not deploy (plumbing runs); else the run ends when it is done
    stay: bool = False           # run to the duration even after the deployment ended (operator commands follow)
    planner: str = "prioritized"  # the lead's planner_mode
    lead_mode: str = "stop"      # a lead block: stand at each station (stop) or drive through (drive)
    fleet: bool = False          # every barrel controller in one barrel_fleet process (simulation of many)
    keep_going: bool = False     # once sim time runs, a node that dies is recorded and the others run on
    hosts: dict | None = None    # --hosts: node name -> {netns, dds_profile} (each node on a host of its own)
    live_port: int | None = None  # --live: serve the run on a Foxglove WebSocket at this port (0: any free one)
    moving_lead: bool = False    # the scenario's lead drives the shoulder (its lead block): its topics are recorded
    stationed: tuple | None = None   # then (planned duration s, stations) of its stationed plan (runend.RunEnd's cap)

    @property
    def log_dir(self) -> Path:
        return self.bag.parent / f"{self.bag.name}.logs"

    @property
    def live_url_file(self) -> Path:
        from .live import URL_FILE
        return self.log_dir / URL_FILE

    @property
    def key_file(self) -> Path:
        """This run's radio key (fresh per run, mode 0600; never in the bag)."""
        return self.log_dir / "radio.key"


@dataclass
class RunResult:
    config: RunConfig
    domain_id: int
    wall_s: float
    sim_s: float
    endings: dict = field(default_factory=dict)
    live_url: str | None = None      # --live: the view's ws:// URL
    returncodes: dict = field(default_factory=dict)
    pids: dict = field(default_factory=dict)
    deployment: dict | None = None   # the lead's last /lead/state
    ended_by: str = ""               # why the run ended (RunEnd.why)
    cpu: dict = field(default_factory=dict)   # name -> CPU (cores: 1.0 = one core) while sim time ran
    real_time_factor: float | None = None     # sim time / wall time while sim time ran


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
    stationed = None
    if sc.lead is not None:                     # the lead's stations: the same plan the lead makes (runend's cap)
        from rsb_lead.station_plan import plan_with_stations
        try:
            sp = plan_with_stations(sc)
        except ValueError as exc:
            raise RunError(f"scenario: {sc.source}: the lead's stations: {exc}") from None
        if not sp.report["ok"]:
            raise RunError(f"scenario: {sc.source}: the stationed plan is invalid: {'; '.join(sp.report['problems'])}")
        stationed = (sp.duration_s, len(sp.steps))
    dur = duration if duration is not None else sc.duration
    if dur is not None and (not dur > 0 or dur != dur or dur > ABSOLUTE_LIMIT_S):
        raise RunError(f"--duration must be > 0 s and <= {ABSOLUTE_LIMIT_S:g} s, got {dur}")
    if not real_time_factor >= 0:
        raise RunError(f"--rtf must be >= 0 (0 = lock-step, as fast as the barrels keep up), got {real_time_factor}")
    if storage not in ("mcap", "sqlite3"):
        raise RunError(f"--storage must be mcap or sqlite3, got {storage!r}")
    bag_path = Path(bag).expanduser().absolute()
    if bag_path.exists():
        raise RunError(f"--bag {bag_path}: already exists (rosbag2 never overwrites a bag)")
    if bag_path.suffix == ".bag":
        raise RunError(f"--bag {bag_path}: a rosbag2 bag is a directory, and a name ending in .bag is read as a "
                       "ROS 1 bag file; choose a name without it")
    if _writable_dir_for(bag_path) is None:
        raise RunError(f"--bag {bag_path}: cannot create it (parent directory missing or not writable)")
    if domain_id is not None and domain_id not in rosenv.DOMAIN_RANGE:
        raise RunError(f"--domain-id must be in {rosenv.DOMAIN_RANGE.start}..{rosenv.DOMAIN_RANGE.stop - 1}")
    try:
        rosenv.dds_profile()
    except rosenv.EnvError as exc:
        raise RunError(str(exc)) from None
    return RunConfig(Path(scenario).absolute(), bag_path, sc.barrel_ids(), None if dur is None else float(dur), storage,
                     float(real_time_factor), domain_id, echo, sc.name, moving_lead=sc.lead is not None,
                     stationed=stationed)


def live_port(port: int) -> int:
    """--port of --live: 0 (any free one) or 1024..65535; RunError otherwise."""
    if not (port == 0 or 1024 <= port <= 65535):
        raise RunError(f"--port must be 0 (any free port) or in 1024..65535, got {port}")
    return port


def load_hosts(path: str, fleet: bool = False) -> dict:
    """The --hosts file: JSON, node name -> {"netns": a namespace of `ip netns`, "dds_profile": its Fast DDS XML}.

    Each node named there runs in that network namespace with that profile (the multi-host test bed,
    rsbtools.netbed); the lead then sends straight to the barrels over the real link and the simulator
    is no radio (radio_relay false). Nodes not named run where `rsb run` runs. RunError names what is wrong."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise RunError(f"--hosts {path}: {exc}") from None
    if not isinstance(doc, dict) or not doc:
        raise RunError(f"--hosts {path}: expected an object of node name -> {{netns, dds_profile}}")
    if fleet:
        raise RunError("--hosts and --fleet do not go together: --fleet puts every barrel in one process")
    for node, spec in doc.items():
        if not isinstance(spec, dict) or set(spec) != {"netns", "dds_profile"}:
            raise RunError(f"--hosts {path}: {node}: expected exactly the keys netns and dds_profile, got {spec!r}")
        if not (isinstance(spec["netns"], str) and Path("/run/netns", spec["netns"]).exists()):
            raise RunError(f"--hosts {path}: {node}: no network namespace {spec['netns']!r} (ip netns list)")
        if not Path(str(spec["dds_profile"])).is_file():
            raise RunError(f"--hosts {path}: {node}: no Fast DDS profile {spec['dds_profile']!r}")
    return doc


def _on_hosts(cfg: RunConfig, name: str, argv: list, env: dict) -> tuple[list, dict]:
    """argv and env of a node on its --hosts host: `ip netns exec` (which execs: the PID and PDEATHSIG hold)."""
    spec = (cfg.hosts or {}).get(name)
    if spec is None:
        return argv, env
    profile = str(Path(spec["dds_profile"]).resolve())
    return (["ip", "netns", "exec", spec["netns"], *argv],
            dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=profile, FASTDDS_DEFAULT_PROFILES_FILE=profile))


def _commands(cfg: RunConfig) -> list[tuple[str, list]]:
    from rsb_common import topics
    bin_ = paths.VENV / "bin"
    n = len(cfg.barrel_ids)
    scen = str(cfg.scenario_path)
    cmds = [("rsb_recorder", [paths.VENV_PYTHON, "-m", "rsbtools.recorder", "--bag", cfg.bag,
                              "--scenario", scen, "--barrels", n, "--storage", cfg.storage,
                              *(["--no-radio-model"] if cfg.hosts else [])])]
    if cfg.live_port is not None:
        from .live import NODE_NAME, command
        cmds.append((NODE_NAME, command(scen, cfg.live_port, cfg.live_url_file, barrels=n,
                                        no_radio_model=bool(cfg.hosts))))
    barrel_yaml = paths.SRC / "rsb_barrel" / "config" / "barrel.yaml"
    if cfg.fleet:
        ids = ",".join(str(i) for i in cfg.barrel_ids)
        cmds.append(("barrel_fleet", [bin_ / "barrel_fleet", "--ros-args", "--params-file", barrel_yaml,
                                      "-p", f"barrel_ids:=[{ids}]", "-p", "use_sim_time:=true",
                                      "-p", f"key_file:={cfg.key_file}"]))
    else:
        for i in cfg.barrel_ids:
            cmds.append((f"barrel_{i}", [bin_ / "barrel_node", "--ros-args", "--params-file", barrel_yaml,
                                         "-p", f"barrel_id:={i}", "-p", "use_sim_time:=true",
                                         "-p", f"key_file:={cfg.key_file}"]))
    cmds.append(("lead_node", [bin_ / "lead_node", "--ros-args",
                               "--params-file", paths.SRC / "rsb_lead" / "config" / "lead.yaml",
                               "-p", f"scenario:={scen}", "-p", f"barrel_count:={n}", "-p", "use_sim_time:=true",
                               *([] if cfg.hosts else ["-p", f"command_topic_prefix:={topics.RADIO_PREFIX}"]),
                               "-p", f"autostart:={'false' if cfg.idle else 'true'}",
                               "-p", f"planner_mode:={cfg.planner}", "-p", f"lead_mode:={cfg.lead_mode}",
                               "-p", f"key_file:={cfg.key_file}"]))
    cmds.append(("sim_node", [bin_ / "sim_node", "--ros-args",
                              "--params-file", paths.SRC / "rsb_sim" / "config" / "sim.yaml",
                              "-p", f"scenario:={scen}", "-p", f"barrel_count:={n}", "-p", "autostart:=false",
                              "-p", f"real_time_factor:={cfg.real_time_factor}", "-p", f"radio_relay:={'false' if cfg.hosts else 'true'}"]))
    return cmds


class Interrupted(RunError):
    """Ctrl-C or SIGTERM reached the supervisor; every child was stopped in order."""


def write_json_atomic(path: Path, doc) -> None:
    """Write doc as JSON so a reader sees either no file or the whole file (temp file in the same folder, then rename)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, path)


class Supervisor:
    """One run of the graph, in named steps: preflight (done by `preflight`) -> lease_domain ->
    start_children -> wait_ready -> start_sim -> watch -> stop. `execute` runs them in that order and
    always ends with `stop`, which stops every child it started."""

    def __init__(self, cfg: RunConfig, log=print):
        self.cfg, self.log = cfg, log
        self.children: list[Child] = []
        self.lease = None
        self.env = None
        self.context = None
        self.node = None
        self.executor = None
        self.interrupted = None          # the signal heard while the executor spins (read between callbacks)
        self.clock = {"t": None, "wall": time.monotonic()}
        self.lead_state = {"doc": None}
        self.end = RunEnd(len(cfg.barrel_ids), cfg.duration, cfg.idle, cfg.stay, cfg.stationed)
        self.sim_t = 0.0
        self.t0 = time.monotonic()
        self.t_start = None              # wall time sim time started
        self._cpu0 = {}                  # session (child pid) -> CPU seconds when sim time started
        self.died = {}                   # --keep-going: name -> {code, sim_time, wall_s} of nodes that died
        self.result: RunResult | None = None

    # -- steps ---------------------------------------------------------------------------------
    def lease_domain(self) -> None:
        """Hold a free ROS_DOMAIN_ID for the run and give this process the run's ROS environment."""
        self.lease = rosenv.DomainLease(self.cfg.domain_id)
        self.cfg.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = rosenv.enter(self.cfg.log_dir, self.lease.domain_id)
        self.result = RunResult(self.cfg, self.lease.domain_id, 0.0, 0.0)

    def start_children(self) -> None:
        """Start recorder, barrels, lead and sim; write run.json for tools that watch the run from outside."""
        cfg = self.cfg
        length = f"{cfg.duration:g} s sim time" if cfg.duration is not None else \
            "until the deployment ends" if not (cfg.idle or cfg.stay) else "until Ctrl-C"
        self.log(f"[rsb run] domain {self.lease.domain_id}, barrels {cfg.barrel_ids}, {length}, "
                 f"bag {cfg.bag} ({cfg.storage}), logs {cfg.log_dir}")
        from rsb_common import integrity
        cfg.key_file.unlink(missing_ok=True)
        integrity.new_key_file(cfg.key_file)
        for name, argv in _commands(cfg):
            argv, env = _on_hosts(cfg, name, argv, self.env)
            self.children.append(Child(name, argv, env, cfg.log_dir, echo=cfg.echo))
        self.result.pids = {c.name: c.pid for c in self.children}
        self._write_run_json()

    def _write_run_json(self) -> None:
        cfg = self.cfg
        write_json_atomic(cfg.log_dir / "run.json", {
            "domain_id": self.lease.domain_id, "pids": self.result.pids, "bag": str(cfg.bag),
            "scenario": str(cfg.scenario_path), "barrel_ids": cfg.barrel_ids, "supervisor_pid": os.getpid(),
            "key_file": str(cfg.key_file), "died": self.died, "live_url": self.result.live_url})

    def _open_node(self) -> None:
        import rclpy
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock

        from rsb_common import topics
        from rsb_common.ros_adapter import qos_profile
        from rsb_lead.lead_interfaces import from_time, state_summary
        from rsb_msgs.msg import LeadState, Plan

        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = Node("rsb_supervisor", context=self.context)

        def on_clock(msg):
            self.clock["t"] = msg.clock.sec + msg.clock.nanosec * 1e-9
            self.clock["wall"] = time.monotonic()
            if self.clock["t"] > 0 and "first" not in self.clock:    # sim time started: CPU counts from here
                self.clock["first"] = (self.clock["t"], self.clock["wall"])
                self._cpu0 = session_cpu_seconds(c.pid for c in self.children)

        def on_state(msg):
            self.lead_state["doc"] = state_summary(msg)

        def on_plan(msg):     # header.stamp: the plan's start t0
            self.end.on_plan(from_time(msg.header.stamp), msg.makespan)

        self.node.create_subscription(Clock, topics.CLOCK, on_clock, qos_profile("reliable"))
        self.node.create_subscription(LeadState, topics.LEAD_STATE, on_state, qos_profile("latched"))
        self.node.create_subscription(Plan, topics.LEAD_PLAN, on_plan, qos_profile("latched"))
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def check_children(self) -> None:
        if self.interrupted is not None:
            raise Interrupted(f"interrupted by {signal.Signals(self.interrupted).name}")
        for c in self.children:
            if c.alive or c.name in self.died:
                continue
            if not (self.cfg.keep_going and self.t_start is not None):
                raise RunError(f"{c.name} exited with code {c.poll()} during the run; last lines:\n{c.tail()}")
            # --keep-going: the simulator's plant and every other node run on (the barrels' own watchdog acts)
            t = self.clock.get("t")
            self.died[c.name] = {"code": c.poll(), "sim_time": t, "wall_s": round(time.monotonic() - self.t0, 3)}
            self.log(f"[rsb run] {c.name} exited with code {c.poll()} at sim time "
                     f"{'-' if t is None else f'{t:.2f}'} s; --keep-going: the others run on")
            self._write_run_json()

    def _call(self, service: str):
        """Call an idempotent Trigger of the run (sim start, recorder ready). A server can drop its response when
        its response writer has not yet matched our reader (rmw_fastrtps#842, "failed to send response (timeout)"),
        and the request is then answered never: after ANSWER_TIMEOUT it is asked again, at most ANSWER_TRIES times."""
        from std_srvs.srv import Trigger
        client = self.node.create_client(Trigger, service)
        if not client.wait_for_service(timeout_sec=30.0):
            raise RunError(f"{service} not available")
        try:
            for attempt in range(1, ANSWER_TRIES + 1):
                fut = client.call_async(Trigger.Request())
                asked = time.monotonic()
                while not fut.done() and time.monotonic() - asked < ANSWER_TIMEOUT:
                    self.executor.spin_once(timeout_sec=0.1)
                    self.check_children()
                if fut.done():
                    return fut.result()
                client.remove_pending_request(fut)
                self.log(f"[rsb run] no answer from {service} within {ANSWER_TIMEOUT:g} s (attempt {attempt} of "
                         f"{ANSWER_TRIES}: a response lost to discovery); asking again")
            raise RunError(f"no answer from {service} after {ANSWER_TRIES} requests of {ANSWER_TIMEOUT:g} s each")
        finally:
            self.node.destroy_client(client)

    def wait_ready(self) -> None:
        """Every node in the ROS graph, then every recorder subscription matched (a graph check, not a sleep)."""
        from rsb_common import topics
        self._open_node()
        expected_nodes = {name for name, _ in _commands(self.cfg)}
        recorded = {t.name for t in topics.topic_table(self.cfg.barrel_ids, simulated_radio=not self.cfg.hosts,
                                                           moving_lead=self.cfg.moving_lead)}
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while True:
            self.executor.spin_once(timeout_sec=0.1)
            self.check_children()
            names = {n for n, _ in self.node.get_node_names_and_namespaces()}
            if expected_nodes <= names:
                subs = {t for t, _ in self.node.get_subscriber_names_and_types_by_node("rsb_recorder", "/")}
                if recorded <= subs:
                    break
            if time.monotonic() > deadline:
                raise RunError(f"not ready after {STARTUP_TIMEOUT:.0f} s: missing nodes "
                               f"{sorted(expected_nodes - names)}")
        # The recorder is ready when each of its subscriptions has matched its publisher.
        while not (answer := self._call(READY_SERVICE)).success:
            if time.monotonic() > deadline:
                raise RunError(f"recorder not ready after {STARTUP_TIMEOUT:.0f} s: {answer.message}")
            self.executor.spin_once(timeout_sec=0.1)
        if self.cfg.live_port is not None:
            self._wait_live(deadline)
        self.log(f"[rsb run] all {len(expected_nodes)} nodes up and matched after {time.monotonic() - self.t0:.1f} s; "
                 "starting sim time")

    def _wait_live(self, deadline: float) -> None:
        """The live view's URL, once its server listens (it writes the file then)."""
        url_file = self.cfg.live_url_file
        while not url_file.exists():
            if time.monotonic() > deadline:
                raise RunError(f"the live view did not start within {STARTUP_TIMEOUT:.0f} s")
            self.executor.spin_once(timeout_sec=0.1)
            self.check_children()
        self.result.live_url = url_file.read_text().strip()
        self._write_run_json()
        self.log(f"[rsb run] live view: {self.result.live_url} (Foxglove: Open connection, Foxglove WebSocket; "
                 "layout config/foxglove/rsb.json)")

    def start_sim(self) -> None:
        from rsb_common import topics
        self._call(topics.SIM_START_SERVICE)
        self.t_start = time.monotonic()
        self.clock["wall"] = self.t_start

    def watch(self) -> None:
        """Spin until the run's end in sim time (RunEnd: the duration, or the deployment's end plus a tail, or a cap)."""
        clock, end = self.clock, self.end
        while not end.due(clock["t"]):
            self.executor.spin_once(timeout_sec=0.1)
            self.check_children()
            if time.monotonic() - clock["wall"] > STALL_TIMEOUT:
                raise RunError(f"no /clock for {STALL_TIMEOUT:.0f} s (sim time {clock['t']})")
            doc = self.lead_state["doc"]
            if doc and clock["t"] is not None:
                line = end.on_state(doc["phase"], clock["t"], reason=doc.get("reason", ""))
                if line:
                    self.log(f"[rsb run] {line}")
        self.result.deployment = self.lead_state["doc"]
        self.result.ended_by = end.why()
        self.sim_t = clock["t"]
        if "first" in clock:
            cpu1 = session_cpu_seconds(c.pid for c in self.children)
            t0, wall0 = clock["first"]
            wall = clock["wall"] - wall0
            if wall > 0:
                self.result.cpu = {c.name: (cpu1[c.pid] - self._cpu0[c.pid]) / wall for c in self.children}
                self.result.real_time_factor = (clock["t"] - t0) / wall
        self.log(f"[rsb run] reached {self.sim_t:.2f} s sim time in {time.monotonic() - self.t_start:.1f} s wall "
                 f"({self.result.ended_by}); stopping")
        self.executor.shutdown()
        self.node.destroy_node()

    def stop(self) -> None:
        """Stop the sim, then lead and barrels, then the recorder (which closes the bag); free the domain."""
        import rclpy
        by_name = {c.name: c for c in self.children}
        groups = [["sim_node"], ["lead_node", "barrel_fleet"] + [f"barrel_{i}" for i in self.cfg.barrel_ids],
                  ["rsb_recorder", "rsb_live_view"]]
        for g in groups:
            self.result.endings.update(stop_all([by_name[n] for n in g if n in by_name],
                                                sigint_wait=DRAIN_LIMIT + 10.0 if "rsb_recorder" in g else 5.0))
        self.result.returncodes = {c.name: c.proc.returncode for c in self.children}
        if self.context is not None:
            rclpy.try_shutdown(context=self.context)
        self.lease.release()

    # -- the whole run ---------------------------------------------------------------------------
    def execute(self) -> RunResult:
        """Run every step; raises RunError on failure after stopping every child."""
        previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

        def interrupt(signum, frame):
            # Once the executor spins, only a flag: raised inside rclpy's C take, the exception would come out as
            # "RuntimeError: Unable to convert call argument" instead of an orderly stop.
            if self.executor is None:
                raise Interrupted(f"interrupted by {signal.Signals(signum).name}")
            self.interrupted = signum

        self.lease_domain()
        for s in previous:
            signal.signal(s, interrupt)
        failure = None
        try:
            self.start_children()
            self.wait_ready()
            self.start_sim()
            self.watch()
        except RunError as exc:
            failure = exc
        finally:
            # Ignore further Ctrl-C while stopping: the order matters for a complete bag.
            for s in previous:
                signal.signal(s, signal.SIG_IGN)
            try:
                self.stop()
            finally:
                for s, h in previous.items():
                    signal.signal(s, h)
        result = self.result
        result.wall_s, result.sim_s = time.monotonic() - self.t0, self.sim_t
        if failure is not None:
            raise failure
        from rsb_common.ros_adapter import TEARDOWN_HUNG_RC
        for n, rc in result.returncodes.items():
            if rc == TEARDOWN_HUNG_RC:      # flushed, then its DDS teardown hung: its own bound ended it (SIGALRM)
                result.endings[n] = "teardown bound"
                self.log(f"[rsb run] {n}: its DDS teardown hung after its flush and its own bound ended it "
                         f"(stacks in {n}.log)")
        bad = {n: rc for n, rc in result.returncodes.items() if rc not in (0, None, TEARDOWN_HUNG_RC)}
        if bad:
            by_name = {c.name: c for c in self.children}
            tails = "".join(f"\n--- last lines of {n}.log ---\n{by_name[n].tail()}" for n in bad)
            raise RunError(f"processes ended with errors: {bad}; logs in {self.cfg.log_dir}{tails}")
        return result


def run(cfg: RunConfig, log=print) -> RunResult:
    """Execute a validated run (see Supervisor); raises RunError on failure after stopping every child."""
    return Supervisor(cfg, log).execute()


def format_result(r: RunResult) -> str:
    ended = ", ".join(f"{n}: {how}" for n, how in sorted(r.endings.items()))
    return (f"run:       {r.config.scenario_name} ({r.config.scenario_path.name}), barrels {r.config.barrel_ids}\n"
            f"domain:    {r.domain_id}\n"
            f"sim time:  {r.sim_s:.2f} s in {r.wall_s:.1f} s wall (including start-up and shutdown)\n"
            + (f"real time: {r.real_time_factor:.2f}x while sim time ran; CPU (cores) "
               + ", ".join(f"{n} {c:.2f}" for n, c in sorted(r.cpu.items())) + "\n"
               if r.real_time_factor is not None else "") +
            f"stopped:   {ended}\n"
            f"logs:      {r.config.log_dir}")


def main_run(args) -> int:
    from .bag import format_summary, summarize
    try:
        cfg = preflight(args.scenario, args.bag, args.barrels, args.duration, args.storage, args.rtf,
                        args.domain_id, echo=not args.quiet)
        cfg.idle = bool(getattr(args, "idle", False))
        cfg.stay = bool(getattr(args, "stay", False))
        cfg.planner = getattr(args, "planner", None) or "prioritized"
        cfg.lead_mode = "drive" if getattr(args, "drive", False) else "stop"
        if cfg.lead_mode == "drive" and not cfg.moving_lead:
            raise RunError(f"--drive: {args.scenario} has no lead block (a lead that drives the shoulder)")
        cfg.fleet = bool(getattr(args, "fleet", False))
        cfg.keep_going = bool(getattr(args, "keep_going", False))
        if getattr(args, "live", False):
            cfg.live_port = live_port(args.port)
        if getattr(args, "hosts", None):
            cfg.hosts = load_hosts(args.hosts, cfg.fleet)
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
              + f" after {result.sim_s:.1f} s sim time ({result.ended_by})", file=sys.stderr)
        return 1
    print(f"deployment completed: final fixes within tolerance ({', '.join(f'{k}: {v * 100:.1f} cm' for k, v in dep['final_errors_m'].items())})")
    return 0
