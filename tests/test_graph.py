"""Integration: `rsb run` starts the real multi-process graph; the bag, the DDS sockets, the shutdown and playback are checked."""
from __future__ import annotations

import math
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from rsb_common import integrity, topics
from rsb_common.scenario import load_scenario
from rsbtools.bag import summarize
from rsbtools.netcheck import bound_sockets, interface_counters

from conftest import REPO, RSB, pids_alive, rsb
from runhelpers import SCENARIO, bag_messages, sim_stamps, start_run, wait_for_json

BARRELS = 3
DURATION = 4.0
STEADY_FROM = 1.0      # s of sim time: rates are measured from here on

pytestmark = pytest.mark.graph


class RunWatcher(threading.Thread):
    """Samples the sockets of every process of a run while it is going."""

    def __init__(self, log_dir: Path, proc):
        super().__init__(daemon=True)
        self.log_dir, self.proc = log_dir, proc
        self.run_info, self.sockets, self.samples = None, [], 0

    def run(self):
        self.run_info = wait_for_json(self.log_dir / "run.json", self.proc)
        if not self.run_info:
            return
        pids = list(self.run_info["pids"].values()) + [self.run_info["supervisor_pid"]]
        while self.proc.poll() is None:
            self.sockets += bound_sockets(pids_alive(pids))
            self.samples += 1
            time.sleep(0.25)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    bag = tmp_path_factory.mktemp("run") / "bag"
    counters_before = interface_counters()
    proc = start_run(bag, "--barrels", BARRELS, "--duration", DURATION, idle=False)   # the lead deploys
    watcher = RunWatcher(bag.parent / "bag.logs", proc)
    watcher.start()
    out, err = proc.communicate(timeout=300)
    watcher.join(timeout=10)
    return {"bag": bag, "rc": proc.returncode, "out": out, "err": err, "watcher": watcher,
            "counters": (counters_before, interface_counters())}


def test_run_succeeds_and_prints_summary(recorded):
    """A 4-s run ends in order with a complete bag; the deployment (still identifying) is not completed, so
    `rsb run` exits 1 and says so."""
    assert recorded["rc"] == 1, recorded["err"][-3000:]
    assert "deployment not completed: identify" in recorded["err"], recorded["err"][-3000:]
    out = recorded["out"]
    assert f"sim time:  {DURATION:.2f} s" in out or "sim time:  4.0" in out, out
    assert f"topics:    {12 + 7 * BARRELS}" in out
    for name in ("sim_node", "lead_node", "rsb_recorder", "barrel_1", f"barrel_{BARRELS}"):
        assert f"{name}: SIGINT" in out or f"{name}: exited" in out


def test_every_topic_recorded_at_its_rate(recorded):
    """Every topic of the table is in the bag with its type; each periodic one at its nominal rate within 1 %,
    measured exactly: (messages - 1) over the span of their sim-time stamps (a timer's stamps are its periods), from
    STEADY_FROM s of sim time on. Before that the lead may still be starting: the simulator starts once every reader
    has matched, which on a loaded machine precedes the lead's first spin by up to 0.64 s (measured with a busy loop
    on one of the two cores), so its first heartbeats and fixes come later."""
    s = summarize(recorded["bag"])
    table = {t.name: t for t in topics.topic_table(range(1, BARRELS + 1))}
    got = {t.name: t for t in s["topics"]}
    assert set(got) == set(table)
    stamps = sim_stamps(recorded["bag"])
    for name, spec in table.items():
        t = got[name]
        assert t.type == spec.type, name
        if spec.nominal_hz is None:
            continue                       # event driven (none happen in this run)
        if spec.nominal_hz < 1.0:
            assert t.count >= 1, name      # one command per 5 s period, the first right after start
            continue
        rate = 0.0
        for (topic, source), st in stamps.items():
            if topic != name:
                continue
            st = sorted(t for t in st if t >= STEADY_FROM)
            rate += (len(st) - 1) / (st[-1] - st[0])
            assert st[-1] - st[0] >= DURATION - STEADY_FROM - 1.1, (name, source, st[0], st[-1])   # to the end
        if name.endswith("/status"):       # 2 Hz, and once more on every accepted or rejected command
            assert rate >= spec.nominal_hz * 0.99, (name, rate)
            continue
        per_source = {src: st for (topic, src), st in stamps.items() if topic == name}
        for source, st in per_source.items():     # the nominal rate is the sum over the topic's publishers
            st = sorted(t for t in st if t >= STEADY_FROM)
            periods = (st[-1] - st[0]) * spec.nominal_hz / len(per_source)
            # one message per period between the first and the last: none missing or doubled (exact, whatever the
            # stamps' jitter below half a period)
            assert len(st) - 1 == round(periods), (name, source, len(st) - 1, periods)
        if spec.nominal_hz * (DURATION - STEADY_FROM) >= 100:   # enough periods for 1 % to be measurable
            assert rate == pytest.approx(spec.nominal_hz, rel=0.01), (name, rate)
    assert s["duration_s"] == pytest.approx(DURATION, abs=0.3)
    scans = set(stamps[(topics.SCAN, "")])
    assert set(stamps[(topics.LEAD_FIXES, "")]) <= scans         # a fix array per scan, stamped with the scan's
    assert len(stamps[(topics.LEAD_FIXES, "")]) == len(set(stamps[(topics.LEAD_FIXES, "")]))


