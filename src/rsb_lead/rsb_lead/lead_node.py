"""lead_node: the shepherd; localizes the barrels in the laser scan, plans, sends every barrel its segment each period, monitors, and holds the heartbeat.

Thin rclpy adapter around rsb_lead.localization (Localizer), rsb_lead.deployment (Deployment:
identify, plan, execute, correct), rsb_lead.planner (in a worker thread: planning takes seconds
and the heartbeat must not wait) and rsb_lead.broadcast (sequence numbers, acknowledgements,
retransmission). Operator interface (std_srvs/Trigger): /lead/deploy (the scenario's goal),
/lead/retrieve (back to the start poses), /lead/stop and /lead/resume (heartbeat run-enable).
A deployment that stops (deviation, a barrel lost from view, a barrel's fault) turns run-enable off.
"""
from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from rsb_common import time_law, topics
from rsb_common.integrity import seal_command, seal_heartbeat
from rsb_common.ros_adapter import (
    ParameterInvalid,
    declare_params,
    log_at,
    pose_to_msg,
    qos_profile,
    require_positive,
    run_node,
    scenario_from_params,
)
from rsb_msgs.msg import BarrelCommand, BarrelStatus, Heartbeat

from .command_link import Link
from .deployment import DONE, FAILED, IDLE, STOP_FAULTS, STOPPED, DeployConfig, Deployment
from .localization import DetectorParams, Localizer
from .planner import config_for, plan_document, plan_scenario, with_targets


