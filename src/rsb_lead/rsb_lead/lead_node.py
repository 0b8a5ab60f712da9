"""lead_node: the shepherd; localizes the barrels in the laser scan, plans, sends every barrel its segment each period, monitors, and holds the heartbeat.

Thin rclpy adapter around rsb_lead.localization (Localizer), rsb_lead.deployment (Deployment:
identify, plan, execute, correct), rsb_lead.planner (in the worker: planning takes seconds
and the heartbeat must not wait) and rsb_lead.broadcast (sequence numbers, acknowledgements,
retransmission). Operator interface: the rsb_msgs/Deploy action on /lead/deploy (the scenario's goal,
back to the start poses, or given targets; feedback while it runs; cancel = a controlled stop) and the
std_srvs/Trigger services /lead/stop and /lead/resume (heartbeat run-enable, at once). The lead publishes
rsb_msgs/LeadState and rsb_msgs/Plan (latched). A deployment that stops (deviation, a barrel lost from view,
a barrel's fault) turns run-enable off. Every goal check, every plan and the Plan message's serialization
run in the worker, a separate process (a thread would share the interpreter lock with the executor and
delay the heartbeat while the planner computes); the main executor polls their futures. The heartbeat has a
node of its own, `lead_heartbeat`, spun by its own executor in its own thread with its own /clock subscription:
a long callback of the main executor (a scan, the plan's publication) never holds a heartbeat back.

With a `lead:` block in the scenario the lead drives the shoulder (rsb_lead.stationed_deployment): the worker
plans its stations (station_plan.plan_with_stations), the lead sends its base each station's x on
/lead/goal_pose (1 Hz while it drives), takes its own pose from /lead/pose, localizes itself at each station
(published on /lead/localized_pose) and reads each scan with the laser where it estimates it to be. With
goal.moving_zone, a Deploy goal of KIND_ADVANCE on the deployed closure runs rsb_lead.zone_sequence: each shift when
due, its steps planned in the worker (station_plan.plan_moves), the rearmost device loaded and set down again by the
base's loader (the rsb_msgs/Load action on /lead/loader), and the activity area on /lead/markers.
"""
from __future__ import annotations

import math
import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    Pose,
    PoseArray,
    PoseStamped,
    PoseWithCovarianceStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from rsb_common import time_law, topics
from rsb_common.integrity import RadioKeyError, load_key, seal_command, seal_heartbeat, status_authentic
from rsb_common.ros_adapter import (
    ParameterInvalid,
    covariance36,
    declare_params,
    log_at,
    planar_covariance,
    planar_to_pose,
    pose_to_msg,
    pose_to_planar,
    qos_profile,
    require_positive,
    run_node,
    scenario_from_params,
)
from rsb_msgs.action import Deploy, Load
from rsb_msgs.msg import BarrelCommand, BarrelStatus, Heartbeat, LeadState
from rsb_msgs.msg import Plan as PlanMsg

from . import formation_guard as fg
from .command_link import Link
from .coordination_space import MODES
from .deployment import ACTIVE, DONE, FAILED, IDLE, STOP_FAULTS, STOPPED, DeployConfig, Deployment
from .drive_through import DriveThroughDeployment
from .lead_interfaces import (
    ENDED,
    PHASE_CODES,
    barrel_progress,
    from_time,
    plan_bytes,
    scene_markers,
    state_message,
    to_time,
)
from .localization import DetectorParams, Localizer
from .moving_zone import plan_moving_zone
from .planner import choose_targets, config_for, plan_scenario, with_targets
from .station_plan import plan_moves, plan_step, plan_with_stations
from .stationed_deployment import StationedDeployment
from .zone_sequence import ZoneSequence

GOAL_PERIOD = 1.0            # s of lead time between repeats of the lead base's goal while it drives
GOAL_POLL_PERIOD = 0.05       # s, how often a Deploy goal's coroutine looks at the deployment
FEEDBACK_PERIOD = 0.5     # s of lead time between Deploy feedback messages (and on every phase change)
# Rejections that are not the barrel refusing a command of ours: a corrupt copy, or a stranger's message with our seq
# (a forger can race the lead for its next seq); the retransmission settles those.
NOT_A_REFUSAL = (BarrelStatus.REJECT_INTEGRITY, BarrelStatus.REJECT_AUTHENTICATION, BarrelStatus.REJECT_REPLAY,
                 BarrelStatus.REJECT_STALE_SEQ, BarrelStatus.REJECT_DUPLICATE_SEQ)
STATIONED = (StationedDeployment, DriveThroughDeployment)   # a lead's deployment (or retrieval) of the closure
DRIVING = (*STATIONED, ZoneSequence)                # what a lead that drives the shoulder runs
LEAD_MODES = ("stop", "drive")                      # lead_mode: stand at each station, or drive through
ZONE = "moving zone"



def stationed_goal(scenario, retrieve: bool, mode: str = "stop") -> tuple:
    """(the stationed plan, "") of the scenario's goal, or of its retrieval (always standing at its stations), or
    (None, why not): in the worker. mode: the lead's, "stop" or "drive"."""
    try:
        plan = plan_with_stations(scenario, None, retrieve, mode="stop" if retrieve else mode)
    except ValueError as exc:
        return None, str(exc)
    if not plan.report["ok"]:
        return None, "the stationed plan is invalid: " + "; ".join(plan.report["problems"])
    return plan, ""


def zone_goal(scenario, deployed: dict) -> tuple:
    """(the moving zone of the deployed closure, "") or (None, why not): in the worker. deployed: id -> target."""
    try:
        return plan_moving_zone(scenario, deployed), ""
    except ValueError as exc:
        return None, str(exc)


