"""barrel_node: ROS adapter of one barrel's LocalController (parameters, topics, timers, conversions).

Runs on sim time when use_sim_time is set. Modes: STOP, HOLD, MOVE (order-2 parabola, or order 3
with use_waypoint_yaw; the arc when the waypoint is abeam) and TURN_IN_PLACE, executed by the
scheme of the `scheme` parameter. A `relative` command (identification at start) moves in the
barrel's own frame without a lead fix.
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.node import Node

from rsb_common import topics
from rsb_common.integrity import RadioKeyError, load_key, seal_status
from rsb_common.ros_adapter import (
    ParameterInvalid,
    declare_params,
    log_at,
    planar_to_pose,
    pose_to_msg,
    qos_profile,
    require_positive,
    run_node,
)
from rsb_common.scenario import RobotParams
from rsb_msgs.msg import BarrelCommand, BarrelStatus, Heartbeat, WheelCommand, WheelState

from .command_check import CommandLimits
from .command_latency import LatencyLog
from .dead_reckoning import odometry_twist
from .local_controller import PARAMETERS, ControllerConfig, LocalController
from .radio_guard import RadioGuard
from .schemes import TrackingGains

MAX_BARREL_ID = 65535


DEFAULTS = {
    "control_period": 0.05, "kp": 20.0, "ki": 0.8, "kd": 5.0, "pid_form": "per_cycle",
    "scheme": "revised", "hold_deadband": 0.05, "tracking.k_x": 2.0, "tracking.k_y": 40.0, "tracking.k_psi": 6.0,
    "heartbeat_timeout": 0.5, "wheel_state_timeout": 0.5, "status_rate": 4.0, "odom_rate": 10.0,
    "wheel_radius": 0.10, "track_width": RobotParams.track_width, "max_segment_duration": 60.0,
    "max_segment_distance": 3.0, "discrepancy_threshold": 0.5, "catch_up_limit": 1.0, "key_file": "",
    "diagnostics_rate": 1.0,
}
# Latency kinds in the LatencyLog and /diagnostics: END_TO_END on sim time, from the lead's stamp to this
# barrel's callback (through the simulated radio, if any); LAST_HOP on the wall clock, from the DDS writer's
# source timestamp (the lead, or the sim's radio relay) to the callback.
END_TO_END, LAST_HOP = "command_latency_sim", "command_latency_last_hop_wall"


def barrel_params(node: Node, extra: dict) -> dict:
    """Declare and check the barrel parameters (DEFAULTS, and the node's own `extra`)."""
    p = declare_params(node, {**extra, **DEFAULTS})
    require_positive(p, ("control_period", "heartbeat_timeout", "wheel_state_timeout", "status_rate", "odom_rate",
                         "wheel_radius", "track_width", "max_segment_duration", "max_segment_distance",
                         "discrepancy_threshold", "diagnostics_rate"))
    if min(p["hold_deadband"], p["tracking.k_x"], p["tracking.k_y"], p["tracking.k_psi"]) < 0:
        raise ParameterInvalid("hold_deadband and the tracking.* gains must be >= 0")
    return p


def radio_key(node: Node, path: str) -> bytes | None:
    """The work zone's key from `key_file`, or None (logged as an error: the barrel then never arms)."""
    if not path:
        node.get_logger().error("no key_file parameter: without the work zone's radio key this barrel accepts no "
                                "command and never arms")
        return None
    try:
        return load_key(path)
    except RadioKeyError as exc:
        node.get_logger().error(f"{exc}: this barrel accepts no command and never arms")
        return None


def check_barrel_id(i: int) -> int:
    if not 1 <= i <= MAX_BARREL_ID:
        raise ParameterInvalid(f"barrel_id must be in 1..{MAX_BARREL_ID}, got {i}")
    return i


class BarrelPorts:
    """One barrel's LocalController and its topics on a node: the barrel's inputs in, its outputs out."""

    def __init__(self, node: Node, i: int, p: dict, key: bytes | None, latency: LatencyLog | None = None):
        self.node, self.barrel_id = node, i
        self.latency = latency if latency is not None else LatencyLog()
        self.key = key
        self._odom_prev = None           # (t, pose) of the last odometry published: its twist is taken since then
        self.guard = RadioGuard(key)
        limits = CommandLimits(max_duration=p["max_segment_duration"], max_segment_distance=p["max_segment_distance"])
        gains = TrackingGains(p["tracking.k_x"], p["tracking.k_y"], p["tracking.k_psi"])
        try:
            cfg = ControllerConfig(barrel_id=i, limits=limits, tracking=gains, **{k: p[k] for k in PARAMETERS})
        except ValueError as exc:
            raise ParameterInvalid(str(exc)) from exc
        self.ctl = LocalController(cfg)
        rel = qos_profile("reliable")
        self.status_pub = node.create_publisher(BarrelStatus, topics.barrel_topic(i, "status"), rel)
        self.odom_pub = node.create_publisher(Odometry, topics.barrel_topic(i, "odom"), rel)
        self.wheel_pub = node.create_publisher(WheelCommand, topics.barrel_topic(i, "wheel_cmd"), rel)
        node.create_subscription(BarrelCommand, topics.barrel_topic(i, "command"), self._on_command,
                                 qos_profile("radio_command", depth=topics.RADIO_QUEUE_DEPTH))
        node.create_subscription(WheelState, topics.barrel_topic(i, "wheel_state"), self._on_wheels, rel)

    def _now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _report(self) -> None:
        logger = self.node.get_logger()
        for level, text in self.ctl.log:
            text = f"barrel {self.barrel_id}: {text}" if self.node.get_name() != f"barrel_{self.barrel_id}" else text
            if level == "warn":     # rejections: a flood of them is counted in the status, logged once a second
                logger.warning(text, throttle_duration_sec=1.0)
            else:
                log_at(logger, level, text)
        self.ctl.log.clear()

    # -- inputs -------------------------------------------------------------------------------
    def on_heartbeat(self, msg: Heartbeat) -> None:
        now = self._now()
        if now == 0.0:
            # On sim time before this node's first /clock (a barrel started, or restarted, into a running graph):
            # a heartbeat taken now would be timed at 0, and the first control cycle on the real time would trip
            # the watchdog for good. Not taken; the next one comes 20 ms later.
            return
        self.guard.deliver_heartbeat(self.ctl, now, msg)

    def _on_wheels(self, msg: WheelState) -> None:
        if msg.barrel_id == self.barrel_id:
            self.ctl.on_wheels(self._now(), msg.left_angle, msg.right_angle)

    def _on_command(self, cmd: BarrelCommand, info: dict) -> None:
        """A command from the radio; info: rclpy's MessageInfo (two parameters: rclpy passes it)."""
        now = self._now()
        if info.get("source_timestamp"):
            self.latency.add(LAST_HOP, (time.time_ns() - info["source_timestamp"]) * 1e-9)
        if now > 0.0:
            self.latency.add(END_TO_END, now - (cmd.header.stamp.sec + cmd.header.stamp.nanosec * 1e-9))
        verdict = self.guard.deliver_command(self.ctl, now, cmd)
        self._report()
        if self.guard.answer_now(now, verdict):
            self.publish_status()

    # -- control cycle and outputs ------------------------------------------------------------
    def control(self) -> None:
        left, right = self.ctl.step(self._now())
        self._report()
        cmd = WheelCommand(barrel_id=self.barrel_id, left=left, right=right)
        cmd.header.stamp = self.node.get_clock().now().to_msg()
        cmd.header.frame_id = topics.barrel_frame(self.barrel_id)
        self.wheel_pub.publish(cmd)

    def publish_status(self) -> None:
        c, g = self.ctl, self.guard
        s = BarrelStatus(barrel_id=self.barrel_id, last_accepted_seq=c.last_accepted_seq,
                         last_rejected_seq=c.last_rejected_seq, last_reject_reason=c.last_reject_reason,
                         last_reject_detail=c.last_reject_detail, state=c.state,
                         fault_flags=c.fault_flags | (BarrelStatus.FAULT_NO_KEY if self.key is None else 0),
                         boot_id=g.boot_id, session=g.session, commands_rejected=g.commands_rejected,
                         heartbeats_rejected=g.heartbeats_rejected, auth_rejected=g.auth_rejected)
        s.header.stamp = self.node.get_clock().now().to_msg()
        s.header.frame_id = topics.MAP_FRAME
        pose_to_msg(c.odom.pose, s.odom_pose)
        self.status_pub.publish(seal_status(s, self.key))

    def publish_odom(self) -> None:
        now = self.node.get_clock().now()
        o = Odometry()
        o.header.stamp = now.to_msg()
        o.header.frame_id = topics.barrel_odom_frame(self.barrel_id)     # REP-105: continuous, never reset
        o.child_frame_id = topics.barrel_frame(self.barrel_id)
        pose = self.ctl.odom_continuous.pose
        o.pose.pose = planar_to_pose(*pose)
        t = now.nanoseconds * 1e-9
        if self._odom_prev is not None and t > self._odom_prev[0]:       # twist in the child frame since the last
            v, w = odometry_twist(self._odom_prev[1], pose, t - self._odom_prev[0])
            o.twist.twist.linear.x, o.twist.twist.angular.z = v, w
        self._odom_prev = (t, pose)
        self.odom_pub.publish(o)


def create_timers(node: Node, p: dict, ports: list) -> None:
    """The heartbeat subscription and the control, status and odometry timers, each serving every barrel."""
    node.create_subscription(Heartbeat, topics.HEARTBEAT, lambda m: [b.on_heartbeat(m) for b in ports],
                             qos_profile("heartbeat", depth=topics.RADIO_QUEUE_DEPTH))
    node.create_timer(p["control_period"], lambda: [b.control() for b in ports])
    node.create_timer(1.0 / p["status_rate"], lambda: [b.publish_status() for b in ports])
    node.create_timer(1.0 / p["odom_rate"], lambda: [b.publish_odom() for b in ports])
    diag = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos_profile("reliable"))
    node.create_timer(1.0 / p["diagnostics_rate"], lambda: diag.publish(latency_diagnostics(node, ports[0].latency)))


