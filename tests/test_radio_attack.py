"""A standing formation through the real graph (`rsb run --stay`, five barrels, the default closure), attacked and
struck.

1. Issue 11's attack: a stranger on the DDS domain sends barrel 1 a relative MOVE 1.5 m ahead with seq 4 000 000 000,
   sealed with the public CRC and otherwise exact (the session and boot id read off the air); replays the lead's own
   recorded commands; and sends a forged heartbeat pair (run-enable off, then on). No barrel moves, each rejection is
   counted by barrel 1 and in the lead's /diagnostics, and the lead then still commands barrel 1: a new goal moves
   it 0.3 m.
2. The formation guard: the simulator displaces a placed barrel 1 m (a car strike). The lead reports it displaced in
   /lead/state and /diagnostics (ERROR) at the next scan, re-places it, and the closure stands again."""
from __future__ import annotations

import copy
import json
import math
import os
import signal

import numpy as np
import pytest

from rsb_common import topics
from rsb_msgs.msg import BarrelCommand, BarrelProgress, BarrelStatus, LeadState, SimEvent
from rsb_msgs.srv import InjectFault

from runhelpers import Operator, report, start_run, wait_for_json

pytestmark = [pytest.mark.graph, pytest.mark.faults]

BARRELS = 5
FORGED_SEQ = 4_000_000_000