class LeadNode(Node):
    def __init__(self):
        super().__init__("lead_node")
        p = self._params()
        self.scenario = scenario_from_params(p)
        self.p = p
        if not p["key_file"]:
            raise ParameterInvalid("key_file is empty: the lead needs the work zone's radio key to command barrels "
                                   "(docs/security.md; scripts/rsb run makes a fresh one per run)")
        try:
            self.key = load_key(p["key_file"])
        except RadioKeyError as exc:
            raise ParameterInvalid(str(exc)) from None
        # The session: this start's wall time in ns. A barrel follows a newer authentic session and refuses older
        # ones, so nothing recorded from an earlier start of the lead can be replayed (docs/security.md).
        self.session = time.time_ns()
        self.status_forged = {}          # barrel -> statuses received that did not authenticate
        self.ids = self.scenario.barrel_ids()
        self.links = {i: Link(i) for i in self.ids}
        self.status = {}                 # latest BarrelStatus per barrel
        self._odom_stamp = {}            # barrel -> header stamp (s) of the newest odometry taken
        self._status_stamp = {}          # barrel -> header stamp (s) of the newest status taken (this boot)
        self.last_cmd = {}
        self.run_enable = True
        self.reenable_until = None       # while set, run_enable is held false to re-arm latched barrels
        self._link_wait_since = None     # a checked goal waits from this time for every radio link (_poll_start)
        self.stop_reason = ""
        self.hb_counter = 0
        self.scans = 0
        self.localizer = Localizer(self.scenario.laser.pose, DetectorParams(radius=self.scenario.robot.radius))
        law = p["time_law_code"]                        # one law for the plan and every command
        self.planner_cfg = config_for(self.scenario, period=p["command_period"], time_law=law, mode=p["planner_mode"])
        self.deploy_cfg = DeployConfig(period=p["command_period"], time_law=law, deviation_limit=p["deviation_limit"],
                                       final_tolerance=p["final_tolerance"], max_corrections=p["max_corrections"],
                                       gate=p["association_gate"],
                                       guard=fg.GuardConfig(p["guard_tolerance"], p["guard_search_radius"],
                                                            p["guard_max_replacements"]))
        self.pool = _worker_pool()
        self._plan_bytes = None          # future of the serialized Plan message (worker)
        self.deployment = Deployment(self.ids, self.deploy_cfg, self._planner_for(None), self.scenario.world.work_area)
        self._phase_published = None
        self._stop_seen = None           # the stopped deployment whose stop turned run-enable off
        self._plan_published = None

        rel = qos_profile("reliable")
        self._arm_lock = threading.Lock()      # run_enable, reenable_until: the heartbeat thread and the executor
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, rel)
        self.plan_pub = self.create_publisher(PlanMsg, topics.LEAD_PLAN, qos_profile("latched"))
        self.state_pub = self.create_publisher(LeadState, topics.LEAD_STATE, qos_profile("latched"))
        self.fix_pub = self.create_publisher(PoseArray, topics.LEAD_FIXES, rel)
        self.marker_pub = self.create_publisher(MarkerArray, topics.LEAD_MARKERS, rel)
        self.scene_pub = self.create_publisher(MarkerArray, topics.LEAD_SCENE, qos_profile("latched"))
        self.scene_pub.publish(scene_markers(self.scenario, topics.MAP_FRAME))
        self.cmd_pubs = {i: self.create_publisher(BarrelCommand, p["command_topic_prefix"]
                                                  + topics.barrel_topic(i, "command"), rel) for i in self.ids}
        for i in self.ids:
            self.create_subscription(BarrelStatus, topics.barrel_topic(i, "status"),
                                     lambda m, i=i: self._on_status(i, m), qos_profile("radio_stream"))
            self.create_subscription(Odometry, topics.barrel_topic(i, "odom"), lambda m, i=i: self._on_odom(i, m),
                                     qos_profile("radio_stream"))
        self.create_subscription(LaserScan, topics.SCAN, self._on_scan, qos_profile("sensor"))
        self.moving = self.scenario.lead is not None    # the lead drives the shoulder, station by station
        self._goal_sent_at, self._localized_sent, self._localized_of = -math.inf, 0, None
        self._goal_sent_x = None         # x of the base's goal sent last
        self._lead_pose = None           # (time, pose, covariance) of the latest /lead/pose
        if self.moving:
            self.goal_pub = self.create_publisher(PoseStamped, topics.LEAD_GOAL_POSE, rel)
            self.localized_pub = self.create_publisher(PoseWithCovarianceStamped, topics.LEAD_LOCALIZED,
                                                       qos_profile("latched"))
            self.create_subscription(PoseWithCovarianceStamped, topics.LEAD_POSE, self._on_lead_pose, rel)
            self.create_subscription(TwistWithCovarianceStamped, topics.LEAD_TWIST, self._on_lead_twist, rel)
            self.loader_client = ActionClient(self, Load, topics.LEAD_LOADER_ACTION)
        self._loading = None             # [the ZoneSequence that asked, future of its Load goal, then of its result]
        self.create_service(Trigger, topics.LEAD_STOP_SERVICE, self._on_stop)
        self.create_service(Trigger, topics.LEAD_RESUME_SERVICE, self._on_resume)
        self._starting = None            # (future of the goal check in the worker, targets (a zone: its shifts), what)
        self._goal = None                # the Deploy goal in progress (ServerGoalHandle), None when idle
        self.deploy_server = ActionServer(self, Deploy, topics.LEAD_DEPLOY_ACTION, self._execute_goal,
                                          goal_callback=self._on_goal, cancel_callback=self._on_cancel)
        self._start_heartbeat(p["heartbeat_rate"])
        self.create_timer(0.1, self._tick)
        self.create_timer(min(p["ack_timeout"], p["command_period"]) / 4.0, self._retransmit)
        self.create_timer(1.0 / p["diagnostics_rate"], self._diagnostics)
        self.create_timer(1.0, self._markers)
        self._autostart = p["autostart"]
        self._publish_state()
        self.get_logger().info(f"lead up: barrels {self.ids}, commands every {p['command_period']} s, "
                               f"heartbeat {p['heartbeat_rate']} Hz, autostart {p['autostart']}")

    def _params(self) -> dict:
        defaults = {"scenario": "", "barrel_count": 0, "command_period": 5.0, "heartbeat_rate": 50.0,
                    "ack_timeout": 0.25, "max_retransmissions": 12, "command_copies": 2, "diagnostics_rate": 1.0,
                    "reenable_pulse": 0.5, "command_topic_prefix": "", "autostart": True,
                    "deviation_limit": 0.5, "final_tolerance": 0.05, "max_corrections": 3, "association_gate": 0.5,
                    "time_law": "trapezoid", "planner_mode": "prioritized", "key_file": "",
                    "guard_tolerance": 0.15, "guard_search_radius": 3.0, "guard_max_replacements": 3,
                    "link_timeout": 4.0, "link_wait": 60.0, "lead_mode": "stop"}
        p = declare_params(self, defaults)
        if p["lead_mode"] not in LEAD_MODES:
            raise ParameterInvalid(f"lead_mode must be one of {', '.join(LEAD_MODES)}, got {p['lead_mode']!r}")
        if p["planner_mode"] not in MODES:
            raise ParameterInvalid(f"planner_mode must be one of {', '.join(MODES)}, got {p['planner_mode']!r}")
        require_positive(p, ("command_period", "heartbeat_rate", "ack_timeout", "diagnostics_rate", "reenable_pulse",
                             "deviation_limit", "final_tolerance", "association_gate", "guard_tolerance",
                             "guard_search_radius", "link_timeout", "link_wait"))
        if p["command_copies"] < 1:
            raise ParameterInvalid(f"command_copies must be >= 1, got {p['command_copies']}")
        if p["max_retransmissions"] < 0:
            raise ParameterInvalid(f"max_retransmissions must be >= 0, got {p['max_retransmissions']}")
        if p["guard_max_replacements"] < 0:
            raise ParameterInvalid(f"guard_max_replacements must be >= 0, got {p['guard_max_replacements']}")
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

    def _zone_planner(self, current, goals, lead_x, dropped):
        """ZoneSequence's plan_for: the stations of one step of a shift (station_plan.plan_moves) in the worker."""
        return self.pool.submit(plan_moves, self.scenario, current, goals, lead_x, dropped=dropped)

    def _station_planner(self, laser_pose, targets, standing):
        """StationedDeployment's planner_for: one station's plan (station_plan.plan_step) in the worker."""
        cfg = self.planner_cfg
        return lambda starts: self.pool.submit(plan_step, self.scenario, laser_pose, starts, targets, standing,
                                               period=cfg.period, time_law=cfg.time_law, mode=cfg.mode)

    # -- heartbeat and operator interface -----------------------------------------------------
    def _start_heartbeat(self, rate: float) -> None:
        """The heartbeat's node and executor thread. On sim time one heartbeat goes out per 1/rate of sim time, on the
        /clock message that reaches it, stamped with that time (an rcl timer skips a period whenever its callback
        is late, and this process shares one interpreter lock); on wall time, a timer."""
        self.hb_node = Node("lead_heartbeat", context=self.context,
                            parameter_overrides=[Parameter("use_sim_time", value=False)])
        self.hb_pub = self.hb_node.create_publisher(Heartbeat, topics.HEARTBEAT, qos_profile("heartbeat"))
        self._hb_period_ns, self._hb_next_ns = round(1e9 / rate), None
        if self.get_parameter("use_sim_time").value:
            self.hb_node.create_subscription(ClockMsg, topics.CLOCK, self._on_clock, qos_profile("reliable", depth=100))
        else:
            self.hb_node.create_timer(1.0 / rate, lambda: self._heartbeat(self.hb_node.get_clock().now()))
        self._hb_executor = SingleThreadedExecutor(context=self.context)
        self._hb_executor.add_node(self.hb_node)
        self._hb_stop = threading.Event()
        self._hb_thread = threading.Thread(target=self._spin_heartbeat, name="heartbeat", daemon=True)
        self._hb_thread.start()

    def _spin_heartbeat(self) -> None:
        while not self._hb_stop.is_set() and self.context.ok():
            self._hb_executor.spin_once(timeout_sec=0.1)

    def _on_clock(self, msg: ClockMsg) -> None:       # in the heartbeat thread
        t = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if t <= 0:
            return                                      # sim time has not started
        if self._hb_next_ns is None or t < self._hb_next_ns - 2 * self._hb_period_ns:   # first, or the clock went back
            self._hb_next_ns = t
        if t >= self._hb_next_ns:
            self._hb_next_ns += self._hb_period_ns
            if self._hb_next_ns <= t:                   # /clock slower than the heartbeat: one per clock message
                self._hb_next_ns = t + self._hb_period_ns
            self._heartbeat(Time(nanoseconds=t))

    def _heartbeat(self, now: Time) -> None:         # in the heartbeat thread
        with self._arm_lock:
            rearmed = self.reenable_until is not None and now.nanoseconds * 1e-9 >= self.reenable_until
            if rearmed:
                self.reenable_until, self.run_enable = None, True
            self.hb_counter += 1
            hb = Heartbeat(session=self.session, counter=self.hb_counter, run_enable=self.run_enable)
        hb.header.stamp = now.to_msg()
        self.hb_pub.publish(seal_heartbeat(hb, self.key))
        if rearmed:
            self.get_logger().info("run-enable on: team re-armed")

    def global_stop(self, reason: str) -> None:
        with self._arm_lock:
            was_armed = self.run_enable or self.reenable_until is not None
            self.run_enable, self.reenable_until, self.stop_reason = False, None, reason
        if was_armed:
            self.get_logger().error(f"GLOBAL STOP: {reason}")
        self.deployment.stop(self._now(), reason)

    def _on_stop(self, request, response):
        self.global_stop("operator request")
        response.success, response.message = True, "run-enable off"
        return response

    def _on_resume(self, request, response):
        # Hold run-enable off for a moment, then on: the rising edge clears every barrel's latch.
        with self._arm_lock:
            self.run_enable, self.stop_reason = False, ""
            self.reenable_until = self._now() + self.p["reenable_pulse"]
        response.success, response.message = True, f"run-enable on in {self.p['reenable_pulse']} s"
        return response

    def _busy(self) -> str:
        """Why a new deployment cannot start now ('' if it can)."""
        if self._goal is not None or self._starting is not None:
            return "a goal is in progress"
        if self.deployment.phase not in (IDLE, *ENDED):
            return f"a deployment is running ({self.deployment.phase})"
        return ""

    def _request_start(self, targets, what: str, shifts: int = 0) -> str:
        """Check the goal in the worker, then (_poll_start, on the tick) start the deployment; '' if submitted."""
        busy = self._busy()
        if busy:
            return busy
        if what == ZONE:
            d = self.deployment
            if not (isinstance(d, STATIONED) and d.phase == DONE and not d.stationed.retrieve):
                return "a moving zone starts from a completed deployment of the closure (the lead's tracks of it)"
            self._starting = (self.pool.submit(zone_goal, self.scenario, dict(d.stationed.targets)), shifts, what)
            return ""
        if self.moving:
            retrieval = what == "retrieval"
            if targets is not None and not retrieval:
                return (f"a lead that drives the shoulder deploys the scenario's goal or retrieves it: the {what} is "
                        "not run by the node graph yet")
            d = self.deployment
            if retrieval and not (isinstance(d, STATIONED) and d.phase == DONE and not d.stationed.retrieve):
                return "a retrieval from the shoulder starts from a completed deployment (the lead's tracks of it)"
            self._starting = (self.pool.submit(stationed_goal, self.scenario, retrieval, self.p["lead_mode"]), None,
                              what)
            return ""
        self._starting = (self.pool.submit(goal_problem, self.scenario, self.planner_cfg, self.ids, targets),
                          targets, what)
        return ""

    def _links_down(self) -> list:
        """Barrels whose radio link is not up both ways: no authentic status that follows this session (so the
        barrel has taken our heartbeat, and we hear it), or no barrel reader matched to its command writer yet
        (DDS discovery over a lossy radio takes seconds, and a command sent before it is lost, retransmissions too)."""
        return [i for i in self.ids if self.links[i].lost or self.status.get(i) is None
                or self.status[i].session != self.session or self.cmd_pubs[i].get_subscription_count() < 1]

    def _poll_start(self, now: float) -> None:
        if self._starting is None or not self._starting[0].done():
            return
        fut, targets, what = self._starting
        down = self._links_down()
        if down and (self._link_wait_since is None or now - self._link_wait_since <= self.p["link_wait"]):
            if self._link_wait_since is None:
                self._link_wait_since = now
                self.get_logger().info(f"{what}: waiting for the radio links of barrels {down}")
            return
        self._starting, self._link_wait_since = None, None
        stationed = None                   # a lead that drives: the worker's (plan, problem); else its problem
        if what == ZONE:
            self._start_zone(now, fut, targets, down)
            return
        try:
            if self.moving:
                stationed, problem = fut.result()
            else:
                problem = fut.result()
        except Exception as exc:  # noqa: BLE001 - a check that crashed is a goal that cannot be planned
            problem = f"the goal check failed: {type(exc).__name__}: {exc}"
        old = self.deployment
        if self.moving:
            if stationed is None or problem:
                self.deployment = Deployment(self.ids, self.deploy_cfg, self._planner_for(None),
                                             self.scenario.world.work_area)
            elif stationed.mode == "drive":
                self.deployment = DriveThroughDeployment(self.scenario, stationed, self.deploy_cfg,
                                                         self._station_planner, self.scenario.world.work_area)
                if self._lead_pose is not None:
                    self.deployment.on_lead_pose(*self._lead_pose)
                self.get_logger().info(f"{what}: driving through, {len(stationed.steps)} steps, "
                                       f"{stationed.duration_s:.0f} s planned")
            else:
                self.deployment = StationedDeployment(
                    self.scenario, stationed, self.deploy_cfg, self._station_planner,
                    work_area=self.scenario.world.work_area, tracks=old.tracks if stationed.retrieve else None)
                if self._lead_pose is not None:
                    self.deployment.on_lead_pose(*self._lead_pose)
                self.get_logger().info(f"{what}: {len(stationed.steps)} stations, {stationed.duration_s:.0f} s "
                                       "planned")
        else:
            self.deployment = Deployment(self.ids, self.deploy_cfg, self._planner_for(targets),
                                         self.scenario.world.work_area)
        if down and not problem:
            problem = (f"no radio link to barrels {down} after {self.p['link_wait']:g} s (no authentic status in "
                       "this session, or no reader matched to the barrel's command topic)")
        if problem:
            self.deployment.start(now)
            self.deployment._fail(now, problem)        # checked before any barrel moves
            return
        known = old.tracks if old.phase in ENDED and not self.moving else None   # no identification again
        self.deployment.start(now, known)
        self.get_logger().info(f"{what} started")

    def _start_zone(self, now: float, fut, shifts: int, down: list) -> None:
        """The worker has answered a KIND_ADVANCE goal: run its ZoneSequence from the deployment's tracks, or fail it."""
        old = self.deployment
        try:
            zone, problem = fut.result()
        except Exception as exc:  # noqa: BLE001 - a check that crashed is a goal that cannot be planned
            zone, problem = None, f"the goal check failed: {type(exc).__name__}: {exc}"
        if down and not problem:
            problem = f"no radio link to barrels {down} after {self.p['link_wait']:g} s"
        if zone is not None and not problem:
            self.deployment = ZoneSequence(self.scenario, zone, self.deploy_cfg, self._station_planner,
                                           self._zone_planner, old.tracks, shifts,
                                           work_area=self.scenario.world.work_area)
            if self._lead_pose is not None:
                self.deployment.on_lead_pose(*self._lead_pose)
            self.deployment.start(now)
            self.get_logger().info(f"moving zone started: {shifts} shifts, one every {zone.period_s:.0f} s "
                                   f"({zone.speed * 60:.2f} m/min)")
            return
        self.deployment = Deployment(self.ids, self.deploy_cfg, self._planner_for(None), self.scenario.world.work_area)
        self.deployment.start(now)
        self.deployment._fail(now, problem)

    def _serve_loader(self, now: float) -> None:
        """The ZoneSequence's loader request as an rsb_msgs/Load goal to the base, and its result back to it."""
        d = self.deployment
        if self._loading is None:
            if not isinstance(d, ZoneSequence) or d.loader is None or not self.loader_client.server_is_ready():
                return                      # no loader: the sequence fails on its own timeout
            op, i, drop = d.loader
            goal = Load.Goal(op=Load.Goal.OP_LOAD if op == "load" else Load.Goal.OP_UNLOAD, barrel_id=i)
            if drop is not None:
                goal.drop.x, goal.drop.y, goal.drop.yaw = (float(v) for v in drop)
            self._loading = [d, self.loader_client.send_goal_async(goal), None]
            self.get_logger().info(f"loader: {op} device {i}")
            return
        seq, sent, result = self._loading
        if result is None:
            if not sent.done():
                return
            handle = sent.result()
            if not handle.accepted:
                self._loading = None
                seq.on_loader(now, False, "the loader rejected the goal")
                return
            self._loading[2] = handle.get_result_async()
            return
        if result.done():
            self._loading = None
            res = result.result().result
            seq.on_loader(now, bool(res.success), res.message)

    # -- the Deploy action -------------------------------------------------------------------
    def _goal_targets(self, goal):
        """(targets {id: (x, y)} or None for the scenario's goal, what) of a Deploy goal; ValueError if malformed."""
        if goal.kind == Deploy.Goal.KIND_DEPLOY:
            return None, "deployment"
        if goal.kind == Deploy.Goal.KIND_RETRIEVE:
            return {b.id: tuple(b.pose[:2]) for b in self.scenario.barrels}, "retrieval"
        if goal.kind == Deploy.Goal.KIND_ADVANCE:
            if self.scenario.moving_zone is None:
                raise ValueError(f"KIND_ADVANCE needs a scenario with goal.moving_zone ({self.scenario.source} has none)")
            if goal.shifts < 1:
                raise ValueError(f"KIND_ADVANCE needs shifts >= 1, got {goal.shifts}")
            return None, ZONE
        if goal.kind == Deploy.Goal.KIND_TARGETS:
            if len(goal.target_ids) != len(goal.targets) or not goal.targets:
                raise ValueError(f"KIND_TARGETS needs as many targets as target_ids, got {len(goal.targets)} "
                                 f"and {len(goal.target_ids)}")
            pts = {int(i): (float(t.x), float(t.y)) for i, t in zip(goal.target_ids, goal.targets, strict=True)}
            if not all(math.isfinite(v) for xy in pts.values() for v in xy):
                raise ValueError("a target is not finite")
            return pts, "deployment to the given targets"
        raise ValueError(f"unknown goal kind {goal.kind} (Deploy.Goal.KIND_DEPLOY, KIND_RETRIEVE, KIND_TARGETS or "
                         "KIND_ADVANCE)")

    def _on_goal(self, goal) -> GoalResponse:
        busy = self._busy()
        if busy:
            self.get_logger().warn(f"Deploy goal rejected: {busy}")
            return GoalResponse.REJECT
        try:
            self._goal_targets(goal)
        except ValueError as exc:
            self.get_logger().warn(f"Deploy goal rejected: {exc}")
            return GoalResponse.REJECT
        self._goal = True                # reserved until _execute_goal takes it over
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT

    async def _pause(self) -> None:
        """Resume the goal's coroutine GOAL_POLL_PERIOD later (a one-shot timer): it waits without spinning the executor."""
        done = Future()
        timer = self.create_timer(GOAL_POLL_PERIOD, lambda: done.done() or done.set_result(True))
        try:
            await done
        finally:
            self.destroy_timer(timer)

    async def _execute_goal(self, goal_handle):
        """One Deploy goal: check it in the worker, run the deployment, send feedback, end with the figures. A
        coroutine: between its steps the executor runs the heartbeat and everything else."""
        self._goal = goal_handle
        accepted = self._now()
        result = Deploy.Result()
        try:
            targets, what = self._goal_targets(goal_handle.request)
            self._goal = None                            # _request_start checks that nothing is in progress
            why = self._request_start(targets, what, int(goal_handle.request.shifts))
            self._goal = goal_handle
            if why:
                return self._finish(goal_handle, result, accepted, why)
            while self._starting is not None:            # the goal check runs in the worker; _tick starts it
                await self._pause()
            sent_at, sent_phase = -math.inf, None
            while self.deployment.phase not in ENDED:
                if goal_handle.is_cancel_requested:
                    self.global_stop("the operator cancelled the goal")
                    continue
                now = self._now()
                if now - sent_at >= FEEDBACK_PERIOD or sent_phase != self.deployment.phase:
                    sent_at, sent_phase = now, self.deployment.phase
                    goal_handle.publish_feedback(self._feedback(accepted, now))
                await self._pause()
            return self._finish(goal_handle, result, accepted, None)
        finally:
            self._goal = None

    def _feedback(self, accepted: float, now: float) -> Deploy.Feedback:
        d = self.deployment
        fb = Deploy.Feedback(phase=PHASE_CODES[d.phase], reason=d.reason, elapsed=float(now - accepted),
                             makespan=float(d.plan.plan.makespan) if d.plan is not None else 0.0)
        fb.barrels = barrel_progress(d, now, self.status)
        return fb

    def _finish(self, goal_handle, result, accepted: float, refused: str | None):
        """Fill the result with the field figures, end the goal (succeed, canceled or abort) and return it."""
        d = self.deployment
        now = self._now()
        result.phase = PHASE_CODES[FAILED] if refused else PHASE_CODES[d.phase]
        result.reason = refused or d.reason
        result.success = refused is None and d.phase == DONE
        result.duration = float(now - accepted)
        result.makespan = float(d.plan.plan.makespan) if d.plan is not None and not refused else 0.0
        result.max_deviation = float(d.max_deviation)
        result.barrel_ids = list(self.ids)
        result.final_errors = [float(d.final_errors.get(i, math.nan)) for i in self.ids]
        placed = [e for e in result.final_errors if not math.isnan(e)]
        result.max_final_error = max(placed) if placed else math.nan
        if result.success:
            goal_handle.succeed()
        elif goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        self.get_logger().info(f"Deploy goal ended: {d.phase if not refused else 'refused'}"
                               + (f" ({result.reason})" if result.reason else ""))
        return result

    # -- inputs ------------------------------------------------------------------------------
    def _on_status(self, i: int, msg: BarrelStatus) -> None:
        if msg.barrel_id != i:
            return
        if not status_authentic(msg, self.key):
            self.status_forged[i] = self.status_forged.get(i, 0) + 1
            self.get_logger().warning(f"barrel {i}: a status that does not authenticate, ignored",
                                      throttle_duration_sec=5.0)
            return
        link = self.links[i]
        stamp = from_time(msg.header.stamp)
        if msg.boot_id != link.boot_id:
            if link.boot_id:
                self.get_logger().warning(f"barrel {i} restarted (boot id {link.boot_id} -> {msg.boot_id}): it "
                                          "stays stopped until commanded again")
            link.boot_id = msg.boot_id
        elif stamp < self._status_stamp.get(i, -math.inf):
            return          # best effort over a jittery radio: an older status arriving late would undo a newer one
        self._status_stamp[i] = stamp
        self.status[i] = msg
        if link.heard_from(self._now()):
            self.get_logger().info(f"barrel {i}: radio link back")
        if msg.session == self.session:        # its seq numbers are ours
            if msg.last_accepted_seq > link.acked_seq:
                self.deployment.on_acknowledged(i, self._now())
            if link.acknowledge(msg.last_accepted_seq, msg.last_rejected_seq, msg.last_reject_detail,
                                refusal=msg.last_reject_reason not in NOT_A_REFUSAL):
                self.deployment.on_refused(i, self._now(), msg.last_reject_detail)
        if msg.fault_flags & STOP_FAULTS:
            self.global_stop(f"barrel {i} reports fault flags 0x{msg.fault_flags:x}")

    def _on_odom(self, i: int, msg: Odometry) -> None:
        # Best effort over a radio with jitter: an older pose can arrive after a newer one. Taken, it would turn
        # the heading estimate back and forth (a lossy run drove a barrel 0.5 m off its path on such a yaw).
        stamp = from_time(msg.header.stamp)
        if stamp <= self._odom_stamp.get(i, -math.inf):
            return
        self._odom_stamp[i] = stamp
        twist = msg.twist.twist
        self.deployment.on_odom(i, pose_to_planar(msg.pose.pose), stamp, (twist.linear.x, twist.angular.z))

    def _on_lead_pose(self, msg: PoseWithCovarianceStamped) -> None:
        """The lead's own localization (GNSS and odometry): x, y, yaw and their 3x3 block of the 6x6 covariance."""
        pose, cov = pose_to_planar(msg.pose.pose), planar_covariance(msg.pose.covariance)
        if msg.header.frame_id != topics.MAP_FRAME or not all(math.isfinite(v) for v in (*pose, cov[0][0], cov[0][1],
                                                                                          cov[2][2])):
            self.get_logger().warn(f"{topics.LEAD_POSE}: ignored a pose in frame {msg.header.frame_id!r} or not "
                                   f"finite (a finite pose in '{topics.MAP_FRAME}')", throttle_duration_sec=5.0)
            return
        self._lead_pose = (from_time(msg.header.stamp), pose, cov)     # the fix's instant
        if isinstance(self.deployment, DRIVING):
            self.deployment.on_lead_pose(*self._lead_pose)

    def _on_lead_twist(self, msg: TwistWithCovarianceStamped) -> None:
        """The base's wheel speed and gyro rate, stamped as its pose (its covariance's vx and wz variances)."""
        tw, cov = msg.twist.twist, msg.twist.covariance
        if msg.header.frame_id != topics.LEAD_FRAME or not all(
                math.isfinite(v) for v in (tw.linear.x, tw.angular.z, cov[0], cov[35])):
            self.get_logger().warn(f"{topics.LEAD_TWIST}: ignored a twist in frame {msg.header.frame_id!r} or not "
                                   f"finite (a finite twist in '{topics.LEAD_FRAME}')", throttle_duration_sec=5.0)
            return
        if isinstance(self.deployment, DRIVING):
            self.deployment.on_lead_twist(from_time(msg.header.stamp), tw.linear.x, tw.angular.z,
                                          (cov[0], cov[35]))

    def _drive_lead(self, now: float) -> None:
        """The base's goal while the lead drives (repeated at GOAL_PERIOD), and its pose at each station once."""
        d = self.deployment
        if not isinstance(d, DRIVING):
            return
        # a goal moved on (a lead that drives through) goes out at once; the same goal again every GOAL_PERIOD
        if d.drive_goal is not None and (now - self._goal_sent_at >= GOAL_PERIOD or d.drive_goal != self._goal_sent_x):
            self._goal_sent_at, self._goal_sent_x = now, d.drive_goal
            goal = PoseStamped()
            goal.header.stamp, goal.header.frame_id = self.get_clock().now().to_msg(), topics.MAP_FRAME
            goal.pose = planar_to_pose(d.drive_goal, self.scenario.lead.shoulder_y, self.scenario.lead.heading)
            self.goal_pub.publish(goal)
        elif d.drive_goal is None:
            self._goal_sent_at = -math.inf
        if self._localized_of is not d:
            self._localized_of, self._localized_sent = d, 0
        while self._localized_sent < len(d.localized):
            t, _, pose, cov, _ = d.localized[self._localized_sent]
            self._localized_sent += 1
            msg = PoseWithCovarianceStamped()          # stamped when the lead localized itself (it may be driving)
            msg.header.stamp, msg.header.frame_id = to_time(t), topics.MAP_FRAME
            msg.pose.pose = planar_to_pose(*pose)
            msg.pose.covariance = covariance36(cov, unestimated=0.0)
            self.localized_pub.publish(msg)

    def _on_scan(self, msg: LaserScan) -> None:
        self.scans += 1
        now = self._now()
        if isinstance(self.deployment, DRIVING):    # the laser rides on the lead: where it was at the scan
            self.localizer.laser_pose = self.deployment.scan_pose_at(from_time(msg.header.stamp))
        res = self.localizer.detect(msg.ranges, msg.angle_min, msg.angle_max, msg.angle_increment, msg.range_min,
                                    msg.range_max)
        self.deployment.on_scan(now, res.detections)
        if self.deployment.guard_changed:       # the formation guard's news goes out with this scan
            self.deployment.guard_changed = False
            self._report()
            self._publish_state()
            self._diagnostics(state=False)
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
            refused = self._request_start(None, "deployment")
            if refused:
                self.get_logger().error(f"deployment refused: {refused}")
        self._poll_start(now)
        self._check_links(now)
        for cmd in self.deployment.tick(now):
            self._send(cmd)
        self._drive_lead(now)
        if self.moving:
            self._serve_loader(now)
        self._report()
        if self.deployment.phase == STOPPED and self._stop_seen is not self.deployment:
            self._stop_seen = self.deployment          # once: /lead/resume re-arms the team after it
            if self.run_enable:
                self.global_stop(self.deployment.reason)

    def _check_links(self, now: float) -> None:
        """A barrel silent for link_timeout has lost its radio link: while the team moves, stop it (the barrel
        itself stops on its heartbeat timeout); while the formation stands, report it and the others hold."""
        for i, link in self.links.items():
            if link.newly_lost(now, self.p["link_timeout"]):
                reason = f"barrel {i}: radio link lost (no authentic status for {self.p['link_timeout']:g} s)"
                if self.deployment.phase in ACTIVE:
                    self.global_stop(reason)
                else:
                    self.get_logger().error(reason)
                self._diagnostics()

    def _send(self, c) -> None:
        link = self.links[c.barrel_id]
        if link.seq and not link.acknowledged:
            self.get_logger().warn(f"barrel {c.barrel_id}: seq {link.seq} never acknowledged")
        cmd = BarrelCommand(barrel_id=c.barrel_id, session=self.session, barrel_boot=link.boot_id,
                            seq=link.issue(self._now()), mode=c.mode, duration=float(c.duration),
                            use_waypoint_yaw=c.use_waypoint_yaw, relative=c.relative, time_law=c.time_law,
                            reset_pose=c.reset_pose)
        cmd.header.stamp = self.get_clock().now().to_msg()
        cmd.header.frame_id = topics.MAP_FRAME
        pose_to_msg(c.measured, cmd.measured_pose)
        if c.measured_time > 0.0:
            cmd.measured_stamp = Time(nanoseconds=round(c.measured_time * 1e9)).to_msg()
        pose_to_msg(c.waypoint, cmd.waypoint)
        self.last_cmd[c.barrel_id] = seal_command(cmd, self.key)
        if not link.boot_id:        # the barrel would refuse it: sent by _retransmit once its first status names it
            self.get_logger().warning(f"barrel {c.barrel_id}: no authentic status yet, seq {cmd.seq} held back",
                                      throttle_duration_sec=5.0)
            return
        self._transmit(c.barrel_id)

    def _retransmit(self) -> None:
        now = self._now()
        for i, link in self.links.items():
            if i in self.last_cmd and link.boot_id and link.due_for_retransmission(now, self.p["ack_timeout"],
                                                                                    self.p["max_retransmissions"]):
                link.retransmitted()
                cmd = self.last_cmd[i]
                if cmd.barrel_boot != link.boot_id:       # sent before its first status, or it has restarted since
                    cmd.barrel_boot = link.boot_id
                    seal_command(cmd, self.key)
                self._transmit(i)

    def _transmit(self, i: int) -> None:
        """command_copies copies of barrel i's newest command: over a lossy radio one of them is likely to arrive (the
        barrel acknowledges a repeat of what it took without counting it as a rejection)."""
        for _ in range(self.p["command_copies"]):
            self.cmd_pubs[i].publish(self.last_cmd[i])

    def _report(self) -> None:
        d = self.deployment
        for level, text in d.log:
            log_at(self.get_logger(), level, text)
        d.log.clear()
        if d.plan is not None and d.t0 is not None and self._plan_published is not d.plan:
            self._plan_published = d.plan         # ~3500 poses: serialized in the worker, published when it answers
            self._plan_bytes = self.pool.submit(plan_bytes, d.plan, d.t0, topics.MAP_FRAME)
        if self._plan_bytes is not None and self._plan_bytes.done():
            fut, self._plan_bytes = self._plan_bytes, None
            try:
                self.plan_pub.publish(fut.result())
            except Exception as exc:  # noqa: BLE001 - the deployment goes on without the published plan
                self.get_logger().error(f"/lead/plan not published: {type(exc).__name__}: {exc}")
        if self._phase_published != d.phase:
            self._publish_state()

    def _publish_state(self) -> None:
        """LeadState: on every phase change and at diagnostics_rate (latched)."""
        d = self.deployment
        self._phase_published = d.phase
        self.state_pub.publish(state_message(d, self._now(), self.run_enable, self.status, topics.MAP_FRAME))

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
            for i, (x, y) in d.plan.targets.items():
                t = Marker(ns="targets", id=i, type=Marker.CYLINDER, action=Marker.ADD)
                t.header.stamp, t.header.frame_id = stamp, topics.MAP_FRAME
                t.pose.position.x, t.pose.position.y = float(x), float(y)
                t.pose.orientation.w = 1.0
                t.scale.x = t.scale.y = 2 * self.scenario.robot.radius
                t.scale.z, t.color.g, t.color.b, t.color.a = 0.02, 0.8, 1.0, 0.5
                arr.markers.append(t)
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
        if isinstance(d, STATIONED):
            arr.markers += self._station_markers(d, stamp)
        elif isinstance(d, ZoneSequence):
            arr.markers += self._zone_markers(d, stamp)
            if isinstance(d.sub, StationedDeployment):
                arr.markers += self._station_markers(d.sub, stamp)
        arr.markers += self._limiting_markers(stamp)
        self.marker_pub.publish(arr)

    def _station_markers(self, d: StationedDeployment, stamp) -> list:
        """The lead's stations on its shoulder line (the current one highlighted, each labelled with its barrels) and
        its own pose as it localized itself at each."""
        out = []
        y = self.scenario.lead.shoulder_y
        for k, st in enumerate(d.stationed.steps):
            m = Marker(ns="stations", id=k, type=Marker.CYLINDER, action=Marker.ADD)
            m.header.stamp, m.header.frame_id = stamp, topics.MAP_FRAME
            m.pose = planar_to_pose(st.vehicle_x, y, 0.0)
            m.scale.x, m.scale.y, m.scale.z = 0.6, 0.6, 0.05
            now = k == d.k
            m.color.r, m.color.g, m.color.b, m.color.a = (1.0, 1.0, 0.0, 0.9) if now else (0.6, 0.6, 0.6, 0.6)
            label = Marker(ns="station_labels", id=k, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD)
            label.header = m.header
            label.pose = planar_to_pose(st.vehicle_x, y - 1.0, 0.0)
            label.scale.z, label.color.r, label.color.g, label.color.b, label.color.a = 0.5, 1.0, 1.0, 1.0, 1.0
            label.text = f"station {k + 1}: {', '.join(map(str, st.barrels))}"
            out += [m, label]
        for k, (_, _, pose, _, _) in enumerate(d.localized):
            a = Marker(ns="lead_localized", id=k, type=Marker.ARROW, action=Marker.ADD)
            a.header.stamp, a.header.frame_id = stamp, topics.MAP_FRAME
            a.pose = planar_to_pose(*pose)
            a.scale.x, a.scale.y, a.scale.z = 1.0, 0.1, 0.1
            a.color.b, a.color.a = 1.0, 1.0
            out.append(a)
        return out

    def _zone_markers(self, d: ZoneSequence, stamp) -> list:
        """The activity area where it is now (zone time), over the closed lane, labelled with its speed and the shift."""
        z, lat = d.zone, d.zone.lattice
        x0, x1 = z.area(self._now() - d.zone_t0)
        y0, y1 = lat.ys[0], lat.ys[lat.taper - 1]
        area = Marker(ns="activity_area", id=0, type=Marker.CUBE, action=Marker.ADD)
        label = Marker(ns="activity_area", id=1, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD)
        for m in (area, label):
            m.header.stamp, m.header.frame_id = stamp, topics.MAP_FRAME
            m.pose = planar_to_pose((x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.0)
        area.scale.x, area.scale.y, area.scale.z = x1 - x0, abs(y1 - y0), 0.05
        area.color.r, area.color.g, area.color.b, area.color.a = 1.0, 0.55, 0.0, 0.35
        label.pose.position.z = 1.5
        label.scale.z = 0.6
        label.color.r = label.color.g = label.color.b = label.color.a = 1.0
        label.text = (f"activity area {z.speed * 60:.2f} m/min; shift {d.k} of {d.shifts}"
                      + (f" ({d.stage})" if d.stage else ""))
        return [area, label]

    def _limiting_markers(self, stamp) -> list:
        """A ring and a label on the barrel that holds the deployment up (LeadState.limiting_barrel); deleted when none."""
        i, why = self.deployment.limiting(self._now())
        tr = self.deployment.tracks.get(i)
        ring = Marker(ns="limiting", id=0, type=Marker.CYLINDER, action=Marker.ADD)
        label = Marker(ns="limiting", id=1, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD)
        for m in (ring, label):
            m.header.stamp, m.header.frame_id = stamp, topics.MAP_FRAME
            m.pose.orientation.w = 1.0
        if tr is None or tr.fix is None:
            ring.action = label.action = Marker.DELETE
            return [ring, label]
        r = self.scenario.robot.radius
        for m in (ring, label):
            m.pose.position.x, m.pose.position.y = float(tr.fix[0]), float(tr.fix[1])
        ring.scale.x = ring.scale.y = 4 * r
        ring.scale.z = 0.02
        ring.color.r, ring.color.g, ring.color.a = 1.0, 0.1, 0.5
        label.pose.position.z = 1.6
        label.scale.z = 0.4
        label.color.r = label.color.g = label.color.b = label.color.a = 1.0
        label.text = f"barrel {i}: {why}"
        return [ring, label]

    def _diagnostics(self, state: bool = True) -> None:
        if state:
            self._publish_state()
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        d = self.deployment
        lead = DiagnosticStatus(name="lead", hardware_id="lead")
        lead.level = DiagnosticStatus.OK if self.run_enable else DiagnosticStatus.ERROR
        lead.message = (f"{d.phase}" + (f": {d.reason}" if d.reason else "")) if self.run_enable else \
            f"stopped: {self.stop_reason or 're-arming'}"
        lead.values = [KeyValue(key="phase", value=d.phase), KeyValue(key="scans_received", value=str(self.scans)),
                       KeyValue(key="heartbeat_counter", value=str(self.hb_counter)),
                       KeyValue(key="session", value=str(self.session)),
                       KeyValue(key="max_deviation_m", value=f"{d.max_deviation:.3f}")]
        arr.status.append(lead)
        now = self._now()
        for i in self.ids:
            link, st, tr = self.links[i], self.status.get(i), d.tracks[i]
            s = DiagnosticStatus(name=f"barrel_{i}", hardware_id=f"barrel_{i}")
            forged = self.status_forged.get(i, 0)
            if st is None:
                s.level, s.message = DiagnosticStatus.WARN, "no authentic status yet" + (
                    f" ({forged} that did not authenticate: another key?)" if forged else "")
            elif link.lost:
                s.level, s.message = DiagnosticStatus.ERROR, f"radio link lost: no authentic status for {now - link.heard:.1f} s"
            elif st.fault_flags & STOP_FAULTS or st.state == BarrelStatus.STATE_FAULT:
                s.level, s.message = DiagnosticStatus.ERROR, f"fault flags 0x{st.fault_flags:x}"
            elif i in d.guard and d.guard[i].state in (fg.DISPLACED, fg.MISSING):
                s.level, s.message = DiagnosticStatus.ERROR, d.guard[i].describe(i, d.cfg.guard.tolerance)
            elif st.auth_rejected or forged:
                s.level, s.message = DiagnosticStatus.WARN, (f"radio: {st.auth_rejected} forged or replayed messages "
                                                             f"rejected by the barrel, {forged} forged statuses")
            else:
                s.level, s.message = DiagnosticStatus.OK, f"state {st.state}"
            s.values = [KeyValue(key="seq", value=str(link.seq)),
                        KeyValue(key="acked_seq", value=str(link.acked_seq)),
                        KeyValue(key="retransmissions", value=str(link.total_retransmissions)),
                        KeyValue(key="rejected", value=str(len(link.rejected))),
                        KeyValue(key="fix_age_s", value=f"{now - tr.fix_time:.2f}" if tr.fix is not None else "-"),
                        KeyValue(key="statuses_not_authentic", value=str(forged))]
            if st is not None:
                s.values += [KeyValue(key="boot_id", value=str(st.boot_id)),
                             KeyValue(key="commands_rejected", value=str(st.commands_rejected)),
                             KeyValue(key="heartbeats_rejected", value=str(st.heartbeats_rejected)),
                             KeyValue(key="auth_rejected", value=str(st.auth_rejected))]
            arr.status.append(s)
        self.diag_pub.publish(arr)

    def destroy_node(self):
        if getattr(self, "_hb_thread", None) is not None:
            self._hb_stop.set()
            self._hb_thread.join(timeout=2.0)
            self._hb_executor.shutdown(timeout_sec=0)
            self.hb_node.destroy_node()
        for proc in list(getattr(self.pool, "_processes", {}).values()):   # a plan in progress is not waited for
            proc.terminate()
        self.pool.shutdown(wait=False, cancel_futures=True)
        self.deploy_server.destroy()
        return super().destroy_node()


def goal_problem(scenario, cfg, ids, targets) -> str:
    """Why the goal cannot be planned, checked before any barrel is commanded ('' if it can); in the worker."""
    if targets is not None:
        unknown = sorted(set(targets) - set(ids))
        if unknown:
            return f"the goal cannot be planned: targets for barrels {unknown} that this lead does not command"
        return ""
    try:
        choose_targets(scenario, cfg)
    except ValueError as exc:
        return f"the goal cannot be planned: {exc}"
    return ""


WORKER_START_TIMEOUT = 120.0   # s of wall time for the worker process to import the planner
WORKER_NICENESS = 10      # the worker yields the CPU to the real-time work (heartbeat, scans, the barrels' control)


def _worker_ready() -> bool:
    return True


WORKER_ORPHAN_POLL = 0.5  # s: how often the worker checks that its lead still lives


def _worker_init(lead_pid: int) -> None:
    """Niced, and bound to the lead's life: the worker is the forkserver's child, not the lead's, so it outlived
    a SIGKILLed lead (planning on for minutes); now it exits within WORKER_ORPHAN_POLL of the lead's end."""
    import os
    import threading
    import time
    os.nice(WORKER_NICENESS)

    def watch() -> None:
        while True:
            try:
                os.kill(lead_pid, 0)
            except ProcessLookupError:
                os._exit(0)
            except PermissionError:    # the pid was reused by another user's process: the lead is gone
                os._exit(0)
            time.sleep(WORKER_ORPHAN_POLL)

    threading.Thread(target=watch, name="lead-watch", daemon=True).start()


def _worker_pool() -> ProcessPoolExecutor:
    """One worker process for the goal checks, the planner and the Plan message, started now (forkserver: a clean
    process, not a fork of this multi-threaded one) with the planner imported, so the first goal does not wait; at
    a lower CPU priority, so that a plan of seconds never delays the executor's heartbeat. It is waited for here,
    before the node creates its topics: importing the planner takes a CPU for a second or two, which must not fall
    into the first seconds of a run, when the lead already takes every scan."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["rsb_lead.planner", "rsb_lead.lead_interfaces", "rsb_lead.station_plan"])
    pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),))
    pool.submit(_worker_ready).result(timeout=WORKER_START_TIMEOUT)
    return pool


def main(args=None) -> int:
    return run_node(LeadNode, args, name="lead_node")


if __name__ == "__main__":
    raise SystemExit(main())
