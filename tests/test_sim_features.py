"""Simulator features: world events, the radio model, fault injection (unit), and the same through a live run."""
from __future__ import annotations

import math
import re
import sys
import time

import numpy as np
import pytest

from rsb_common import topics
from rsb_msgs.msg import SimEvent
from rsb_msgs.srv import InjectFault
from rsb_sim import faults, world_events
from rsb_sim.dynamics import BarrelPlant
from rsb_sim.faults import FaultError, FaultInjector
from rsb_sim.radio import RadioLink
from rsb_sim.world_events import WorldMonitor, points_in_polygon

from runhelpers import bag_messages, publish_until, start_run, wait_for_json

SQUARE = [(0, 0), (10, 0), (10, 10), (0, 10)]


def test_points_in_polygon_convex_and_concave():
    assert points_in_polygon([(5, 5), (11, 5), (-1, -1)], SQUARE).tolist() == [True, False, False]
    ell = [(0, 0), (4, 0), (4, 1), (1, 1), (1, 4), (0, 4)]
    assert points_in_polygon([(0.5, 3), (3, 0.5), (3, 3)], ell).tolist() == [True, True, False]


def test_world_monitor_reports_changes_only():
    m = WorldMonitor([1, 2, 3], SQUARE, radius=0.25)
    assert m.update([(1, 1, 0), (3, 1, 0), (5, 5, 0)]) == []
    ev = m.update([(1, 1, 0), (1.4, 1, 0), (5, 5, 0)])
    assert [(k, ids) for k, ids, _ in ev] == [(world_events.CONTACT, [1, 2])] and "0.400 m" in ev[0][2]
    assert m.update([(1, 1, 0), (1.4, 1, 0), (5, 5, 0)]) == []          # still touching: no new event
    ev = m.update([(1, 1, 0), (3, 1, 0), (12, 5, 0)])
    assert sorted(k for k, _, _ in ev) == [world_events.CONTACT_END, world_events.LEFT_WORK_AREA]
    ev = m.update([(1, 1, 0), (3, 1, 0), (5, 5, 0)])
    assert [(k, ids) for k, ids, _ in ev] == [(world_events.ENTERED_WORK_AREA, [3])]
    assert m.contacts == 1


def test_event_kinds_match_the_message():
    assert (world_events.CONTACT, world_events.CONTACT_END, world_events.LEFT_WORK_AREA,
            world_events.ENTERED_WORK_AREA) == (SimEvent.CONTACT, SimEvent.CONTACT_END, SimEvent.LEFT_WORK_AREA,
                                                SimEvent.ENTERED_WORK_AREA)
    for name in ("MOTOR_POWER_CUT", "WHEEL_FREEZE", "SLIP_BURST", "DISPLACE", "DROP_COMMANDS", "DELAY_COMMANDS",
                 "CLEAR"):
        assert getattr(faults, name) == getattr(InjectFault.Request, name)


def test_radio_drop_fraction_is_seeded_and_delay_holds_messages():
    def sent(seed):
        r = RadioLink(seed)
        r.drop = 0.3
        for k in range(2000):
            r.submit(0.0, k)
        return r.due(0.0)
    a, b = sent(1), sent(1)
    assert a == b and abs(len(a) / 2000 - 0.7) < 0.04 and a == sorted(a)
    r = RadioLink(0)
    r.delay = 0.5
    r.submit(1.0, "x")
    assert r.due(1.4) == [] and r.due(1.5) == ["x"] and r.delivered == 1


def _injector():
    plant = BarrelPlant([(0, 0, 0), (2, 0, 0)])
    return plant, FaultInjector(plant, {1: RadioLink(0), 2: RadioLink(1)}, [1, 2])


