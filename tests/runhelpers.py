"""Helpers of the integration tests: start a run, wait for its run.json, publish until heard, read a bag."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from rosbags.highlevel import AnyReader

from rsbtools.bag import typestore

from conftest import REPO, RSB

SCENARIO = REPO / "scenarios" / "default.yaml"


def wait_for_json(path: Path, proc, timeout=120.0):
    """The run's run.json once it exists (the supervisor writes it atomically: it is complete when it is there)."""
    deadline = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            return None
        time.sleep(0.05)            # polling a path: no file event in the standard library
    return json.loads(path.read_text())


def deploy_then(bag: Path, scenario: Path, *extra, then=("retrieve",), duration: float, then_timeout: float = 300.0):
    """`rsb run --stay` of the scenario; once the supervisor has seen the deployment end done, `rsb lead THEN...` on
    the running graph (retrieve, or advance --shifts K: the Deploy action, to its end), then the operator ends the run
    with SIGINT. Returns (the lead call, the run's stdout, stderr, exit status); AssertionError if the deployment
    failed."""
    import signal

    from conftest import rsb
    proc = subprocess.Popen([sys.executable, str(RSB), "run", str(scenario), "--bag", str(bag), "--duration",
                             str(duration), "--stay", "--quiet", *map(str, extra)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO)
    info = wait_for_json(bag.parent / f"{bag.name}.logs" / "run.json", proc)
    assert info, proc.communicate()
    for line in proc.stdout:         # the supervisor has seen the deployment end
        if "deployment " in line and " at " in line:
            break
    else:
        raise AssertionError(proc.communicate())
    if "deployment done" not in line:
        proc.send_signal(signal.SIGINT)
        raise AssertionError((line, proc.communicate(timeout=120)[1][-3000:]))
    call = rsb("lead", *then, "--domain-id", info["domain_id"], timeout=then_timeout)
    proc.send_signal(signal.SIGINT)  # the goal has ended; the operator ends the run (nothing else to wait for)
    out, err = proc.communicate(timeout=120)
    return call, out, err, proc.returncode


def deploy_then_analyze(tmp_path: Path, scenario: Path, *extra, then=("retrieve",), duration: float,
                        then_timeout: float = 300.0):
    """deploy_then, asserting that the lead's goal ended done and the operator's SIGINT ended the run; then `rsb
    analyze --json` of its bag (printed). Returns (the analysis, the bag)."""
    from conftest import rsb
    bag = tmp_path / "bag"
    call, out, err, rc = deploy_then(bag, scenario, *extra, then=then, duration=duration, then_timeout=then_timeout)
    assert call.returncode == 0 and "result:          done" in call.stdout, (call.stdout, call.stderr[-3000:])
    assert rc == 130 and "interrupted by SIGINT" in err, err[-3000:]
    path = tmp_path / "analysis.json"
    print(rsb("analyze", bag, "--json", path, check=True).stdout)
    return json.loads(path.read_text()), bag


def wait_for_sim_time(domain_id: int, t: float, timeout=60.0) -> float | None:
    """Join a run's domain and wait until its /clock reaches t s of sim time; returns the time heard (None: timeout).
    The caller must have the loopback DDS environment (the ros_domain fixture)."""
    import os
    assert os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE"), "no loopback DDS profile in this process (ros_domain)"
    import rclpy
    from rosgraph_msgs.msg import Clock

    from rsb_common import topics
    from rsb_common.ros_adapter import qos_profile

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        node = rclpy.create_node("sim_time_probe", context=ctx)
        heard = {"t": None}
        node.create_subscription(Clock, topics.CLOCK,
                                 lambda m: heard.__setitem__("t", m.clock.sec + 1e-9 * m.clock.nanosec),
                                 qos_profile("reliable"))
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout
        while (heard["t"] is None or heard["t"] < t) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        node.destroy_node()
        return heard["t"] if heard["t"] is not None and heard["t"] >= t else None
    finally:
        rclpy.try_shutdown(context=ctx)


def start_run(bag: Path, *extra, idle=True, scenario: Path = SCENARIO):
    """`rsb run` of a scenario (default: scenarios/default.yaml); idle: the lead does not deploy (a plumbing run)."""
    return subprocess.Popen([sys.executable, str(RSB), "run", str(scenario), "--bag", str(bag), "--quiet",
                             *(["--idle"] if idle else []), *map(str, extra)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


def publish_until(publish, heard, spin_until, period=0.5, timeout=10.0) -> bool:
    """Call publish() every `period` s until heard() (spin_until(cond, seconds) spins the caller's executor):
    a reader can match a freshly created writer after the writer has matched it, and a volatile reader
    drops what came before. Only for messages whose repeats are harmless (a barrel rejects a duplicate seq)."""
    for _ in range(max(1, round(timeout / period))):
        publish()
        if spin_until(heard, period):
            return True
    return False


def bag_messages(bag, topic_prefix=""):
    with AnyReader([bag], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic.startswith(topic_prefix)]
        for conn, stamp, raw in reader.messages(connections=conns):
            yield conn.topic, stamp, reader.deserialize(raw, conn.msgtype)


def _sim_stamp(msg) -> float | None:
    """A message's sim-time stamp: Clock's clock, a header's stamp, a MarkerArray's first marker's; else None."""
    stamp = getattr(msg, "clock", None) or getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is None and getattr(msg, "markers", None):
        stamp = msg.markers[0].header.stamp
    return None if stamp is None else stamp.sec + stamp.nanosec * 1e-9


def sim_stamps(bag) -> dict:
    """(topic, publisher) -> sim-time stamps of its messages; a message without a stamp of its own (an empty
    MarkerArray) gets the sim time of its receipt: the last /clock the recorder had received (10-ms steps)."""
    import bisect

    from rsb_common import topics
    clock_recv, clock_t, stamps, unstamped = [], [], {}, []
    for topic, recv, msg in bag_messages(bag):
        source = msg.status[0].hardware_id if topic == topics.DIAGNOSTICS else ""    # lead and sim each 1 Hz
        t = _sim_stamp(msg)
        if topic == topics.CLOCK:
            clock_recv.append(recv)
            clock_t.append(t)
        if t is None:
            unstamped.append(((topic, source), recv))
        else:
            stamps.setdefault((topic, source), []).append(t)
    order = sorted(range(len(clock_recv)), key=clock_recv.__getitem__)
    clock_recv, clock_t = [clock_recv[k] for k in order], [clock_t[k] for k in order]
    for key, recv in unstamped:
        k = bisect.bisect_right(clock_recv, recv) - 1
        stamps.setdefault(key, []).append(clock_t[k] if k >= 0 else 0.0)
    return stamps


def log_tails(logs: Path | None, lines: int = 15) -> str:
    """The last lines of every node's log in a run's log folder (for a failure's message)."""
    if logs is None or not Path(logs).is_dir():
        return ""
    return "\n".join(f"--- {f.name}\n" + "\n".join(f.read_text(errors="replace").splitlines()[-lines:])
                     for f in sorted(Path(logs).glob("*.log")))


OPERATOR_WAIT = 300.0   # s wall at most for any one event (identification and planning under load)


class Operator:
    """An rclpy node on the run's domain: the Deploy action client, the latest LeadState and barrel statuses."""

    def __init__(self, domain_id: int, barrels: int, proc=None, logs: Path | None = None):
        """proc, logs: the `rsb run` being watched and its log folder; a wait then ends at once if the run exits,
        with its output, and a long wait (30 s or more) that times out prints every node's log tail to stderr (shown on
        failure)."""
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor

        from rsb_common import topics
        from rsb_common.ros_adapter import qos_profile
        from rsb_msgs.action import Deploy
        from rsb_msgs.msg import BarrelStatus, LeadState

        self.Deploy = Deploy
        self.proc, self.logs = proc, logs
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("deploy_probe", context=self.ctx)
        self.client = ActionClient(self.node, Deploy, topics.LEAD_DEPLOY_ACTION)
        self.state, self.status, self.feedback = None, {}, []
        self.node.create_subscription(LeadState, topics.LEAD_STATE, lambda m: setattr(self, "state", m),
                                      qos_profile("latched"))
        for i in range(1, barrels + 1):
            self.node.create_subscription(BarrelStatus, topics.barrel_topic(i, "status"),
                                          lambda m: self.status.__setitem__(m.barrel_id, m), qos_profile("reliable"))
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def spin_until(self, cond, timeout=OPERATOR_WAIT) -> bool:
        end = time.monotonic() + timeout
        while not cond():
            if self.proc is not None and self.proc.poll() is not None:
                out, err = self.proc.communicate()
                raise AssertionError(f"the run exited with code {self.proc.returncode} while the test waited:\n"
                                     f"{out[-2000:]}\n{err[-3000:]}\n{log_tails(self.logs)}")
            if time.monotonic() > end:
                if self.logs is not None and timeout >= 30.0:       # a long wait: the graph is stuck, say where
                    print(f"Operator: no event within {timeout:.0f} s\n{log_tails(self.logs)}", file=sys.stderr)
                return False
            self.ex.spin_once(timeout_sec=0.05)
        return True

    def send(self, goal):
        fut = self.client.send_goal_async(goal, feedback_callback=lambda m: self.feedback.append(m.feedback))
        assert self.spin_until(fut.done, 60.0), "no answer to the goal request"
        return fut.result()

    def result(self, handle):
        fut = handle.get_result_async()
        assert self.spin_until(fut.done), "no result"
        return fut.result()

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def report(fault: str, expected: str, reaction_s: float, moved_m: float, collisions: int, ok: bool) -> None:
    """One row of the reliability table, printed for `scripts/rsb reliability` (pytest -s)."""
    print("RELIABILITY " + json.dumps({"fault": fault, "expected": expected, "reaction_s": reaction_s,
                                       "moved_m": moved_m, "collisions": collisions, "ok": bool(ok)}), flush=True)