def test_custom_messages_decode_and_make_sense(recorded):
    """Every radio message is intact and authentic under the run's own key (fresh, mode 0600, beside the bag);
    one lead session throughout; commands name the boot id their barrel reports."""
    bag = recorded["bag"]
    key_file = bag.parent / "bag.logs" / "radio.key"
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    key = integrity.load_key(key_file)
    counters, acked, sessions, boots, named = [], {}, set(), {}, {}
    for topic, _, msg in bag_messages(bag):
        if topic == topics.HEARTBEAT:
            assert integrity.heartbeat_intact(msg) and integrity.heartbeat_authentic(msg, key) and msg.run_enable
            counters.append(msg.counter)
            sessions.add(msg.session)
        elif topic.endswith("/command"):
            assert integrity.command_intact(msg) and integrity.command_authentic(msg, key)
            assert topic.removeprefix(topics.RADIO_PREFIX) == topics.barrel_topic(msg.barrel_id, "command")
            assert msg.seq >= 1
            sessions.add(msg.session)
            named.setdefault(msg.barrel_id, set()).add(msg.barrel_boot)
        elif topic.endswith("/status"):
            assert topic == topics.barrel_topic(msg.barrel_id, "status")
            assert integrity.status_authentic(msg, key)
            assert msg.auth_rejected == msg.commands_rejected == msg.heartbeats_rejected == 0
            boots.setdefault(msg.barrel_id, set()).add(msg.boot_id)
            assert msg.fault_flags == 0, (topic, msg.fault_flags)
            acked[msg.barrel_id] = max(acked.get(msg.barrel_id, 0), msg.last_accepted_seq)
        elif topic.endswith("/wheel_state"):
            assert topic == topics.barrel_topic(msg.barrel_id, "wheel_state")
            assert msg.counts_per_revolution > 0
        elif topic.endswith("/wheel_cmd"):
            assert -15 <= msg.left <= 15 and -15 <= msg.right <= 15
    assert counters == sorted(counters) and len(set(counters)) == len(counters) > 30
    assert len(sessions) == 1 and 0 not in sessions
    assert all(len(b) == 1 for b in boots.values()) and all(named[i] <= boots[i] for i in named), (named, boots)
    assert acked[1] == 1                                     # barrel 1 acknowledged its identification nudge
    assert all(acked[i] <= 1 for i in acked)                 # one barrel at a time