@pytest.fixture(scope="module")
def formation(tmp_path_factory, ros_domain):
    """The run with its formation standing: the operator's node, ground truth, overheard commands, /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray

    from rsb_common.ros_adapter import qos_profile

    bag = tmp_path_factory.mktemp("formation") / "bag"
    proc = start_run(bag, "--duration", 900, "--stay", "--keep-going", idle=False)
    info = wait_for_json(bag.parent / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    op = Operator(info["domain_id"], BARRELS, proc, bag.parent / "bag.logs")
    node, rel = op.node, qos_profile("reliable")
    truth, overheard, diag, events, levels = {}, [], {}, [], {}
    node.create_subscription(PoseArray, topics.GROUND_TRUTH, lambda m: truth.update(
        poses=np.array([(p.position.x, p.position.y) for p in m.poses])), rel)
    heard = {i: [] for i in range(1, BARRELS + 1)}                # the lead's commands, as a sniffer hears them
    for i in heard:
        node.create_subscription(BarrelCommand, topics.RADIO_PREFIX + topics.barrel_topic(i, "command"),
                                 heard[i].append, rel)
    overheard = heard[1]
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda d: diag.update(
        {st.name: {kv.key: kv.value for kv in st.values} for st in d.status},
        stamp=d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec) if any(st.name == "lead" for st in d.status)
        else None, qos_profile("reliable", depth=100))
    node.create_subscription(SimEvent, topics.SIM_EVENTS, events.append, qos_profile("events"))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda d: levels.update(
        {st.name: (st.level, st.message, d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec) for st in d.status}),
        qos_profile("reliable", depth=100))
    phase = lambda: op.state.phase if op.state is not None else None  # noqa: E731
    try:
        assert op.spin_until(lambda: phase() in (LeadState.PHASE_DONE, LeadState.PHASE_FAILED)), phase()
        assert phase() == LeadState.PHASE_DONE, op.state.reason
        yield {"op": op, "truth": truth, "overheard": overheard, "diag": diag, "events": events, "info": info,
               "levels": levels, "heard": heard, "bag": bag}
    finally:
        op.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]        # interrupted by the test, after which it stopped every node


def _now(op) -> float:
    return op.state.header.stamp.sec + 1e-9 * op.state.header.stamp.nanosec


def _wait_lead_quiet(op, diag, barrel_id: int) -> None:
    """Until the lead's newest command to this barrel is acknowledged, as a /diagnostics published after now says:
    nothing is pending to it (a pending one would be retransmitted)."""
    t, name = _now(op), f"barrel_{barrel_id}"
    assert op.spin_until(lambda: diag.get("stamp", 0) > t + 0.5 and diag[name]["seq"] == diag[name]["acked_seq"]
                         == str(op.status[barrel_id].last_accepted_seq), 30), diag.get(name)


def _move_by_goal(op, truth, barrel_id: int, step: float = 0.3):
    """A Deploy goal that keeps every barrel where it stands but moves one `step` m away from its nearest
    neighbour; returns (the result, its target, its ground truth before)."""
    from rsb_msgs.msg import PlanarPose
    fixes = {b.barrel_id: (b.fix.x, b.fix.y) for b in op.state.barrels}
    k = sorted(fixes).index(barrel_id)
    before = truth["poses"][k].copy()
    here = np.array(fixes[barrel_id])
    nearest = min((np.array(p) for i, p in fixes.items() if i != barrel_id), key=lambda p: np.hypot(*(p - here)))
    away = (here - nearest) / np.hypot(*(here - nearest))
    target = here + step * away
    goal = op.Deploy.Goal(kind=op.Deploy.Goal.KIND_TARGETS, target_ids=list(fixes),
                          targets=[PlanarPose(x=float(t[0]), y=float(t[1])) for t in
                                   (target if i == barrel_id else fixes[i] for i in fixes)])
    h = op.send(goal)
    assert h.accepted
    return op.result(h).result, target, before


def test_forged_and_replayed_radio_moves_no_barrel_and_the_lead_keeps_command(formation):
    from rsb_common.integrity import seal_command, seal_heartbeat
    from rsb_common.ros_adapter import qos_profile
    from rsb_msgs.msg import Heartbeat

    op, truth, overheard, diag = (formation[k] for k in ("op", "truth", "overheard", "diag"))
    node, rel = op.node, qos_profile("reliable")
    rogue_cmd = [node.create_publisher(BarrelCommand, prefix + topics.barrel_topic(1, "command"), rel)
                 for prefix in ("", topics.RADIO_PREFIX)]       # straight to the barrel, and through the radio model
    rogue_hb = node.create_publisher(Heartbeat, topics.HEARTBEAT, qos_profile("heartbeat"))
    # the lead's last command to barrel 1 (the HOLD sent on DONE) acknowledged
    assert op.spin_until(lambda: "poses" in truth and len(op.status) == BARRELS, 30)
    _wait_lead_quiet(op, diag, 1)
    placed = truth["poses"].copy()
    st1 = op.status[1]
    seq_before, session = st1.last_accepted_seq, st1.session
    assert session and st1.auth_rejected == 0 and seq_before >= 1

    # 1. the forged relative MOVE: every field right but the mac (the public CRC only, then a guessed key)
    forged = copy.deepcopy(overheard[-1])
    forged.seq, forged.relative, forged.mode, forged.duration = FORGED_SEQ, True, BarrelCommand.MODE_MOVE, 5.0
    forged.waypoint.x, forged.waypoint.y, forged.waypoint.yaw = 1.5, 0.0, 0.0
    forged.barrel_boot = st1.boot_id
    attacks = [seal_command(copy.deepcopy(forged)), seal_command(copy.deepcopy(forged), os.urandom(32))]
    # 2. replays of the lead's own authentic commands to barrel 1, older than the last one it accepted
    replays = list({m.seq: m for m in overheard if m.seq < seq_before and m.session == session}.values())[-3:]
    assert replays
    attacks += replays
    # 3. a forged heartbeat pair, off then on, in the lead's session
    heartbeats = [seal_heartbeat(Heartbeat(session=session, counter=10**9 + k, run_enable=k == 1), os.urandom(32))
                  for k in (0, 1)]
    assert op.spin_until(lambda: all(p.get_subscription_count() >= 2 for p in rogue_cmd)      # barrel/radio,
                         and rogue_hb.get_subscription_count() >= BARRELS, 30)                 # and the recorder
    expected = 2 * len(attacks)                    # each reaches barrel 1 twice: directly and by the radio model

    def attacked():
        s = op.status[1]
        return s.commands_rejected >= expected and s.heartbeats_rejected >= 2
    for _ in range(20):                            # a reader may match a fresh writer late: repeat until heard
        for msg in attacks:
            for pub in rogue_cmd:
                pub.publish(msg)
        for hb in heartbeats:
            rogue_hb.publish(hb)
        if op.spin_until(attacked, 1.0):
            break
    assert attacked(), op.status[1]
    t_attack = _now(op)
    assert op.spin_until(lambda: _now(op) > t_attack + 8.0, 60)               # 8 s of sim time for anything to move
    st1 = op.status[1]
    moved = np.hypot(*(truth["poses"] - placed).T)
    print(f"after {st1.commands_rejected} forged or replayed commands and {st1.heartbeats_rejected} forged "
          f"heartbeats: largest motion "
          f"{moved.max() * 100:.2f} cm; barrel 1 rejected {st1.commands_rejected} commands "
          f"({st1.auth_rejected} forged or replayed), {st1.heartbeats_rejected} heartbeats")
    report("forged relative MOVE 1.5 m, replayed commands, forged heartbeat pair", "all rejected and counted; "
           "no barrel moves", None, float(moved.max()), 0,
           moved.max() < 0.01 and st1.last_accepted_seq == seq_before and st1.auth_rejected >= expected)
    assert moved.max() < 0.01, moved
    assert st1.last_accepted_seq == seq_before and st1.session == session       # nothing it accepts changed
    assert st1.auth_rejected >= expected and st1.heartbeats_rejected >= 1, st1
    assert st1.last_reject_reason in (BarrelStatus.REJECT_AUTHENTICATION, BarrelStatus.REJECT_STALE_SEQ)
    assert all(s.state != BarrelStatus.STATE_STOPPED and op.state.run_enable for s in op.status.values())
    assert op.spin_until(lambda: int(diag.get("barrel_1", {}).get("auth_rejected", "0")) >= expected, 30), diag

    # 4. the lead still commands barrel 1: a goal moving it 0.3 m away from its nearest neighbour
    result, target, _ = _move_by_goal(op, truth, 1)
    assert result.success, (result.phase, result.reason)
    assert op.spin_until(lambda: op.status[1].last_accepted_seq > seq_before, 30)
    final = truth["poses"][0]
    print(f"barrel 1 re-commanded: {np.hypot(*(final - placed[0])) * 100:.1f} cm moved, "
          f"{np.hypot(*(final - target)) * 100:.1f} cm from its new target")
    assert np.hypot(*(final - target)) < 0.10
    assert math.hypot(*(final - placed[0])) > 0.2


def test_a_struck_barrel_is_reported_at_once_and_re_placed(formation):
    """The sim displaces the barrel nearest the shoulder 1 m towards it and turns it 0.5 rad."""
    from diagnostic_msgs.msg import DiagnosticStatus

    op, truth, levels, events = (formation[k] for k in ("op", "truth", "levels", "events"))
    client = op.node.create_client(InjectFault, topics.SIM_FAULT_SERVICE)
    assert client.wait_for_service(timeout_sec=30)
    assert op.spin_until(lambda: op.state.phase == LeadState.PHASE_DONE and all(
        b.guard == BarrelProgress.GUARD_OK for b in op.state.barrels), 120), [b.guard for b in op.state.barrels]
    placed = truth["poses"].copy()
    k = int(np.argmin(placed[:, 1]))
    struck = op.state.barrels[k].barrel_id
    reports = []                               # (stamp, guard) of the struck barrel in every LeadState
    op.node.create_subscription(LeadState, topics.LEAD_STATE, lambda m: reports.append(
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.barrels[k].guard, m.barrels[k].displacement)),
        10)
    req = InjectFault.Request(barrel_id=struck, kind=InjectFault.Request.DISPLACE)
    req.pose.x, req.pose.y, req.pose.yaw = float(placed[k, 0]), float(placed[k, 1] - 1.0), 0.5
    n_events = len(events)
    fut = client.call_async(req)
    assert op.spin_until(fut.done, 30) and fut.result().success, fut.result()
    assert op.spin_until(lambda: any(g == BarrelProgress.GUARD_DISPLACED for _, g, _ in reports), 30), reports[-3:]
    t_fault = next(e for e in events[n_events:] if e.kind == SimEvent.FAULT_INJECTED).header.stamp
    t_fault = t_fault.sec + 1e-9 * t_fault.nanosec
    t_report, _, dist = next(r for r in reports if r[1] == BarrelProgress.GUARD_DISPLACED)
    scan_period = 1.0 / 37.5
    print(f"barrel {struck} struck 1 m: reported displaced {dist:.2f} m after {(t_report - t_fault) * 1000:.0f} ms "
          f"of sim time (scan period {scan_period * 1000:.1f} ms)")
    assert 0.9 < dist < 1.1
    assert t_report - t_fault <= scan_period + 0.05, (t_report, t_fault)   # the next scan, plus its transport
    name = f"barrel_{struck}"
    assert op.spin_until(lambda: name in levels and levels[name][0] == DiagnosticStatus.ERROR
                         and "displaced" in levels[name][1], 10), levels.get(name)
    assert levels[name][2] - t_fault <= scan_period + 0.05, levels[name]          # sent with the same scan
    assert op.spin_until(lambda: op.state.phase == LeadState.PHASE_REPLACE, 30), op.state.phase
    assert op.spin_until(lambda: op.state.phase in (LeadState.PHASE_DONE, LeadState.PHASE_FAILED,
                                                    LeadState.PHASE_STOPPED), 300), op.state.phase
    assert op.state.phase == LeadState.PHASE_DONE, op.state.reason
    back = np.hypot(*(truth["poses"][k] - placed[k]))
    final = op.state.barrels[k].final_error
    print(f"re-placed: {final * 100:.1f} cm from its target, {back * 100:.1f} cm from where it stood before the strike")
    others = float(np.max(np.hypot(*np.delete(truth["poses"] - placed, k, axis=0).T)))
    contacts = len([e for e in events[n_events:] if e.kind == SimEvent.CONTACT])
    report("a placed barrel struck 1 m", "reported at the next scan, re-placed; the others hold", t_report - t_fault,
           others, contacts, final <= 0.05 and back < 0.10 and contacts == 0 and others < 0.02)
    assert final <= 0.05 and back < 0.10 and others < 0.02
    assert contacts == 0


def test_a_restarted_barrel_stays_stopped_until_the_lead_commands_it_again(formation):
    """Barrel 2's node is SIGKILLed and started again (a reboot): a new boot id. The lead's own earlier commands,
    replayed, are refused as replays; the barrel holds still; then the lead's next goal moves it."""
    from rsb_common.ros_adapter import qos_profile
    from rsbtools import paths, rosenv
    from rsbtools.procs import Child, stop_all

    op, truth, heard, info, diag = (formation[k] for k in ("op", "truth", "heard", "info", "diag"))
    assert op.spin_until(lambda: op.state.phase == LeadState.PHASE_DONE and len(op.status) == BARRELS, 120)
    # nothing pending to barrel 2 (else the lead retransmits it, re-signed for the new boot, and the restarted
    # barrel rightly accepts it)
    _wait_lead_quiet(op, diag, 2)
    k = sorted(op.status).index(2)
    old = op.status[2]
    placed = truth["poses"].copy()
    log_dir = formation["bag"].parent / "bag.logs"
    os.kill(info["pids"]["barrel_2"], signal.SIGKILL)
    died = lambda: "barrel_2" in json.loads((log_dir / "run.json").read_text()).get("died", {})  # noqa: E731
    assert op.spin_until(died, 30)
    argv = [paths.VENV / "bin" / "barrel_node", "--ros-args", "--params-file",
            paths.SRC / "rsb_barrel" / "config" / "barrel.yaml", "-p", "barrel_id:=2", "-p", "use_sim_time:=true",
            "-p", f"key_file:={info['key_file']}"]
    child = Child("barrel_2_restarted", argv, rosenv.ros_env(log_dir, info["domain_id"]), log_dir, echo=False)
    try:
        assert op.spin_until(lambda: op.status[2].boot_id != old.boot_id, 60), "no status from the new boot"
        new = op.status[2]
        assert new.last_accepted_seq == 0 and new.state == BarrelStatus.STATE_IDLE, new
        replay = op.node.create_publisher(BarrelCommand, topics.RADIO_PREFIX + topics.barrel_topic(2, "command"),
                                          qos_profile("reliable"))
        assert op.spin_until(lambda: replay.get_subscription_count() >= 2, 30)
        old_cmds = [m for m in heard[2] if m.barrel_boot == old.boot_id][-3:]
        assert old_cmds
        for _ in range(20):
            for m in old_cmds:
                replay.publish(m)
            if op.spin_until(lambda: op.status[2].auth_rejected >= len(old_cmds), 1.0):
                break
        st = op.status[2]
        assert st.auth_rejected >= len(old_cmds) and st.last_reject_reason == BarrelStatus.REJECT_REPLAY, st
        assert "boot" in st.last_reject_detail and st.last_accepted_seq == 0
        t0 = _now(op)
        assert op.spin_until(lambda: _now(op) > t0 + 5.0, 60)
        still = float(np.hypot(*(truth["poses"][k] - placed[k])))
        assert still < 0.01, still
        # the lead commands it again (its next command names the new boot id): a goal moving it 0.3 m
        result, target, _ = _move_by_goal(op, truth, 2)
        assert result.success, (result.phase, result.reason)
        st = op.status[2]
        assert st.last_accepted_seq >= 1 and st.session == old.session, st
        miss = float(np.hypot(*(truth["poses"][k] - target)))
        report("a barrel node restarted (SIGKILL, then started again)", "stays still; old commands refused as "
               "replays; the lead commands it again", None, still, 0, still < 0.01 and miss < 0.10)
        assert miss < 0.10, miss
    finally:
        stop_all([child])