def latency_diagnostics(node: Node, log: LatencyLog) -> DiagnosticArray:
    """The node's command latencies as one DiagnosticStatus named after the node (count, p50/p99/max in ms)."""
    values = []
    for kind in (END_TO_END, LAST_HOP):
        values += [KeyValue(key=f"{kind}_{k}", value=f"{v:.3f}" if isinstance(v, float) else str(v))
                   for k, v in log.summary(kind).items()]
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    arr.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name=node.get_name(), hardware_id=node.get_name(),
                                   message="command latency", values=values)]
    return arr


class BarrelNode(Node):
    """One barrel, as on a real robot."""

    def __init__(self, name: str = "barrel_node"):
        super().__init__(name)
        p = barrel_params(self, {"barrel_id": 0})
        self.barrel_id = check_barrel_id(p["barrel_id"])
        self.ports = BarrelPorts(self, self.barrel_id, p, radio_key(self, p["key_file"]))
        self.ctl = self.ports.ctl
        create_timers(self, p, [self.ports])
        self.get_logger().info(f"barrel {self.barrel_id} up: {p['scheme']} scheme, control "
                               f"{1 / p['control_period']:.0f} Hz, PID Kp={p['kp']} Ki={p['ki']} Kd={p['kd']} "
                               f"({p['pid_form']}), heartbeat timeout {p['heartbeat_timeout']} s")


def _make_node() -> BarrelNode:
    """Name the node barrel_<id> (unless __node is remapped) so several barrels never share a name."""
    probe = Node("barrel_node")
    barrel_id = probe.declare_parameter("barrel_id", 0).value
    name = probe.get_name()
    probe.destroy_node()
    return BarrelNode(name if name != "barrel_node" else f"barrel_{barrel_id}")


def main(args=None) -> int:
    return run_node(_make_node, args, name="barrel_node")


if __name__ == "__main__":
    raise SystemExit(main())
