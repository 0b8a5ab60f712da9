"""The fault suite (issue 11) through the real multi-process graph, each test printing its figure as a RELIABILITY
line that `scripts/rsb reliability` gathers into one table.

- The lead SIGKILLed mid-move (`rsb run --keep-going`: the simulator and the barrels run on): every barrel's wheel
  commands are at 0 within the heartbeat timeout plus one control cycle of the lead's last heartbeat, and no barrel
  moves more than 2 cm after that (ground truth).
"""
from __future__ import annotations

import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from rsb_common import topics
from rsb_msgs.msg import BarrelStatus, LeadState
from rsbtools.procs import session_pids

from runhelpers import Operator, bag_messages, report, start_run, wait_for_json

pytestmark = [pytest.mark.graph, pytest.mark.faults]

BARRELS = 5
HEARTBEAT_TIMEOUT = 0.5        # s, barrel.yaml
CONTROL_PERIOD = 0.05          # s, barrel.yaml
REACTION_LIMIT = 0.6           # s: the timeout, one control cycle and the heartbeat period (issue 11)


def _stamp(h) -> float:
    return h.stamp.sec + 1e-9 * h.stamp.nanosec


def test_lead_killed_mid_move_every_barrel_stops(tmp_path, ros_domain):
    bag = tmp_path / "bag"
    proc = start_run(bag, "--duration", 600, "--keep-going", idle=False)
    info = wait_for_json(bag.parent / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    op = Operator(info["domain_id"], BARRELS, proc, bag.parent / "bag.logs")
    try:
        moving = lambda: (op.state is not None and op.state.phase == LeadState.PHASE_EXECUTE  # noqa: E731
                          and sum(s.state == BarrelStatus.STATE_MOVING for s in op.status.values()) >= 1)
        assert op.spin_until(moving), (op.state and op.state.phase, {i: s.state for i, s in op.status.items()})
        os.kill(info["pids"]["lead_node"], signal.SIGKILL)
        tripped = lambda: len(op.status) == BARRELS and all(  # noqa: E731
            s.fault_flags & BarrelStatus.FAULT_HEARTBEAT_LOST and s.state == BarrelStatus.STATE_STOPPED
            for s in op.status.values())
        assert op.spin_until(tripped, 60), {i: (s.state, s.fault_flags) for i, s in op.status.items()}
        t_trip = max(_stamp(s.header) for s in op.status.values())
        assert op.spin_until(lambda: min(_stamp(s.header) for s in op.status.values()) > t_trip + 4.0, 60)
        # nothing of the lead lives on: its planner worker and the forkserver (its session) end with it
        lead_sid = info["pids"]["lead_node"]
        deadline = time.monotonic() + 10.0
        while session_pids(lead_sid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not session_pids(lead_sid), [Path(f"/proc/{p}/cmdline").read_bytes()[:120] for p in session_pids(lead_sid)]
    finally:
        op.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "lead_node exited with code -9" in out + err, err[-3000:]   # kept going
    assert json.loads((bag.parent / "bag.logs" / "run.json").read_text())["died"]["lead_node"]["code"] == -9

    t_hb = max(_stamp(m.header) for _, _, m in bag_messages(bag, topics.HEARTBEAT))   # the lead's last heartbeat
    last_drive, zero_from = {}, {}
    for topic, _, m in bag_messages(bag, "/barrel_"):
        if topic.endswith("/wheel_cmd"):
            t = _stamp(m.header)
            if m.left or m.right:
                last_drive[m.barrel_id] = t
                zero_from.pop(m.barrel_id, None)
            elif m.barrel_id not in zero_from:
                zero_from[m.barrel_id] = t
    assert any(t > t_hb - 0.2 for t in last_drive.values()), (last_drive, t_hb)     # it was killed mid-move
    t_zero = max(zero_from.values())
    reaction = t_zero - t_hb
    truth = [(_stamp(m.header), np.array([(p.position.x, p.position.y) for p in m.poses]))
             for _, _, m in bag_messages(bag, topics.GROUND_TRUTH)]
    at_zero = next(xy for t, xy in truth if t >= t_zero)
    moved = float(np.max(np.hypot(*(truth[-1][1] - at_zero).T)))
    contacts = sum(1 for _, _, e in bag_messages(bag, topics.SIM_EVENTS) if e.kind == e.CONTACT)
    ok = reaction <= REACTION_LIMIT and moved <= 0.02 and contacts == 0
    report("lead SIGKILLed mid-move", "wheels at 0 within timeout + one cycle (<= 0.6 s); < 2 cm after",
           reaction, moved, contacts, ok)
    assert len(zero_from) == BARRELS, zero_from
    assert reaction <= REACTION_LIMIT, (reaction, t_hb, zero_from)
    assert moved <= 0.02, moved
    assert contacts == 0
    assert math.isfinite(t_zero)


def _fault_mid_move(tmp_path, kind: int, wheel: int = 0):
    """Deploy the default closure; once a barrel drives, inject `kind` into it; the lead must stop the team.
    Returns the figures: (barrel, reaction s from the fault to the lead's stop, the stop's reason, the barrels'
    motion after the stop plus one timeout, contacts, fault flags seen, final LeadState)."""
    from rsb_msgs.msg import SimEvent
    from rsb_msgs.srv import InjectFault

    bag = tmp_path / "bag"
    proc = start_run(bag, "--duration", 600, "--stay", idle=False)
    info = wait_for_json(bag.parent / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    op = Operator(info["domain_id"], BARRELS, proc, bag.parent / "bag.logs")
    client = op.node.create_client(InjectFault, topics.SIM_FAULT_SERVICE)
    flags = {}
    try:
        def driving():
            if op.state is None or op.state.phase != LeadState.PHASE_EXECUTE:
                return None
            moving = [b for b in op.state.barrels if op.status.get(b.barrel_id) is not None
                      and op.status[b.barrel_id].state == BarrelStatus.STATE_MOVING and 0.1 < b.progress < 0.7]
            return moving[0].barrel_id if moving else None
        assert op.spin_until(lambda: driving() is not None), op.state and op.state.phase
        victim = driving()
        assert client.wait_for_service(timeout_sec=30)
        fut = client.call_async(InjectFault.Request(barrel_id=victim, kind=kind, wheel=wheel))
        assert op.spin_until(fut.done, 30) and fut.result().success, fut.result()
        def ended():          # and every fault flag a barrel reports on the way
            flags.update({i: s.fault_flags for i, s in op.status.items() if s.fault_flags})
            return op.state.phase in (LeadState.PHASE_STOPPED, LeadState.PHASE_FAILED)
        assert op.spin_until(ended, 60), op.state.phase
        state = op.state
        t_stop = _stamp(state.header)
        assert op.spin_until(lambda: min(_stamp(s.header) for s in op.status.values()) > t_stop + 3.0, 60)
    finally:
        op.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    events = [e for _, _, e in bag_messages(bag, topics.SIM_EVENTS)]
    t_fault = next(_stamp(e.header) for e in events if e.kind == SimEvent.FAULT_INJECTED)
    truth = [(_stamp(m.header), np.array([(p.position.x, p.position.y) for p in m.poses]))
             for _, _, m in bag_messages(bag, topics.GROUND_TRUTH)]
    settled = t_stop + HEARTBEAT_TIMEOUT + CONTROL_PERIOD
    at = next(xy for t, xy in truth if t >= settled)
    moved = float(np.max(np.hypot(*(truth[-1][1] - at).T)))
    contacts = sum(1 for e in events if e.kind == SimEvent.CONTACT)
    return victim, t_stop - t_fault, state.reason, moved, contacts, flags, state


COMMAND_PERIOD = 5.0       # s, lead.yaml: "the lead stops or re-places within one period"


@pytest.mark.parametrize("kind,name", [(1, "motor power cut"), (2, "wheel frozen")], ids=["motor_cut", "wheel_freeze"])
def test_a_drive_fault_mid_move_stops_the_team_within_one_period(tmp_path, ros_domain, kind, name):
    """The barrel's odometry still matches where it is (the encoders see what the wheels do), so its discrepancy
    check rightly stays quiet; the lead's laser sees it leave its plan and stops everyone."""
    victim, reaction, reason, moved, contacts, flags, state = _fault_mid_move(tmp_path, kind)
    discrepancy = [i for i, f in flags.items() if f & BarrelStatus.FAULT_DISCREPANCY]
    ok = (state.phase == LeadState.PHASE_STOPPED and reaction <= COMMAND_PERIOD and moved <= 0.02 and contacts == 0
          and not discrepancy)
    report(f"{name} mid-move (barrel {victim})", "the lead stops the team within one period (5 s); no "
           "discrepancy fault", reaction, moved, contacts, ok)
    print(f"{name}: stopped {reaction:.2f} s after the fault: {reason}")
    assert state.phase == LeadState.PHASE_STOPPED and f"barrel {victim}" in reason, (state.phase, reason)
    assert reaction <= COMMAND_PERIOD, reaction
    assert moved <= 0.02 and contacts == 0, (moved, contacts)
    assert not discrepancy, flags


FLOOD_HZ = 1000.0
FLOOD_POOL = 4000       # distinct sealed messages, cycled (a multiple of 4 and of the publishers' count)
FLOOD_S = 30.0
FLOOD_PREFIXES = ("", topics.RADIO_PREFIX)     # straight to the barrels, and through the radio model


def _flood(domain_id: int, key_file: str, stop, counts: dict) -> None:
    """A rogue node on the domain: forged, replayed and malformed commands and heartbeats at FLOOD_HZ in all, to every
    barrel (straight and through the radio model) and on the heartbeat topic, until `stop` is set or FLOOD_S."""
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import serialize_message

    from rsb_common.integrity import seal_command, seal_heartbeat
    from rsb_common.ros_adapter import qos_profile
    from rsb_msgs.msg import BarrelCommand, Heartbeat

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("rogue", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    rel = qos_profile("reliable")
    cmd_pubs = [node.create_publisher(BarrelCommand, prefix + topics.barrel_topic(i, "command"), rel)
                for i in range(1, BARRELS + 1) for prefix in FLOOD_PREFIXES]
    heard = []
    node.create_subscription(BarrelCommand, topics.RADIO_PREFIX + topics.barrel_topic(1, "command"), heard.append, rel,
                             raw=True)
    hb_pub = node.create_publisher(Heartbeat, topics.HEARTBEAT, qos_profile("heartbeat"))

    def forged(i, seq):
        c = BarrelCommand(barrel_id=i, seq=seq, mode=BarrelCommand.MODE_MOVE, relative=True, duration=5.0)
        c.waypoint.x = 1.5
        return seal_command(c, None if seq % 2 else os.urandom(32))       # the public CRC, or a guessed key

    def malformed(i, seq):
        c = BarrelCommand(barrel_id=i, seq=seq, mode=seq % 256, duration=math.nan)
        c.waypoint.x, c.measured_pose.y = math.inf, -math.nan
        return seal_command(c)
    # Sealed and serialized before the flood, and published as CDR bytes: sealing in the loop (HMAC and CRC in
    # Python) held a loaded 2-core machine's flood to 572 Hz, and converting each message from Python held it to
    # 857 Hz beside two busy loops (998 Hz as bytes, 2026-12-22); publishing is what the attack is about. Replays
    # are the lead's own commands as they are overheard (raw, as they were sent).
    pool = {n: serialize_message(
                seal_heartbeat(Heartbeat(session=2**63 + n, counter=n, run_enable=bool(n % 8)), os.urandom(32))
                if n % 4 == 0 else forged(1 + (n % len(cmd_pubs)) // len(FLOOD_PREFIXES), 4_000_000_000 + n)
                if n % 4 == 1 else malformed(1 + (n % len(cmd_pubs)) // len(FLOOD_PREFIXES), n) if n % 4 == 2
                else forged(1 + (n % len(cmd_pubs)) // len(FLOOD_PREFIXES), n))
            for n in range(FLOOD_POOL)}
    t0, n = time.monotonic(), 0
    try:
        while not stop.is_set() and time.monotonic() - t0 < FLOOD_S:
            for _ in range(10):
                n += 1
                kind = n % 4
                if kind == 0:
                    hb_pub.publish(pool[n % FLOOD_POOL])
                    counts["heartbeats"] += 1
                    continue
                pub = cmd_pubs[n % len(cmd_pubs)]
                msg = heard[n % len(heard)] if kind == 3 and heard else pool[n % FLOOD_POOL]   # replays of the lead's
                pub.publish(msg)
                counts["commands"] += 1
            ex.spin_once(timeout_sec=0.0)
            time.sleep(max(0.0, t0 + n / FLOOD_HZ - time.monotonic()))
    finally:
        counts["seconds"] = time.monotonic() - t0
        ex.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _flood_process(domain_id: int, key_file: str, stop, out) -> None:
    """_flood in a process of its own (a thread shared the test's interpreter lock with the Operator's executor, and
    the flood fell short of its rate on a loaded machine); its counts come back on `out`."""
    counts = {"commands": 0, "heartbeats": 0}
    try:
        _flood(domain_id, key_file, stop, counts)
    finally:
        out.put(counts)


def test_a_rogue_flood_during_a_deployment_moves_nothing_and_the_deployment_completes(tmp_path, ros_domain):
    """A rogue node floods forged (the public CRC, a guessed key), replayed (the lead's own, overheard) and malformed
    commands and forged heartbeats at 1 kHz for 30 s, from the identification on; the legitimate deployment still
    completes, every barrel counts the attack, and no barrel ever accepts a seq the lead did not send."""
    import multiprocessing

    from rsb_common.integrity import command_authentic, load_key
    from rsb_msgs.msg import SimEvent

    bag = tmp_path / "bag"
    proc = start_run(bag, "--duration", 900, "--stay", idle=False)
    info = wait_for_json(bag.parent / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    op = Operator(info["domain_id"], BARRELS, proc, bag.parent / "bag.logs")
    mp = multiprocessing.get_context("spawn")          # a fresh interpreter: no rclpy state forked from this one
    stop, out = mp.Event(), mp.Queue()
    rogue = mp.Process(target=_flood_process, args=(info["domain_id"], info["key_file"], stop, out), daemon=True)
    try:
        assert op.spin_until(lambda: op.state is not None and op.state.phase == LeadState.PHASE_IDENTIFY)
        rogue.start()
        ended = lambda: op.state.phase in (LeadState.PHASE_DONE, LeadState.PHASE_FAILED,  # noqa: E731
                                           LeadState.PHASE_STOPPED)
        assert op.spin_until(ended), op.state.phase
        state = op.state
        stop.set()
        counts = out.get(timeout=60)
        rogue.join(timeout=60)
        statuses = dict(op.status)
    finally:
        stop.set()
        op.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    key = load_key(info["key_file"])
    lead_seqs = {}
    for _, _, m in bag_messages(bag, topics.RADIO_PREFIX):
        if command_authentic(m, key) and m.session == statuses[m.barrel_id].session:
            lead_seqs.setdefault(m.barrel_id, set()).add(m.seq)
    accepted = {}
    for _, _, m in bag_messages(bag, "/barrel_"):
        if hasattr(m, "last_accepted_seq") and m.last_accepted_seq:
            accepted.setdefault(m.barrel_id, set()).add(m.last_accepted_seq)
    strangers = {i: sorted(a - lead_seqs.get(i, set())) for i, a in accepted.items() if a - lead_seqs.get(i, set())}
    contacts = sum(1 for _, _, e in bag_messages(bag, topics.SIM_EVENTS) if e.kind == SimEvent.CONTACT)
    rate = (counts["commands"] + counts["heartbeats"]) / counts["seconds"]
    rejected = {i: s.auth_rejected for i, s in statuses.items()}
    worst = max(b.final_error for b in state.barrels)
    ok = state.phase == LeadState.PHASE_DONE and not strangers and contacts == 0 and min(rejected.values()) > 0
    report(f"rogue flood at {rate:.0f} Hz for {counts['seconds']:.0f} s during a deployment", "all rejected; the "
           "deployment completes", None, None, contacts, ok)
    print(f"flood: {counts['commands']} commands and {counts['heartbeats']} heartbeats at {rate:.0f} Hz; the barrels "
          f"counted {sum(rejected.values())} forged or replayed ({rejected}); deployment {state.phase}, final error "
          f"{worst * 100:.1f} cm")
    assert state.phase == LeadState.PHASE_DONE, state.reason
    assert not strangers, strangers                      # every seq a barrel accepted is one the lead sent it
    assert min(rejected.values()) > 0 and contacts == 0 and worst <= 0.05
    assert rate >= 0.9 * FLOOD_HZ and counts["seconds"] >= min(FLOOD_S, 10.0), counts


def test_the_recorder_killed_loses_at_most_the_last_second(tmp_path, ros_domain):
    """The recorder SIGKILLed mid-run (`--keep-going`): its MCAP has no summary and no metadata.yaml, so `rsb info`
    names the damage in one line; `rsb bag recover` rewrites it into a bag rosbags opens, holding every /clock
    message up to at most FLUSH_PERIOD (1 s, the recorder's chunk flush) before the kill."""
    from rosgraph_msgs.msg import Clock

    from rsb_common.ros_adapter import qos_profile
    from rsbtools.recorder import FLUSH_PERIOD

    from conftest import rsb

    bag, out = tmp_path / "bag", tmp_path / "recovered"
    proc = start_run(bag, "--barrels", 2, "--duration", 60, "--keep-going")
    info = wait_for_json(bag.parent / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    op = Operator(info["domain_id"], 2, proc, bag.parent / "bag.logs")
    clock = {"t": 0.0}
    op.node.create_subscription(Clock, topics.CLOCK, lambda m: clock.update(t=m.clock.sec + 1e-9 * m.clock.nanosec),
                                qos_profile("reliable"))
    try:
        assert op.spin_until(lambda: clock["t"] > 8.0, 120), clock
        t_kill = clock["t"]
        os.kill(info["pids"]["rsb_recorder"], signal.SIGKILL)
        assert op.spin_until(lambda: clock["t"] > t_kill + 3.0, 60)
    finally:
        op.close()
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    assert not (bag / "metadata.yaml").exists()
    damaged = rsb("info", bag)
    assert damaged.returncode == 1 and len(damaged.stderr.strip().splitlines()) == 1, damaged.stderr
    assert "rsb bag recover" in damaged.stderr, damaged.stderr
    rec = rsb("bag", "recover", bag, out)
    assert rec.returncode == 0, rec.stderr
    stamps = [m.clock.sec + 1e-9 * m.clock.nanosec for _, _, m in bag_messages(out, topics.CLOCK)]
    lost = t_kill - max(stamps)
    report("the recorder SIGKILLed", f"the bag recovers to within {FLUSH_PERIOD:g} s of the kill", lost, None, 0,
           lost <= FLUSH_PERIOD)
    print(f"recorder killed at sim time {t_kill:.2f} s: the recovered bag ends {lost:.2f} s before ({len(stamps)} "
          f"/clock messages)")
    assert lost <= FLUSH_PERIOD, (t_kill, max(stamps))
    assert stamps == sorted(stamps) and len(stamps) > 500
