"""The lead's typed interfaces in process: the plan and the deployment's state as rsb_msgs Plan / LeadState, through
CDR with rclpy and rosbags, back to the same figures; the phase names and the LeadState.PHASE_* codes agree."""
from __future__ import annotations

import math
from concurrent.futures import Future

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from rsb_common.scenario import load_scenario
from rsb_lead import deployment as dep_mod
from rsb_lead.deployment import DeployConfig, Deployment
from rsb_lead.lead_interfaces import (
    PHASE_CODES,
    PHASE_NAMES,
    phase_name,
    plan_message,
    plan_summary,
    state_message,
    state_summary,
)
from rsb_lead.planner import plan_document, plan_scenario
from rsb_msgs.msg import BarrelStatus, LeadState
from rsb_msgs.msg import Plan as PlanMsg
from rsbtools.bag import typestore

from conftest import REPO

SCENARIO = REPO / "scenarios" / "targets_small.yaml"
T0 = 12.3


@pytest.fixture(scope="module")
def planned():
    sc = load_scenario(SCENARIO)
    return sc, plan_scenario(sc)


def _through_cdr(msg, name):
    """(rclpy's decoding, rosbags' decoding) of msg's CDR bytes."""
    raw = bytes(serialize_message(msg))
    return deserialize_message(raw, type(msg)), typestore().deserialize_cdr(raw, f"rsb_msgs/msg/{name}")


def test_phase_names_are_the_message_constants():
    phases = {getattr(dep_mod, n) for n in ("IDLE", "IDENTIFY", "PLAN", "EXECUTE", "CORRECT", "DONE", "FAILED",
                                             "STOPPED", "REPLACE")}
    assert set(PHASE_CODES) == phases
    assert PHASE_CODES["done"] == LeadState.PHASE_DONE and PHASE_CODES["idle"] == LeadState.PHASE_IDLE
    assert PHASE_CODES["stopped"] == LeadState.PHASE_STOPPED and PHASE_CODES["execute"] == LeadState.PHASE_EXECUTE
    assert all(PHASE_NAMES[c] == n for n, c in PHASE_CODES.items()) and len(PHASE_NAMES) == 9
    assert phase_name(200) == "unknown phase 200"


def test_plan_message_round_trip_keeps_the_plan(planned):
    """Paths stamped t0 + planned time, targets, makespan, lower bound, validation and priorities survive CDR in
    rclpy and in rosbags, and agree with `rsb plan --json` (plan_document)."""
    _, res = planned
    msg = plan_message(res, T0)
    doc = plan_document(res)
    back, bagged = _through_cdr(msg, "Plan")
    for m in (back, bagged):
        s = plan_summary(m)
        assert s["t0"] == pytest.approx(T0, abs=1e-9)
        assert s["ids"] == [b["id"] for b in doc["barrels"]]
        for b in doc["barrels"]:
            want = np.array(b["trajectory"])
            got = s["trajectory"][b["id"]]
            assert got.shape == want.shape
            assert np.allclose(got[:, :3], want[:, :3], atol=1e-5)               # t from t0, x, y
            dyaw = np.remainder(got[:, 3] - want[:, 3] + math.pi, 2 * math.pi) - math.pi
            assert np.abs(dyaw).max() < 1e-5
            assert s["targets"][b["id"]] == pytest.approx(tuple(b["target"]))
        assert s["makespan_s"] == doc["makespan_s"] == res.plan.makespan > 0
        assert s["lower_bound_s"] == pytest.approx(doc["lower_bound_s"]) and 0 < s["lower_bound_s"] <= s["makespan_s"]
        assert s["min_separation_m"] == pytest.approx(doc["min_separation_m"])
        assert (s["in_work_area"], s["visibility_ok"], s["speed_ok"]) == (True, True, True)
        assert s["combinations_tried"] == doc["combinations_tried"] >= 1
        assert len(s["priorities"]) == len(doc["priorities"]) >= 1
        for (first, second), p in zip(s["priorities"], doc["priorities"], strict=True):
            assert first == p[2] and {first, second} == {p[0], p[1]}
    stamps = [p.header.stamp for p in back.paths[0].poses]
    assert stamps[0].sec + 1e-9 * stamps[0].nanosec == pytest.approx(T0)
    assert back.header.frame_id == "map" and back.paths[0].header.frame_id == "map"
    assert isinstance(back, PlanMsg)