def test_faults_act_on_the_plant_and_expire():
    plant, inj = _injector()
    inj.inject(0.0, 1, faults.MOTOR_POWER_CUT, duration=1.0)
    plant.set_command(0, 10, 10)
    plant.set_command(1, 10, 10)
    for _ in range(500):
        plant.step(0.001)
    assert plant.wheel_rate[0].tolist() == [0.0, 0.0] and (plant.wheel_rate[1] > 1).all()
    assert inj.tick(0.9) == [] and inj.tick(1.0) == ["barrel 1: motor power cut"]
    assert not plant.faults.motor_off.any()
    inj.inject(0.0, 2, faults.WHEEL_FREEZE, wheel=1)
    for _ in range(500):
        plant.step(0.001)
    assert plant.wheel_rate[1, 1] == 0.0 and plant.pose[1, 2] < -0.1      # pivots on the locked right wheel
    assert inj.inject(0.0, 2, faults.CLEAR) == "barrel 2: cleared 1 fault(s)" and not plant.faults.wheel_frozen.any()


def test_displace_slip_and_radio_faults():
    plant, inj = _injector()
    assert "displaced" in inj.inject(0.0, 2, faults.DISPLACE, pose=(5.0, 1.0, math.pi / 2))
    assert plant.pose[1].tolist() == [5.0, 1.0, math.pi / 2]
    inj.inject(0.0, 1, faults.SLIP_BURST, value=0.05, duration=0.5)
    assert plant.faults.slip_extra[0] == 0.05
    inj.inject(0.0, 1, faults.DROP_COMMANDS, value=1.0)
    inj.inject(0.0, 2, faults.DELAY_COMMANDS, value=2.0)
    assert inj.radios[1].drop == 1.0 and inj.radios[2].delay == 2.0
    inj.tick(0.5)
    assert plant.faults.slip_extra[0] == 0.0 and inj.radios[1].drop == 1.0
    inj.inject(1.0, 1, faults.CLEAR)
    assert inj.radios[1].drop == 0.0


