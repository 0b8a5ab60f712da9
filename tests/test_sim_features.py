"""Simulator features through a live run: world events, the radio model and fault injection in the graph."""
from __future__ import annotations

import re
import sys
import time

import pytest

from rsb_common import topics
from rsb_msgs.msg import SimEvent
from rsb_msgs.srv import InjectFault

from runhelpers import bag_messages, publish_until, start_run, wait_for_json


@pytest.mark.graph
def test_live_faults_events_and_clipped_commands(tmp_path, ros_domain):
    """A lock-step run (--rtf 0) with an idle lead; the test sends barrel 2's commands through the radio model.
    Barrel 2 acknowledges a HOLD; then the radio drops every command to it (it acknowledges nothing more);
    barrel 1 displaced onto barrel 2 gives a contact event; an out-of-range wheel command is counted."""
    import rclpy
    import rclpy.executors
    from diagnostic_msgs.msg import DiagnosticArray

    from rsb_common.integrity import load_key, seal_command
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
    sim_diag = {}                                                  # the sim's newest /diagnostics values, live
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                             lambda d: sim_diag.update({kv.key: kv.value for st in d.status if st.name == "sim"
                                                        for kv in st.values}), qos_profile("reliable", depth=100))
    sc_pose2 = (5.2, -3.8)                                        # barrel 2 in default.yaml
    key, session, boot = load_key(info["key_file"]), time.time_ns(), {}   # the run's key: this probe is the lead
    node.create_subscription(BarrelStatus, topics.barrel_topic(2, "status"),
                             lambda m: boot.__setitem__(2, m.boot_id), rel)

    def send(seq):
        cmd = BarrelCommand(barrel_id=2, session=session, barrel_boot=boot.get(2, 0), seq=seq,
                            mode=BarrelCommand.MODE_HOLD, duration=0.0)
        cmd.header.frame_id = topics.MAP_FRAME
        cmd.measured_pose.x, cmd.measured_pose.y = sc_pose2
        cmd.waypoint.x, cmd.waypoint.y = sc_pose2
        radio2.publish(seal_command(cmd, key))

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
        assert spin_until(lambda: radio2.get_subscription_count() >= 2 and 2 in boot, 20)   # radio model, recorder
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
        # the sim's own counts, read live (the recorder may fall behind a lock-step run at several times real time
        # and lose its last diagnostics): wait until they show the two dropped commands and the clipped one
        assert spin_until(lambda: int(sim_diag.get("barrel_2.clipped_commands", 0)) >= 1
                          and "dropped 2" in sim_diag.get("barrel_2.radio", ""), 20), sim_diag
        final = dict(sim_diag)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    events = [m for _, _, m in bag_messages(bag, topics.SIM_EVENTS)]
    kinds = [(e.kind, list(e.barrel_ids)) for e in events]
    recorder_log = (tmp_path / "bag.logs" / "rsb_recorder.log").read_text()
    sim_log = (tmp_path / "bag.logs" / "sim_node.log").read_text()
    assert (SimEvent.FAULT_INJECTED, [2]) in kinds and (SimEvent.CONTACT, [1, 2]) in kinds, (
        kinds, recorder_log[-2000:], sim_log[-2000:])
    statuses = [m.last_accepted_seq for _, _, m in bag_messages(bag, topics.barrel_topic(2, "status"))]
    assert max(statuses) == 1                                    # seq 2 and 3 were dropped by the radio
    diags = [kv for _, _, d in bag_messages(bag, topics.DIAGNOSTICS) for st in d.status if st.name == "sim"
             for kv in st.values]
    # The radio model's own count: seq 1 (as often as it was sent before its acknowledgement) was delivered,
    # seq 2 and 3 reached the radio and were dropped.
    sent, dropped, delivered = (int(w) for w in re.fullmatch(r"sent (\d+), dropped (\d+), delivered (\d+)",
                                                                  final["barrel_2.radio"]).groups())
    assert dropped == 2 and delivered >= 1 and sent == delivered + dropped, final["barrel_2.radio"]
    assert int(final["barrel_2.clipped_commands"]) == 1
    rtf = [float(kv.value) for kv in diags if kv.key == "real_time_factor_achieved" and kv.value != "-"]
    assert rtf and rtf[-1] > 1.0, rtf                         # lock-step runs faster than real time here
    assert sys.platform.startswith("linux")
