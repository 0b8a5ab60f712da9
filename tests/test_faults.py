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

import numpy as np
import pytest

from rsb_common import topics
from rsb_msgs.msg import BarrelStatus, LeadState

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
    op = Operator(info["domain_id"], BARRELS)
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
    op = Operator(info["domain_id"], BARRELS)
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
        ended = lambda: op.state.phase in (LeadState.PHASE_STOPPED, LeadState.PHASE_FAILED)  # noqa: E731
        assert op.spin_until(lambda: (flags.update({i: s.fault_flags for i, s in op.status.items() if s.fault_flags})
                                      or True) and ended(), 60), op.state.phase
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
