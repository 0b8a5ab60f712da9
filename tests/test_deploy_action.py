"""The Deploy action through the real graph (`rsb run --idle`: sim, lead with autostart off, five barrels, recorder):
a goal that cannot be planned is aborted with its reason and nothing moves; a deploy goal sends feedback, a second
goal meanwhile is rejected, and a cancel is a controlled stop (run-enable off, every barrel stopped, the result
STOPPED); `rsb lead deploy` shows the feedback and Ctrl-C cancels it. From the bag: while the lead identifies and
plans (the default scenario's plan takes seconds, in the lead's worker) the heartbeat holds its rate (lead.yaml) within 1 % and
no barrel trips."""
from __future__ import annotations

import math
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml

from rsb_common import topics
from rsb_lead.lead_interfaces import PHASE_CODES, phase_name
from rsb_msgs.msg import BarrelStatus, LeadState

from conftest import REPO, RSB, pids_alive
from runhelpers import Operator, bag_messages, start_run, wait_for_json

pytestmark = pytest.mark.graph

BARRELS = 5
WAIT = 300.0        # s wall at most for any one event (identification and planning under load)
RTF = 1.0


def _stamp(s) -> float:
    return s.sec + 1e-9 * s.nanosec


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain):
    """The run, driven through its checks; yields what the tests look at, then the bag after the run ended."""
    from action_msgs.msg import GoalStatus

    from rsb_msgs.msg import PlanarPose

    bag = tmp_path_factory.mktemp("deploy") / "bag"
    # the lead does not deploy by itself; real time (the simulator's lock-step waits for the barrels and never
    # catches up after a stall); the exhaustive planner on the field test (70 combinations, 1.5 s of CPU): the
    # heartbeat is checked over planning windows of more than a second of sim time
    proc = start_run(bag, "--duration", 400, "--rtf", RTF, "--planner", "exhaustive", idle=True,
                     scenario=REPO / "scenarios" / "lane_closure_field_test.yaml")
    info = wait_for_json(bag.parent / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    op = Operator(info["domain_id"], BARRELS, proc, bag.parent / "bag.logs")
    out = {"bag": bag, "pids": list(info["pids"].values())}
    try:
        assert op.client.wait_for_server(timeout_sec=60.0), "no /lead/deploy action server"
        assert op.spin_until(lambda: op.state is not None and _stamp(op.state.header.stamp) > 0.5), "no sim time"
        # 1. a goal that cannot be planned: aborted with the reason, nothing moves
        bad = op.Deploy.Goal(kind=op.Deploy.Goal.KIND_TARGETS, target_ids=[99], targets=[PlanarPose(x=1.0, y=1.0)])
        h = op.send(bad)
        assert h.accepted
        out["bad"] = op.result(h)
        # 2. the scenario's goal: feedback until the plan executes; a second goal meanwhile is rejected
        h = op.send(op.Deploy.Goal(kind=op.Deploy.Goal.KIND_DEPLOY))
        assert h.accepted
        out["deploy_accepted"] = _stamp(op.state.header.stamp)
        ended = h.get_result_async()
        assert op.spin_until(lambda: len(op.feedback) >= 2)
        out["second"] = op.send(op.Deploy.Goal(kind=op.Deploy.Goal.KIND_RETRIEVE))
        moving = lambda: any(f.phase == LeadState.PHASE_EXECUTE and  # noqa: E731
                             max(b.progress for b in f.barrels) > 0.05 for f in op.feedback)
        assert op.spin_until(lambda: moving() or ended.done()), [phase_name(f.phase) for f in op.feedback[-3:]]
        assert not ended.done(), (phase_name(ended.result().result.phase), ended.result().result.reason)
        # 3. cancel: a controlled stop
        cancel = h.cancel_goal_async()
        assert op.spin_until(cancel.done, 60.0)
        out["cancel_response"] = cancel.result()
        out["cancelled"] = op.result(h)
        assert out["cancelled"].status == GoalStatus.STATUS_CANCELED
        assert op.spin_until(lambda: not op.state.run_enable and op.state.phase == LeadState.PHASE_STOPPED, 30.0)
        out["stopped_state"] = op.state
        stopped = lambda: len(op.status) == BARRELS and all(  # noqa: E731
            s.state == BarrelStatus.STATE_STOPPED and s.fault_flags & BarrelStatus.FAULT_RUN_DISABLED
            for s in op.status.values())
        out["barrels_stopped"] = op.spin_until(stopped, 30.0)
        out["statuses"] = dict(op.status)
        out["feedback"] = list(op.feedback)
        # 4. the operator's CLI: resume, then `rsb lead deploy` (planning from the known barrels) and Ctrl-C
        resume = subprocess.run([sys.executable, str(RSB), "lead", "resume", "--domain-id", str(info["domain_id"])],
                                capture_output=True, text=True, cwd=REPO, timeout=120)
        out["resume"] = resume
        assert op.spin_until(lambda: op.state.run_enable, 30.0)
        cli = subprocess.Popen([sys.executable, str(RSB), "lead", "deploy", "--domain-id", str(info["domain_id"])],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
        lines = []
        for line in cli.stdout:
            lines.append(line)
            if line.startswith("execute"):
                break
        cli.send_signal(signal.SIGINT)
        rest, err = cli.communicate(timeout=120)
        out["cli"] = (cli.returncode, "".join(lines) + rest, err)
        assert op.spin_until(lambda: not op.state.run_enable, 30.0)
    finally:
        op.close()
        proc.send_signal(signal.SIGINT)                      # end the run: every node stopped in order
        run_out, run_err = proc.communicate(timeout=120)
    out["run"] = (proc.returncode, run_out, run_err)
    return out


def test_unplannable_goal_is_aborted_with_its_reason(graph):
    r = graph["bad"].result
    assert not r.success and r.phase == LeadState.PHASE_FAILED, (r.phase, r.reason)
    assert "99" in r.reason and "cannot be planned" in r.reason, r.reason
    assert r.makespan == 0.0 and all(math.isnan(e) for e in r.final_errors)
    # nothing moved: the lead sent no command before the deploy goal was accepted
    first = min((_stamp(m.header.stamp) for _, _, m in bag_messages(graph["bag"], topics.RADIO_PREFIX)),
                default=math.inf)
    assert first >= graph["deploy_accepted"] - 0.2, (first, graph["deploy_accepted"])


def test_a_goal_while_one_runs_is_rejected(graph):
    assert not graph["second"].accepted


def test_feedback_reports_phases_and_progress(graph):
    fb = graph["feedback"]
    phases = [f.phase for f in fb]
    assert phases[0] == LeadState.PHASE_IDENTIFY and LeadState.PHASE_PLAN in phases
    assert LeadState.PHASE_EXECUTE in phases
    assert all(b - a >= 0 for a, b in zip([f.elapsed for f in fb], [f.elapsed for f in fb][1:], strict=False))
    ex = [f for f in fb if f.phase == LeadState.PHASE_EXECUTE]
    assert all(f.makespan > 0 for f in ex) and all(f.makespan == 0 for f in fb if f.phase == LeadState.PHASE_IDENTIFY)
    last = ex[-1]
    assert [b.barrel_id for b in last.barrels] == list(range(1, BARRELS + 1))
    assert all(0 <= b.progress <= 1 for b in last.barrels) and max(b.progress for b in last.barrels) > 0.05
    assert all(b.deviation < 0.5 and b.fix_age < 1.0 for b in last.barrels), [(b.deviation, b.fix_age)
                                                                             for b in last.barrels]


def test_cancel_is_a_controlled_stop(graph):
    r = graph["cancelled"].result
    assert not r.success and r.phase == LeadState.PHASE_STOPPED and "cancel" in r.reason, (r.phase, r.reason)
    assert r.makespan > 0 and r.duration > 0 and 0 <= r.max_deviation < 0.5
    assert list(r.barrel_ids) == list(range(1, BARRELS + 1))
    st = graph["stopped_state"]
    assert not st.run_enable and "cancel" in st.reason
    assert graph["barrels_stopped"], {i: (s.state, s.fault_flags) for i, s in graph["statuses"].items()}
    # from the bag: after the stop (plus a control cycle and the radio's delay) every wheel command is zero
    t_stop = _stamp(st.header.stamp)
    resumed = min((_stamp(m.header.stamp) for _, _, m in bag_messages(graph["bag"], topics.LEAD_STATE)
                   if m.run_enable and _stamp(m.header.stamp) > t_stop), default=math.inf)
    wheel = [(t, m) for topic, _, m in bag_messages(graph["bag"], "/barrel_") if topic.endswith("/wheel_cmd")
             for t in [_stamp(m.header.stamp)] if t_stop + 0.3 < t < resumed]
    assert len(wheel) > BARRELS
    late = [(t, m.barrel_id, m.left, m.right) for t, m in wheel if (m.left, m.right) != (0, 0)]
    assert not late, late[:5]


def test_cli_deploy_shows_progress_and_ctrl_c_cancels(graph):
    assert graph["resume"].returncode == 0, graph["resume"].stderr
    code, out, err = graph["cli"]
    assert code == 1, (out, err)                              # not a success: it was cancelled
    assert "cancelling the goal" in err, err
    lines = out.splitlines()
    assert any(ln.startswith("plan") for ln in lines) and any(ln.startswith("execute") for ln in lines), out
    assert "result:          stopped (the operator cancelled the goal)" in out, out
    assert "max deviation:" in out and "barrel 5: final error" in out


def test_heartbeat_holds_its_rate_while_planning(graph):
    """Over every stretch in which the lead identified and planned (LeadState PLAN, the worker computing), the
    heartbeat, counted in sim time, holds lead.yaml's heartbeat_rate within 1 %, none is missing, no gap reaches the barrels' heartbeat
    timeout, and no barrel reports a lost heartbeat."""
    bag = graph["bag"]
    states = [(_stamp(m.header.stamp), m.phase) for _, _, m in bag_messages(bag, topics.LEAD_STATE)]
    windows, start = [], None
    for t, ph in states:
        if ph == LeadState.PHASE_PLAN and start is None:
            start = t
        elif ph != LeadState.PHASE_PLAN and start is not None:
            windows.append((start, t))
            start = None
    assert len(windows) == 2, states                  # the goal's plan, then the CLI's plan from known barrels
    plans = [m for _, _, m in bag_messages(bag, topics.LEAD_PLAN)]
    assert len(plans) == 2 and min(p.plan_time for p in plans) >= 1.0, [p.plan_time for p in plans]
    hb = np.array([(_stamp(m.header.stamp), m.counter) for _, _, m in bag_messages(bag, topics.HEARTBEAT)])
    barrel_cfg = yaml.safe_load((REPO / "src" / "rsb_barrel" / "config" / "barrel.yaml").read_text())
    timeout = barrel_cfg["/**"]["ros__parameters"]["heartbeat_timeout"]     # a barrel trips after this
    lead_cfg = yaml.safe_load((REPO / "src" / "rsb_lead" / "config" / "lead.yaml").read_text())
    nominal = lead_cfg["lead_node"]["ros__parameters"]["heartbeat_rate"]
    first_stop = min(t for t, ph in states if ph == LeadState.PHASE_STOPPED)
    for a, b in [*windows, (states[0][0] + 1.0, first_stop)]:       # each plan, and everything up to the cancel
        inside = hb[(hb[:, 0] >= a) & (hb[:, 0] <= b)]
        assert b - a >= 1.0 and len(inside) >= 10, (a, b, windows)
        rate = (len(inside) - 1) / (inside[-1, 0] - inside[0, 0])
        assert rate == pytest.approx(nominal, rel=0.01), (a, b, rate)
        assert inside[-1, 1] - inside[0, 1] == len(inside) - 1            # none missing
        gap = np.diff(inside[:, 0]).max()            # one late heartbeat (the next on time) is no lost one
        assert gap < timeout, (a, b, gap)
    lost = [(topic, _stamp(m.header.stamp)) for topic, _, m in bag_messages(bag, "/barrel_")
            if topic.endswith("/status") and m.fault_flags & BarrelStatus.FAULT_HEARTBEAT_LOST
            and _stamp(m.header.stamp) <= first_stop]
    assert not lost, lost[:5]


def test_bag_carries_the_typed_lead_messages_and_the_run_ended_in_order(graph):
    code, out, err = graph["run"]
    assert code == 130, err[-3000:]                  # interrupted by the test, after which it stopped every node
    assert "interrupted by SIGINT" in err and pids_alive(graph["pids"]) == [], (err[-2000:], graph["pids"])
    types = {t: ty for t, ty in [(ln.split()[0], ln.split()[1]) for ln in out.splitlines()
                                 if ln.startswith("/lead/") and len(ln.split()) >= 3]}
    assert types.get(topics.LEAD_STATE) == "rsb_msgs/msg/LeadState" and types.get(topics.LEAD_PLAN) == \
        "rsb_msgs/msg/Plan", types
    assert set(PHASE_CODES.values()) >= {m.phase for _, _, m in bag_messages(graph["bag"], topics.LEAD_STATE)}


def test_analyze_reads_the_typed_messages_of_the_run(graph, tmp_path):
    """`rsb analyze` decodes LeadState and Plan from the bag: the last plan's makespan and start, the final phase."""
    import json

    from conftest import rsb
    out = tmp_path / "a.json"
    rsb("analyze", graph["bag"], "--json", out, check=True)
    f = json.loads(out.read_text())
    plan = [m for _, _, m in bag_messages(graph["bag"], topics.LEAD_PLAN)][-1]
    assert f["phase"] == "stopped" and "cancel" in f["reason"], f
    assert f["makespan_s"] == plan.makespan > 0 and f["completion_time_s"] is None
    assert 0 <= f["max_deviation_m"] < 0.5 and set(f["deviation_m"]) == {str(i) for i in range(1, BARRELS + 1)}
