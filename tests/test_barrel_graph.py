"""Issue 4 integration: the real sim_node and barrel_node processes, with this test as the lead (heartbeat and one
MOVE of 1 m forward and 1 m left in 5 s); the barrel reaches the waypoint.

The sim runs the calibrated robot's dynamics (friction, backlash) with its odometry error sources off: this test
is about the control path through the graph, so it asks for the thesis's single-move figure, under 10 cm (Fig. 6-2;
the issue asks for 15 cm; measured 5.4 cm revised with the cubic law, 0.9 cm tracking with the trapezoid). With
the calibrated odometry errors a single run's error is one draw of the repeat experiment's distribution (mean
10.1-11.1 cm for revised), measured there over 100 runs."""
from __future__ import annotations

import math
import signal
import subprocess
import time
from dataclasses import fields

import pytest

from rsb_common import topics
from rsb_experiments.repeat_experiment import SCHEME_LAW
from rsb_sim.dynamics import OdometryErrors
from rsbtools import paths, rosenv

from runhelpers import publish_until

pytestmark = pytest.mark.graph


def _start(tmp_path, ros_domain, name, exe, *args):
    env = rosenv.ros_env(tmp_path / name, ros_domain)
    log = open(tmp_path / f"{name}.log", "w")
    return subprocess.Popen([str(paths.VENV / "bin" / exe), "--ros-args", *map(str, args)], env=env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(procs, tmp_path):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    return {f.stem: f.read_text()[-2000:] for f in tmp_path.glob("*.log")}


@pytest.mark.parametrize("scheme", ["revised", "tracking"])
def test_barrel_node_moves_one_barrel_through_the_graph(tmp_path, ros_domain, rclpy_context, scheme):
    import rclpy
    import rclpy.executors
    from geometry_msgs.msg import PoseArray
    from rosgraph_msgs.msg import Clock

    from rsb_common.integrity import load_key, new_key_file, seal_command, seal_heartbeat
    from rsb_common.ros_adapter import qos_profile
    from rsb_common.scenario import load_scenario
    from rsb_msgs.msg import BarrelCommand, BarrelStatus, Heartbeat

    start = load_scenario(paths.DEFAULT_SCENARIO).barrels[0]
    assert start.id == 1
    x0, y0, yaw0 = start.pose
    goal = (x0 + math.cos(yaw0) - math.sin(yaw0), y0 + math.sin(yaw0) + math.cos(yaw0))     # (1, 1) in {R}
    procs = [
        _start(tmp_path, ros_domain, "sim", "sim_node", "--params-file", paths.SRC / "rsb_sim/config/sim.yaml",
               "-p", f"scenario:={paths.DEFAULT_SCENARIO}", "-p", "barrel_count:=1",
               *(a for f in fields(OdometryErrors) if f.name != "seed" for a in ("-p", f"odometry.{f.name}:=0.0"))),
        _start(tmp_path, ros_domain, "barrel", "barrel_node", "--params-file", paths.SRC / "rsb_barrel/config/barrel.yaml",
               "-p", "barrel_id:=1", "-p", "use_sim_time:=true", "-p", f"scheme:={scheme}",
               "-p", f"key_file:={new_key_file(tmp_path / 'radio.key')}"),
    ]
    key, session = load_key(tmp_path / "radio.key"), time.time_ns()
    node = rclpy.create_node("test_lead", context=rclpy_context)
    ex = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    seen = {"clock": 0.0, "truth": None, "status": None}
    node.create_subscription(Clock, topics.CLOCK, lambda m: seen.update(clock=m.clock.sec + 1e-9 * m.clock.nanosec),
                             qos_profile("reliable"))
    node.create_subscription(PoseArray, topics.GROUND_TRUTH, lambda m: seen.update(truth=m.poses[0].position),
                             qos_profile("reliable"))
    node.create_subscription(BarrelStatus, topics.barrel_topic(1, "status"), lambda m: seen.update(status=m),
                             qos_profile("reliable"))
    hb_pub = node.create_publisher(Heartbeat, topics.HEARTBEAT, qos_profile("heartbeat"))
    cmd_pub = node.create_publisher(BarrelCommand, topics.barrel_topic(1, "command"), qos_profile("reliable"))
    counter = [0]

    def heartbeat():
        counter[0] += 1
        hb_pub.publish(seal_heartbeat(Heartbeat(session=session, counter=counter[0], run_enable=True), key))
    node.create_timer(0.1, heartbeat)

    def spin_until(cond, timeout):
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            assert all(p.poll() is None for p in procs), _stop(procs, tmp_path)
        return cond()

    try:
        assert spin_until(lambda: seen["status"] is not None and seen["truth"] is not None
                          and cmd_pub.get_subscription_count() > 0 and seen["clock"] > 1.0, 60), seen
        cmd = BarrelCommand(barrel_id=1, session=session, barrel_boot=seen["status"].boot_id, seq=1,
                            mode=BarrelCommand.MODE_MOVE, duration=5.0, use_waypoint_yaw=False,
                            time_law=SCHEME_LAW[scheme])         # each scheme under its own law, as the lead sends
        cmd.header.frame_id = topics.MAP_FRAME
        cmd.measured_pose.x, cmd.measured_pose.y, cmd.measured_pose.yaw = x0, y0, yaw0
        cmd.waypoint.x, cmd.waypoint.y = goal
        assert publish_until(lambda: cmd_pub.publish(seal_command(cmd, key)), lambda: seen["status"].last_accepted_seq == 1,
                             spin_until), seen["status"]      # a duplicate is rejected: it moves once
        t_cmd = seen["clock"]                      # accepted by now: the move ends 5 s after at the latest
        assert spin_until(lambda: seen["clock"] > t_cmd + 6.5, 30), seen["clock"]
        final = seen["truth"]
    finally:
        node.destroy_node()
        logs = _stop(procs, tmp_path)
    err = math.hypot(final.x - goal[0], final.y - goal[1])
    print(f"final error {err * 100:.1f} cm")
    assert err < 0.10, (err, logs)
    moved = math.hypot(final.x - x0, final.y - y0)
    assert moved > 1.2, moved                     # it really drove there (the chord is 1.41 m)