@pytest.mark.parametrize("kw,text", [
    ({"barrel_id": 9, "kind": faults.MOTOR_POWER_CUT}, "barrel_id 9 is not simulated"),
    ({"barrel_id": 1, "kind": 42}, "kind 42 unknown"),
    ({"barrel_id": 1, "kind": faults.WHEEL_FREEZE, "wheel": 2}, "wheel must be 0 (left) or 1 (right)"),
    ({"barrel_id": 1, "kind": faults.DROP_COMMANDS, "value": 1.5}, "must be in [0, 1]"),
    ({"barrel_id": 1, "kind": faults.DELAY_COMMANDS, "value": math.nan}, "delay, s"),
    ({"barrel_id": 1, "kind": faults.SLIP_BURST, "value": -1.0}, "must be > 0"),
    ({"barrel_id": 1, "kind": faults.MOTOR_POWER_CUT, "duration": -1.0}, "duration must be"),
    ({"barrel_id": 1, "kind": faults.DISPLACE, "pose": (math.inf, 0, 0)}, "pose must be finite"),
])
def test_invalid_fault_requests_change_nothing(kw, text):
    plant, inj = _injector()
    before = plant.pose.copy()
    with pytest.raises(FaultError, match=text.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        inj.inject(0.0, **kw)
    assert np.array_equal(plant.pose, before) and inj.active == []
    assert not plant.faults.motor_off.any() and inj.radios[1].drop == 0.0


# -- live: the same features through the running graph --------------------------------------

@pytest.mark.graph
def test_live_faults_events_and_clipped_commands(tmp_path, ros_domain):
    """A lock-step run (--rtf 0) with an idle lead; the test sends barrel 2's commands through the radio model.
    Barrel 2 acknowledges a HOLD; then the radio drops every command to it (it acknowledges nothing more);
    barrel 1 displaced onto barrel 2 gives a contact event; an out-of-range wheel command is counted."""
    import rclpy
    import rclpy.executors

    from rsb_common.integrity import seal_command
    from rsb_common.ros_adapter import qos_profile
    from rsb_msgs.msg import BarrelCommand, BarrelStatus, WheelCommand

    bag = tmp_path / "bag"
    proc = start_run(bag, "--barrels", 2, "--duration", 30, "--rtf", 0)
    info = wait_for_json(tmp_path / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    for line in proc.stdout:
        if "starting sim time" in line:
            break
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=info["domain_id"])
    node = rclpy.create_node("fault_probe", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    rel = qos_profile("reliable")
    client = node.create_client(InjectFault, topics.SIM_FAULT_SERVICE)
    bad = node.create_publisher(WheelCommand, topics.barrel_topic(2, "wheel_cmd"), rel)
    radio2 = node.create_publisher(BarrelCommand, topics.RADIO_PREFIX + topics.barrel_topic(2, "command"), rel)
    acked = {}
    node.create_subscription(BarrelStatus, topics.barrel_topic(2, "status"),
                             lambda m: acked.__setitem__(m.barrel_id, m.last_accepted_seq), rel)
    sc_pose2 = (5.2, -3.8)                                        # barrel 2 in default.yaml

    def send(seq):
        cmd = BarrelCommand(barrel_id=2, seq=seq, mode=BarrelCommand.MODE_HOLD, duration=0.0)
        cmd.header.frame_id = topics.MAP_FRAME
        cmd.measured_pose.x, cmd.measured_pose.y = sc_pose2
        cmd.waypoint.x, cmd.waypoint.y = sc_pose2
        radio2.publish(seal_command(cmd))

    def spin_until(cond, timeout):
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return cond()

    def call(**kw):
        assert client.wait_for_service(timeout_sec=20)
        req = InjectFault.Request(**{k: v for k, v in kw.items() if k != "pose"})
        if "pose" in kw:
            req.pose.x, req.pose.y, req.pose.yaw = kw["pose"]
        fut = client.call_async(req)
        executor.spin_until_future_complete(fut, timeout_sec=20)
        return fut.result()

    try:
        assert spin_until(lambda: radio2.get_subscription_count() >= 2, 20)   # the radio model and the recorder
        assert publish_until(lambda: send(1), lambda: acked.get(2) == 1, spin_until, timeout=20.0), acked   # before the fault
        res = call(barrel_id=2, kind=InjectFault.Request.DROP_COMMANDS, value=1.0)
        assert res.success, res.message
        send(2)
        send(3)
        res = call(barrel_id=7, kind=InjectFault.Request.MOTOR_POWER_CUT)
        assert not res.success and "barrel_id 7 is not simulated" in res.message
        res = call(barrel_id=1, kind=InjectFault.Request.DISPLACE, pose=(sc_pose2[0] + 0.3, sc_pose2[1], 0.0))
        assert res.success and "displaced" in res.message
        # sim_node and the recorder: the recorder alone must not count as the sim having matched this writer
        assert spin_until(lambda: bad.get_subscription_count() >= 2, 20)
        bad.publish(WheelCommand(barrel_id=2, left=100, right=-7))
        spin_until(lambda: False, 1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    events = [m for _, _, m in bag_messages(bag, topics.SIM_EVENTS)]
    kinds = [(e.kind, list(e.barrel_ids)) for e in events]
    assert (SimEvent.FAULT_INJECTED, [2]) in kinds and (SimEvent.CONTACT, [1, 2]) in kinds
    statuses = [m.last_accepted_seq for _, _, m in bag_messages(bag, topics.barrel_topic(2, "status"))]
    assert max(statuses) == 1                                    # seq 2 and 3 were dropped by the radio
    diags = [kv for _, _, d in bag_messages(bag, topics.DIAGNOSTICS) for st in d.status if st.name == "sim"
             for kv in st.values]
    # The radio model's own count: seq 1 (as often as it was sent before its acknowledgement) was delivered,
    # seq 2 and 3 reached the radio and were dropped. (Not judged from the bag: the recorder's volatile reader
    # may match this probe's late-created writer after it has published.)
    radio = [kv.value for kv in diags if kv.key == "barrel_2.radio"]
    sent, dropped, delivered = (int(w) for w in re.fullmatch(r"sent (\d+), dropped (\d+), delivered (\d+)",
                                                                  radio[-1]).groups())
    assert dropped == 2 and delivered >= 1 and sent == delivered + dropped, radio[-1]
    clipped = max(int(kv.value) for kv in diags if kv.key == "barrel_2.clipped_commands")
    assert clipped == 1
    rtf = [float(kv.value) for kv in diags if kv.key == "real_time_factor_achieved" and kv.value != "-"]
    assert rtf and rtf[-1] > 1.0, rtf                         # lock-step runs faster than real time here
    assert sys.platform.startswith("linux")