def _executing(sc, res, now):
    """A Deployment that has just received this plan at time `now`, with fixes at the plan's start poses."""
    d = Deployment(sc.barrel_ids(), DeployConfig(time_law=res.plan.config.time_law), None, None)
    for i in d.ids:
        d.tracks[i].fix, d.tracks[i].fix_time = tuple(res.plan.barrels[i].path.start[:2]), now
        d.tracks[i].heading.heading = res.plan.barrels[i].path.start[2]
    d.start(now, d.tracks)
    fut = Future()
    fut.set_result(res)
    d._pending_plan = fut
    d.tick(now)
    assert d.phase == dep_mod.EXECUTE, d.reason
    return d


def test_lead_state_of_an_executing_deployment(planned):
    sc, res = planned
    d = _executing(sc, res, T0)
    now = T0 + res.plan.makespan / 2
    first = d.ids[0]
    d.tracks[first].fix = (d.tracks[first].fix[0] + 0.3, d.tracks[first].fix[1])   # 0.3 m from its start
    d.final_errors = {first: 0.02}
    status = BarrelStatus(barrel_id=first, state=BarrelStatus.STATE_MOVING, fault_flags=BarrelStatus.FAULT_DISCREPANCY,
                          last_reject_reason=BarrelStatus.REJECT_STALE_SEQ, last_reject_detail="seq 3")
    msg = state_message(d, now, True, {first: status})
    back, bagged = _through_cdr(msg, "LeadState")
    assert bytes(serialize_message(back)) == bytes(serialize_message(msg))      # NaN != NaN: compare bytes
    want = res.plan.sample(0.1)
    k = int(round((now - T0) / 0.1))
    for m in (back, bagged):
        s = state_summary(m)
        assert s["phase"] == "execute" and m.phase == LeadState.PHASE_EXECUTE
        assert s["time"] == pytest.approx(now) and s["plan_t0"] == pytest.approx(T0) and s["run_enable"]
        assert s["final_errors_m"] == {first: pytest.approx(0.02)}
        assert [b.barrel_id for b in m.barrels] == d.ids
        for b in m.barrels:
            span = res.plan.barrels[b.barrel_id].completion_periods * res.plan.config.period
            assert b.progress == pytest.approx(min(1.0, (now - T0) / span))
            fx, fy = d.tracks[b.barrel_id].fix
            assert b.deviation == pytest.approx(math.hypot(fx - want[b.barrel_id][k, 1], fy - want[b.barrel_id][k, 2]))
            assert (b.fix.x, b.fix.y) == pytest.approx((fx, fy)) and b.fix_age == pytest.approx(now - T0)
        one = m.barrels[0]
        assert (one.barrel_state, one.fault_flags, one.last_reject_reason, one.last_reject_detail) == (
            BarrelStatus.STATE_MOVING, BarrelStatus.FAULT_DISCREPANCY, BarrelStatus.REJECT_STALE_SEQ, "seq 3")
        assert math.isnan(m.barrels[1].final_error)


def test_lead_state_before_anything_is_known(planned):
    sc, _ = planned
    d = Deployment(sc.barrel_ids())
    s = state_summary(state_message(d, 0.5, False, {}))
    assert s == {"phase": "idle", "reason": "", "time": 0.5, "run_enable": False, "max_deviation_m": 0.0,
                 "plan_t0": None, "final_errors_m": {}}
    m = state_message(d, 0.5, False, {})
    assert all(math.isnan(b.fix.x) and math.isinf(b.fix_age) and math.isnan(b.deviation) and b.progress == 0.0
               for b in m.barrels)


def test_goal_problem_names_what_cannot_be_planned(planned):
    from rsb_lead.lead_node import goal_problem
    from rsb_lead.planner import config_for
    sc, _ = planned
    cfg = config_for(sc)
    assert goal_problem(sc, cfg, sc.barrel_ids(), None) == ""
    assert goal_problem(sc, cfg, sc.barrel_ids(), {sc.barrel_ids()[0]: (1.0, -3.0)}) == ""
    why = goal_problem(sc, cfg, sc.barrel_ids(), {99: (1.0, -3.0), 98: (2.0, -3.0)})
    assert why == "the goal cannot be planned: targets for barrels [98, 99] that this lead does not command"