def test_barrels_move_only_as_commanded(recorded):
    """Identification nudges one barrel at a time 0.15 m straight ahead; the others stay where the scenario put
    them; ground truth lists barrels in ascending id order."""
    sc = load_scenario(SCENARIO).with_barrel_count(BARRELS)
    nudged = set()
    for _, _, msg in bag_messages(recorded["bag"], topics.RADIO_PREFIX):
        assert msg.relative and msg.mode == msg.MODE_MOVE and msg.waypoint.x == pytest.approx(0.15)
        nudged.add(msg.barrel_id)
    assert 1 in nudged
    last = None
    for _, _, msg in bag_messages(recorded["bag"], topics.GROUND_TRUTH):
        last = msg
    assert last is not None and len(last.poses) == BARRELS and last.header.frame_id == "map"
    for b, pose in zip(sorted(sc.barrels, key=lambda b: b.id), last.poses, strict=False):
        moved = math.hypot(pose.position.x - b.pose[0], pose.position.y - b.pose[1])
        assert moved < (0.2 if b.id in nudged else 0.005), (b.id, moved)


def test_bag_carries_our_type_definitions(recorded):
    """The bag stores the .msg definitions, so standard tools decode rsb_msgs without our code."""
    with AnyReader([recorded["bag"]]) as reader:        # no typestore given: definitions from the bag
        conn = next(c for c in reader.connections if c.msgtype == "rsb_msgs/msg/BarrelCommand")
        assert "crc32" in conn.msgdef.data and "PlanarPose" in conn.msgdef.data
        _, _, raw = next(reader.messages(connections=[conn]))
        assert reader.deserialize(raw, conn.msgtype).barrel_id in range(1, BARRELS + 1)
    meta = (recorded["bag"] / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta


def test_dds_sockets_bound_to_loopback_only(recorded):
    w = recorded["watcher"]
    assert w.run_info is not None and w.samples >= 3, "the run was not sampled"
    procs = {s.pid for s in w.sockets}
    assert len(procs) == BARRELS + 4, procs       # recorder, lead, sim, barrels and the supervisor
    off_loopback = [s for s in w.sockets if not s.loopback]
    assert not off_loopback, off_loopback


def test_no_process_left_behind(recorded):
    pids = list(recorded["watcher"].run_info["pids"].values())
    assert pids_alive(pids) == []
    leftover = subprocess.run(["pgrep", "-f", str(recorded["bag"])], capture_output=True, text=True).stdout
    assert leftover.strip() == ""


def test_info_lists_every_topic(recorded):
    proc = rsb("info", recorded["bag"], check=True)
    for t in topics.topic_table(range(1, BARRELS + 1)):
        assert t.name in proc.stdout and t.type in proc.stdout
    assert "duration:" in proc.stdout and "storage:   mcap" in proc.stdout


def test_playback_republishes_with_original_timing(recorded, rclpy_context, ros_domain):
    """`rsb play --rate 2` on our domain: every heartbeat arrives, spaced at half the recorded intervals."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from rsb_common.ros_adapter import qos_profile
    from rsb_msgs.msg import BarrelCommand, Heartbeat

    node = rclpy.create_node("playback_probe", context=rclpy_context)
    got = {"hb": [], "cmd": 0}
    node.create_subscription(Heartbeat, topics.HEARTBEAT, lambda m: got["hb"].append((time.monotonic(), m.counter)),
                             qos_profile("heartbeat", depth=100))
    node.create_subscription(BarrelCommand, topics.barrel_topic(1, "command"),
                             lambda m: got.__setitem__("cmd", got["cmd"] + 1), qos_profile("reliable"))
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    player = subprocess.Popen([sys.executable, str(RSB), "play", str(recorded["bag"]), "--rate", "2",
                               "--domain-id", str(ros_domain), "--wait-for", topics.HEARTBEAT,
                               "--wait-for", topics.barrel_topic(1, "command")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=REPO)
    while player.poll() is None:
        ex.spin_once(timeout_sec=0.05)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    out, err = player.communicate()
    assert player.returncode == 0, err
    recorded_hb = [m.counter for t, _, m in bag_messages(recorded["bag"], topics.HEARTBEAT)]
    assert [c for _, c in got["hb"]] == recorded_hb
    assert got["cmd"] >= 1
    span = got["hb"][-1][0] - got["hb"][0][0]
    logged = [t for _, t, _ in bag_messages(recorded["bag"], topics.HEARTBEAT)]     # the times play replays
    assert span == pytest.approx((logged[-1] - logged[0]) * 1e-9 / 2, rel=0.2), (span, logged[0], logged[-1])
    node.destroy_node()