class LeadNode(Node):
    def __init__(self):
        super().__init__("lead_node")
        p = self._params()
        self.scenario = scenario_from_params(p)
        self.p = p
        self.ids = self.scenario.barrel_ids()
        self.links = {i: Link(i) for i in self.ids}
        self.status = {}                 # latest BarrelStatus per barrel
        self.last_cmd = {}
        self.run_enable = True
        self.reenable_until = None       # while set, run_enable is held false to re-arm latched barrels
        self.stop_reason = ""
        self.hb_counter = 0
        self.scans = 0
        self.localizer = Localizer(self.scenario.laser.pose, DetectorParams(radius=self.scenario.robot.radius))
        law = p["time_law_code"]                        # one law for the plan and every command
        self.planner_cfg = config_for(self.scenario, period=p["command_period"], time_law=law)
        self.deploy_cfg = DeployConfig(period=p["command_period"], time_law=law, deviation_limit=p["deviation_limit"],
                                       final_tolerance=p["final_tolerance"], max_corrections=p["max_corrections"],
                                       gate=p["association_gate"])
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="planner")
        self.deployment = Deployment(self.ids, self.deploy_cfg, self._planner_for(None), self.scenario.world.work_area)
        self._phase_published = None
        self._plan_published = None

        rel = qos_profile("reliable")
        self.hb_pub = self.create_publisher(Heartbeat, topics.HEARTBEAT, qos_profile("heartbeat"))
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, rel)
        self.plan_pub = self.create_publisher(String, topics.LEAD_PLAN, qos_profile("latched"))
        self.state_pub = self.create_publisher(String, topics.LEAD_STATE, qos_profile("latched"))
        self.fix_pub = self.create_publisher(PoseArray, topics.LEAD_FIXES, rel)
        self.marker_pub = self.create_publisher(MarkerArray, topics.LEAD_MARKERS, rel)
        self.cmd_pubs = {i: self.create_publisher(BarrelCommand, p["command_topic_prefix"]
                                                  + topics.barrel_topic(i, "command"), rel) for i in self.ids}
        for i in self.ids:
            self.create_subscription(BarrelStatus, topics.barrel_topic(i, "status"),
                                     lambda m, i=i: self._on_status(i, m), rel)
            self.create_subscription(Odometry, topics.barrel_topic(i, "odom"), lambda m, i=i: self._on_odom(i, m), rel)
        self.create_subscription(LaserScan, topics.SCAN, self._on_scan, qos_profile("sensor"))
        self.create_service(Trigger, "/lead/stop", self._on_stop)
        self.create_service(Trigger, "/lead/resume", self._on_resume)
        self.create_service(Trigger, topics.LEAD_DEPLOY_SERVICE, self._on_deploy)
        self.create_service(Trigger, topics.LEAD_RETRIEVE_SERVICE, self._on_retrieve)
        self.create_timer(1.0 / p["heartbeat_rate"], self._heartbeat)
        self.create_timer(0.1, self._tick)
        self.create_timer(min(p["ack_timeout"], p["command_period"]) / 4.0, self._retransmit)
        self.create_timer(1.0 / p["diagnostics_rate"], self._diagnostics)
        self.create_timer(1.0, self._markers)
        self._autostart = p["autostart"]
        self._publish_state()
        self.get_logger().info(f"lead up: barrels {self.ids}, commands every {p['command_period']} s, "
                               f"heartbeat {p['heartbeat_rate']} Hz, autostart {p['autostart']}")

    def _params(self) -> dict:
        defaults = {"scenario": "", "barrel_count": 0, "command_period": 5.0, "heartbeat_rate": 10.0,
                    "ack_timeout": 1.0, "max_retransmissions": 3, "diagnostics_rate": 1.0,
                    "reenable_pulse": 0.5, "command_topic_prefix": "", "autostart": True,
                    "deviation_limit": 0.5, "final_tolerance": 0.05, "max_corrections": 3, "association_gate": 0.5,
                    "time_law": "trapezoid"}
        p = declare_params(self, defaults)
        require_positive(p, ("command_period", "heartbeat_rate", "ack_timeout", "diagnostics_rate", "reenable_pulse",
                             "deviation_limit", "final_tolerance", "association_gate"))
        if p["max_retransmissions"] < 0:
            raise ParameterInvalid(f"max_retransmissions must be >= 0, got {p['max_retransmissions']}")
        if p["max_corrections"] < 0:
            raise ParameterInvalid(f"max_corrections must be >= 0, got {p['max_corrections']}")
        try:
            p["time_law_code"] = time_law.law_from_name(p["time_law"])
        except ValueError as exc:
            raise ParameterInvalid(str(exc)) from None
        return p

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _planner_for(self, targets):
        """A planner callable for Deployment: runs plan_scenario in the worker thread, returns its future."""
        scenario = self.scenario if targets is None else with_targets(self.scenario, targets)
        return lambda starts: self.pool.submit(plan_scenario, scenario, self.planner_cfg, starts)

    # -- heartbeat and operator interface -----------------------------------------------------
    def _heartbeat(self) -> None:
        if self.reenable_until is not None and self._now() >= self.reenable_until:
            self.reenable_until, self.run_enable = None, True
            self.get_logger().info("run-enable on: team re-armed")
        self.hb_counter += 1
        hb = Heartbeat(counter=self.hb_counter, run_enable=self.run_enable)
        hb.header.stamp = self.get_clock().now().to_msg()
        self.hb_pub.publish(seal_heartbeat(hb))

    def global_stop(self, reason: str) -> None:
        if self.run_enable or self.reenable_until is not None:
            self.get_logger().error(f"GLOBAL STOP: {reason}")
        self.run_enable, self.reenable_until, self.stop_reason = False, None, reason
        self.deployment.stop(self._now(), reason)

    def _on_stop(self, request, response):
        self.global_stop("operator request")
        response.success, response.message = True, "run-enable off"
        return response

    def _on_resume(self, request, response):
        # Hold run-enable off for a moment, then on: the rising edge clears every barrel's latch.
        self.run_enable, self.stop_reason = False, ""
        self.reenable_until = self._now() + self.p["reenable_pulse"]
        response.success, response.message = True, f"run-enable on in {self.p['reenable_pulse']} s"
        return response

    def _start(self, targets, what: str):
        if self.deployment.phase not in (IDLE, DONE, FAILED, STOPPED):
            return False, f"a deployment is running ({self.deployment.phase})"
        old = self.deployment
        self.deployment = Deployment(self.ids, self.deploy_cfg, self._planner_for(targets), self.scenario.world.work_area)
        problem = self._goal_problem(targets)
        if problem:
            self.deployment.start(self._now())
            self.deployment._fail(self._now(), problem)        # checked before any barrel moves
            return False, problem
        known = old.tracks if old.phase in (DONE, FAILED, STOPPED) else None   # no identification again
        self.deployment.start(self._now(), known)
        return True, f"{what} started"

    def _goal_problem(self, targets) -> str:
        """Why the goal cannot be planned, checked before any barrel is commanded ('' if it can)."""
        from .planner import choose_targets
        if targets is not None:
            return ""
        try:
            choose_targets(self.scenario, self.planner_cfg)
        except ValueError as exc:
            return f"the goal cannot be planned: {exc}"
        return ""

    def _on_deploy(self, request, response):
        response.success, response.message = self._start(None, "deployment")
        return response

    def _on_retrieve(self, request, response):
        response.success, response.message = self._start({b.id: b.pose[:2] for b in self.scenario.barrels}, "retrieval")
        return response

    # -- inputs ------------------------------------------------------------------------------
    def _on_status(self, i: int, msg: BarrelStatus) -> None:
        if msg.barrel_id != i:
            return
        self.status[i] = msg
        self.links[i].acknowledge(msg.last_accepted_seq, msg.last_rejected_seq, msg.last_reject_detail)
        if msg.fault_flags & STOP_FAULTS:
            self.global_stop(f"barrel {i} reports fault flags 0x{msg.fault_flags:x}")

    def _on_odom(self, i: int, msg: Odometry) -> None:
        q = msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        self.deployment.on_odom(i, (msg.pose.pose.position.x, msg.pose.pose.position.y, yaw))

    def _on_scan(self, msg: LaserScan) -> None:
        self.scans += 1
        now = self._now()
        res = self.localizer.detect(msg.ranges, msg.angle_min, msg.angle_max, msg.angle_increment, msg.range_min,
                                    msg.range_max)
        self.deployment.on_scan(now, res.detections)
        fixes = PoseArray()
        fixes.header.stamp, fixes.header.frame_id = msg.header.stamp, topics.MAP_FRAME
        for i in self.ids:
            tr = self.deployment.tracks[i]
            pose = Pose()
            fresh = tr.fix is not None and abs(tr.fix_time - now) < 1e-9
            pose.position.x, pose.position.y = (tr.fix if fresh else (math.nan, math.nan))
            yaw = tr.heading.heading if tr.heading.heading is not None else 0.0
            pose.orientation.z, pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
            fixes.poses.append(pose)
        self.fix_pub.publish(fixes)

    # -- the deployment ----------------------------------------------------------------------
    def _tick(self) -> None:
        now = self._now()
        if self._autostart and now > 0.0:
            self._autostart = False
            ok, message = self._start(None, "deployment")
            if not ok:
                self.get_logger().error(f"deployment refused: {message}")
        for cmd in self.deployment.tick(now):
            self._send(cmd)
        self._report()
        if self.deployment.phase == STOPPED and self.run_enable:
            self.global_stop(self.deployment.reason)

    def _send(self, c) -> None:
        link = self.links[c.barrel_id]
        if link.seq and not link.acknowledged:
            self.get_logger().warn(f"barrel {c.barrel_id}: seq {link.seq} never acknowledged")
        cmd = BarrelCommand(barrel_id=c.barrel_id, seq=link.issue(self._now()), mode=c.mode, duration=float(c.duration),
                            use_waypoint_yaw=c.use_waypoint_yaw, relative=c.relative, time_law=c.time_law)
        cmd.header.stamp = self.get_clock().now().to_msg()
        cmd.header.frame_id = topics.MAP_FRAME
        pose_to_msg(c.measured, cmd.measured_pose)
        pose_to_msg(c.waypoint, cmd.waypoint)
        self.last_cmd[c.barrel_id] = seal_command(cmd)
        self.cmd_pubs[c.barrel_id].publish(self.last_cmd[c.barrel_id])

    def _retransmit(self) -> None:
        now = self._now()
        for i, link in self.links.items():
            if i in self.last_cmd and link.due_for_retransmission(now, self.p["ack_timeout"], self.p["max_retransmissions"]):
                link.retransmitted()
                self.cmd_pubs[i].publish(self.last_cmd[i])

    def _report(self) -> None:
        d = self.deployment
        for level, text in d.log:
            log_at(self.get_logger(), level, text)
        d.log.clear()
        if d.plan is not None and self._plan_published is not d.plan:
            self._plan_published = d.plan
            doc = plan_document(d.plan)
            doc["t0"] = d.t0
            self.plan_pub.publish(String(data=json.dumps(doc)))
        if self._phase_published != d.phase:
            self._publish_state()

    def _publish_state(self) -> None:
        d = self.deployment
        self._phase_published = d.phase
        doc = {"phase": d.phase, "reason": d.reason, "time": self._now(), "max_deviation_m": d.max_deviation,
               "final_errors_m": {str(k): v for k, v in d.final_errors.items()},
               "plan_t0": d.t0}
        self.state_pub.publish(String(data=json.dumps(doc)))

    # -- monitoring output -------------------------------------------------------------------
    def _markers(self) -> None:
        arr = MarkerArray()
        stamp = self.get_clock().now().to_msg()
        d = self.deployment
        if d.plan is not None:
            for i, b in d.plan.plan.barrels.items():
                m = Marker(ns="plan", id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
                m.header.stamp, m.header.frame_id = stamp, topics.MAP_FRAME
                m.scale.x, m.color.g, m.color.a = 0.03, 0.8, 1.0
                m.pose.orientation.w = 1.0
                m.points = [Point(x=float(x), y=float(y)) for x, y in b.path.table_xy[::10]]
                arr.markers.append(m)
        for i, tr in d.tracks.items():
            if tr.fix is None:
                continue
            m = Marker(ns="fixes", id=i, type=Marker.CYLINDER, action=Marker.ADD)
            m.header.stamp, m.header.frame_id = stamp, topics.MAP_FRAME
            m.pose.position.x, m.pose.position.y = float(tr.fix[0]), float(tr.fix[1])
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = 2 * self.scenario.robot.radius
            m.scale.z, m.color.r, m.color.a = 0.1, 1.0, 0.6
            arr.markers.append(m)
        self.marker_pub.publish(arr)

    def _diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        d = self.deployment
        lead = DiagnosticStatus(name="lead", hardware_id="lead")
        lead.level = DiagnosticStatus.OK if self.run_enable else DiagnosticStatus.ERROR
        lead.message = (f"{d.phase}" + (f": {d.reason}" if d.reason else "")) if self.run_enable else \
            f"stopped: {self.stop_reason or 're-arming'}"
        lead.values = [KeyValue(key="phase", value=d.phase), KeyValue(key="scans_received", value=str(self.scans)),
                       KeyValue(key="heartbeat_counter", value=str(self.hb_counter)),
                       KeyValue(key="max_deviation_m", value=f"{d.max_deviation:.3f}")]
        arr.status.append(lead)
        now = self._now()
        for i in self.ids:
            link, st, tr = self.links[i], self.status.get(i), d.tracks[i]
            s = DiagnosticStatus(name=f"barrel_{i}", hardware_id=f"barrel_{i}")
            if st is None:
                s.level, s.message = DiagnosticStatus.WARN, "no status yet"
            elif st.fault_flags & STOP_FAULTS or st.state == BarrelStatus.STATE_FAULT:
                s.level, s.message = DiagnosticStatus.ERROR, f"fault flags 0x{st.fault_flags:x}"
            else:
                s.level, s.message = DiagnosticStatus.OK, f"state {st.state}"
            s.values = [KeyValue(key="seq", value=str(link.seq)),
                        KeyValue(key="acked_seq", value=str(link.acked_seq)),
                        KeyValue(key="retransmissions", value=str(link.total_retransmissions)),
                        KeyValue(key="rejected", value=str(len(link.rejected))),
                        KeyValue(key="fix_age_s", value=f"{now - tr.fix_time:.2f}" if tr.fix is not None else "-")]
            arr.status.append(s)
        self.diag_pub.publish(arr)

    def destroy_node(self):
        self.pool.shutdown(wait=False, cancel_futures=True)
        return super().destroy_node()


def main(args=None) -> int:
    return run_node(LeadNode, args, name="lead_node")


if __name__ == "__main__":
    raise SystemExit(main())