def test_operator_display_and_result_lines():
    """`rsb lead deploy`'s output: one line per changed feedback off a terminal, tqdm bars on one, the figures."""
    import io

    from rsb_msgs.action import Deploy
    from rsb_msgs.msg import BarrelProgress
    from rsbtools.lead_client import ProgressDisplay, format_result

    def feedback(p1):
        return Deploy.Feedback(phase=LeadState.PHASE_EXECUTE, elapsed=4.0, makespan=35.0, barrels=[
            BarrelProgress(barrel_id=1, progress=p1, deviation=0.02),
            BarrelProgress(barrel_id=2, progress=0.5, deviation=math.nan)])

    plain = io.StringIO()
    d = ProgressDisplay(plain)
    for p in (0.3, 0.3, 0.6):
        d.update(feedback(p), phase_name)
    d.close()
    assert plain.getvalue().splitlines() == ["execute, 4.0 s, makespan 35 s; 1: 30 % dev 2.0 cm, 2: 50 %",
                                             "execute, 4.0 s, makespan 35 s; 1: 60 % dev 2.0 cm, 2: 50 %"]

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    d = ProgressDisplay(tty)
    d.update(feedback(0.6), phase_name)
    d.close()
    assert "barrel 1 |" in tty.getvalue() and "60 %, deviation 2.0 cm" in tty.getvalue()
    r = Deploy.Result(phase=LeadState.PHASE_STOPPED, reason="the operator cancelled the goal", duration=50.0,
                      makespan=35.0, max_deviation=0.05, max_final_error=math.nan, barrel_ids=[1, 2],
                      final_errors=[math.nan, math.nan])
    assert format_result(r, phase_name).splitlines() == [
        "result:          stopped (the operator cancelled the goal)", "duration:        50.0 s (makespan 35 s)",
        "max deviation:   5.0 cm", "max final error: -", "  barrel 1: final error -", "  barrel 2: final error -"]


def test_the_scene_shows_the_work_area_the_road_and_the_lasers_field_of_view():
    """/lead/scene of scenarios/default.yaml: the work area closed, the right lane's edge lines at y = -2.1 and 5.1 and
    the lane line at 1.5 (lane width 3.6, 2 lanes), the curb at -5.5, and a 180-degree fan of 32 m around the laser."""
    from rsb_common.geometry import wrap_angle
    from rsb_lead.lead_interfaces import scene_markers
    sc = load_scenario(REPO / "scenarios" / "default.yaml")
    arr = scene_markers(sc)
    by_ns = {}
    for m in arr.markers:
        by_ns.setdefault(m.ns, []).append(m)
    area = [(p.x, p.y) for p in by_ns["work_area"][0].points]
    assert area[0] == area[-1] and set(area) == {tuple(map(float, p)) for p in sc.world.work_area}
    assert sorted(m.points[0].y for m in by_ns["road_edge"]) == pytest.approx([-2.1, 5.1])
    assert [m.points[0].y for m in by_ns["road_lane"]] == pytest.approx([1.5])
    assert {p.y for p in by_ns["road_curb"][0].points} == {-5.5}
    fan = np.array([(p.x, p.y) for p in by_ns["laser_fov"][0].points])
    x, y, yaw = sc.laser.pose
    r = np.hypot(fan[1:-1, 0] - x, fan[1:-1, 1] - y)
    assert r == pytest.approx(sc.laser.max_range)
    bearings = wrap_angle(np.arctan2(fan[1:-1, 1] - y, fan[1:-1, 0] - x) - yaw)
    assert bearings.min() == pytest.approx(-math.pi / 2) and bearings.max() == pytest.approx(math.pi / 2)
    assert (by_ns["laser"][0].pose.position.x, by_ns["laser"][0].pose.position.y) == (x, y)
    # The whole array round-trips through CDR. Compared as messages once the colours are float32 (the first trip),
    # not as bytes: the serializer leaves the CDR alignment padding uninitialized, so equal messages may differ there.
    once = deserialize_message(serialize_message(arr), type(arr))
    assert deserialize_message(serialize_message(once), type(arr)) == once
    assert [(m.ns, m.id, m.type, [(p.x, p.y) for p in m.points]) for m in once.markers] == \
        [(m.ns, m.id, m.type, [(p.x, p.y) for p in m.points]) for m in arr.markers]


def test_the_state_names_the_limiting_barrel():
    sc = load_scenario(REPO / "scenarios" / "default.yaml")
    dep = Deployment(sc.barrel_ids())
    msg = state_message(dep, 0.0, True, {})
    assert (msg.limiting_barrel, msg.limiting_reason) == (0, "")
