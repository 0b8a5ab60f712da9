"""sim_node: steps the barrel plant at the physics rate and publishes /clock, the LMS200 scan, wheel states and ground truth.

Thin rclpy adapter around rsb_sim.dynamics and rsb_sim.laser. The node is the clock source
(use_sim_time stays false here); it paces sim time against the steady wall clock by
`real_time_factor`. With `autostart: false` sim time stays at 0 until /sim/start is called,
so a supervisor can bring every node and the recorder up before the first message.

Lock-step (`lockstep`, on by default): sim time advances one barrel control period, then waits until
every barrel has answered with a WheelCommand stamped at that time (or lockstep_timeout of wall
time passes, which is counted). Each real barrel has a processor of its own; on a shared machine a
barrel process held off the CPU would otherwise miss control periods that a real one never misses.
With real_time_factor > 0 the periods are also paced against the wall clock, at most real_time_factor
(a wait is not caught up, so the achieved factor can be lower, and is reported in /diagnostics);
real_time_factor 0 runs as fast as the barrels keep up.

With a `lead:` block in the scenario the lead is a vehicle on the shoulder (rsb_sim.lead_vehicle): it drives to
the x of each /lead/goal_pose on its line, the laser rides on it, /lead/pose is its own localization (the seeded
PoseSource: GNSS noise and odometry drift) and /sim/lead/ground_truth its true pose. Its loader (rsb_sim.loader) serves
the rsb_msgs/Load action on /lead/loader: a barrel taken aboard rides on the lead (NaN in the ground truth, out of
the laser's view, no contact or work-area event) until it is set down on the road.

With radio_relay the node is also the radio: the lead sends on /radio/barrel_N/command and the
node delivers on /barrel_N/command through rsb_sim.radio (injectable loss and delay).
"""
from __future__ import annotations

import math
import time

import numpy as np
from builtin_interfaces.msg import Time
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
from rclpy.action import ActionServer, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from rsb_common import topics
from rsb_common.raycast import world_geometry
from rsb_common.ros_adapter import (
    ParameterInvalid,
    covariance36,
    declare_params,
    planar_to_pose,
    qos_profile,
    require_positive,
    run_node,
    scenario_from_params,
)
from rsb_msgs.action import Load
from rsb_msgs.msg import BarrelCommand, SimEvent, WheelCommand, WheelState
from rsb_msgs.srv import InjectFault

from .dynamics import H_BRIDGE_MAX, BarrelPlant, param_defaults, params_from_flat
from .faults import FaultError, FaultInjector
from .laser import SCAN_RATE_HZ, LaserParams, scan
from .lead_vehicle import LeadVehicle, LeadVehicleParams, PoseNoiseParams, PoseSource
from .loader import LOAD, UNLOAD, Loader, LoaderParams
from .radio import RadioLink
from .world_events import WorldMonitor


def _stamp(t: float) -> Time:
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


class _Stream:
    """A publication due every `period` seconds of sim time."""

    def __init__(self, rate_hz: float, publish):
        self.period = 1.0 / rate_hz
        self.due = 0.0
        self.publish = publish

    def poll(self, t: float) -> None:
        if t + 1e-9 >= self.due:
            self.publish(t)
            self.due += self.period
            if self.due <= t:          # never fall behind by more than one period
                self.due = t + self.period


class SimNode(Node):
    def __init__(self):
        super().__init__("sim_node")
        p = self._params()
        scenario = scenario_from_params(p)
        self.scenario = scenario
        self.ids = scenario.barrel_ids()
        by_id = {b.id: b for b in scenario.barrels}
        plant_params, odo_errors = params_from_flat(p, seed=scenario.seed)
        self.plant = BarrelPlant([by_id[i].pose for i in self.ids], plant_params, odo_errors)
        self.barrel_radius = scenario.robot.radius
        res = scenario.laser.resolution_deg
        self.laser = LaserParams(resolution_deg=res, max_range=scenario.laser.max_range,
                                 quantization=p["laser_quantization"], noise_std=p["laser_noise_std"])
        self.laser_pose = scenario.laser.pose
        self.vehicle = self.pose_source = None
        if scenario.lead is not None:                 # the laser rides on the lead vehicle
            self.vehicle = LeadVehicle(LeadVehicleParams.from_spec(scenario.lead), scenario.lead.start_pose)
            self.pose_source = PoseSource(PoseNoiseParams.from_spec(scenario.lead.pose_noise), seed=scenario.seed)
            self.goals_refused = 0
            self.lead_goal = None                     # x (m, map) of the goal taken last
        try:
            self.loader = Loader(LoaderParams(p["loader_duration"], p["loader_reach"]),
                                 np.random.default_rng([scenario.seed, 1]))
        except ValueError as exc:
            raise ParameterInvalid(str(exc)) from None
        self._load_done = self._load_handle = None    # Future and goal handle of the loader's job in progress
        self.static_circles, self.static_segments = world_geometry(scenario.world.features)
        self.rng = np.random.default_rng(scenario.seed)

        self.dt = 1.0 / p["physics_rate"]
        self.rtf = p["real_time_factor"]
        self.step_count = 0
        self.running = p["autostart"]
        self._start_requested = time.monotonic()
        self.wall_origin = None       # pacing origin: moved forward by the wall time lost waiting (not caught up)
        self.wall_start = None        # wall time sim time started (never moved): the achieved factor counts from it
        self.lockstep = p["lockstep"] or self.rtf == 0
        self.lockstep_steps = round(p["lockstep_period"] / self.dt)
        self.lockstep_timeout = p["lockstep_timeout"]
        self.clock_steps = max(1, round(p["clock_period"] / self.dt))
        self.waiting_since = None        # wall time the lock-step began waiting for the barrels
        self.overdue_since = None        # the lock-step wait passed its timeout at this sim time (judged next tick)
        self.last_cmd_time = np.full(len(self.ids), -1.0)
        self.lockstep_timeouts = 0
        self.clipped = dict.fromkeys(self.ids, 0)
        self.wrong_id = dict.fromkeys(self.ids, 0)
        self.world = WorldMonitor(self.ids, scenario.world.work_area, self.barrel_radius)
        self.radios = {i: RadioLink(seed=scenario.seed * 1000 + i) for i in self.ids} if p["radio_relay"] else {}
        self.faults = FaultInjector(self.plant, self.radios, self.ids)

        # Deep publisher queues: a catch-up after a slow tick publishes several periods at once and
        # reliable keep-last 10 would overwrite messages a subscriber has not taken yet.
        rel = qos_profile("reliable", depth=100)
        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, rel)
        self.scan_pub = self.create_publisher(LaserScan, topics.SCAN, qos_profile("sensor"))
        self.gt_pub = self.create_publisher(PoseArray, topics.GROUND_TRUTH, rel)
        self.marker_pub = self.create_publisher(MarkerArray, topics.MARKERS, rel)
        self.wheel_pubs, self.gt_odom_pubs, self.wheel_subs = [], [], []
        for k, i in enumerate(self.ids):
            self.wheel_pubs.append(self.create_publisher(WheelState, topics.barrel_topic(i, "wheel_state"), rel))
            self.gt_odom_pubs.append(self.create_publisher(Odometry, topics.sim_ground_truth_topic(i), rel))
            self.wheel_subs.append(self.create_subscription(WheelCommand, topics.barrel_topic(i, "wheel_cmd"),
                                                            lambda m, k=k, i=i: self._on_wheel_cmd(k, i, m), rel))
        self.event_pub = self.create_publisher(SimEvent, topics.SIM_EVENTS, qos_profile("events"))
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, rel)
        self.cmd_pubs = {}
        radio_q = qos_profile("reliable", depth=topics.RADIO_QUEUE_DEPTH)     # a flood must not crowd the lead out
        for i in self.radios:
            self.cmd_pubs[i] = self.create_publisher(BarrelCommand, topics.barrel_topic(i, "command"), radio_q)
            self.create_subscription(BarrelCommand, topics.RADIO_PREFIX + topics.barrel_topic(i, "command"),
                                     lambda raw, i=i: self.radios[i].submit(self._t(), raw), radio_q, raw=True)
        if self.vehicle is not None:
            self.lead_pose_pub = self.create_publisher(PoseWithCovarianceStamped, topics.LEAD_POSE, rel)
            self.lead_twist_pub = self.create_publisher(TwistWithCovarianceStamped, topics.LEAD_TWIST, rel)
            self.lead_truth_pub = self.create_publisher(Odometry, topics.SIM_LEAD_TRUTH, rel)
            self.create_subscription(PoseStamped, topics.LEAD_GOAL_POSE, self._on_lead_goal, rel)
            self.load_server = ActionServer(self, Load, topics.LEAD_LOADER_ACTION, self._execute_load,
                                            goal_callback=self._on_load_goal)
        self.create_service(Trigger, topics.SIM_START_SERVICE, self._on_start)
        self.create_service(InjectFault, topics.SIM_FAULT_SERVICE, self._on_inject)

        scan_rate = p["scan_rate"] or SCAN_RATE_HZ[res]
        self.streams = [
            _Stream(1.0 / p["clock_period"], self._publish_clock),
            _Stream(scan_rate, self._publish_scan),
            _Stream(p["wheel_state_rate"], self._publish_wheel_states),
            _Stream(p["ground_truth_rate"], self._publish_ground_truth),
            _Stream(p["marker_rate"], self._publish_markers),
            _Stream(p["diagnostics_rate"], self._publish_diagnostics),
            _Stream(1.0 / p["clock_period"], self._world_tick),
        ]
        if self.vehicle is not None:
            self.streams.append(_Stream(p["lead_pose_rate"], self._publish_lead_pose))
        # Load the compiled plant and ray-casting loops now, not on the first tick of sim time.
        BarrelPlant([(0.0, 0.0, 0.0)], plant_params).advance(1, self.dt)
        self._scan_ranges(None)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["clock_period"] / self.rtf if self.rtf > 0 else 0.0005, self._tick, clock=steady)
        self.get_logger().info(
            f"scenario '{scenario.name}' with barrels {self.ids}; physics {p['physics_rate']:.0f} Hz, "
            f"real-time factor {self.rtf}, scan {self.laser.beams} beams at {scan_rate} Hz, "
            f"{'running' if self.running else f'waiting for {topics.SIM_START_SERVICE}'}")

    # -- parameters ---------------------------------------------------------------------------
    def _params(self) -> dict:
        defaults = {
            "scenario": "", "barrel_count": 0, "real_time_factor": 1.0, "physics_rate": 1000.0,
            "clock_period": 0.01, "scan_rate": 0.0, "wheel_state_rate": 50.0, "ground_truth_rate": 20.0,
            "marker_rate": 5.0, "autostart": True, "laser_noise_std": 0.005, "laser_quantization": 0.01,
            "radio_relay": False, "lockstep": True, "lockstep_period": 0.05, "lockstep_timeout": 2.0, "diagnostics_rate": 1.0,
            "lead_pose_rate": 10.0, "loader_duration": 5.0, "loader_reach": 3.0,
            **param_defaults(),
        }
        p = declare_params(self, defaults)
        if self.get_parameter("use_sim_time").value:
            raise ParameterInvalid("use_sim_time must be false for sim_node: it is the /clock source")
        if not (math.isfinite(p["real_time_factor"]) and p["real_time_factor"] >= 0):
            raise ParameterInvalid(f"real_time_factor must be >= 0 (0 = lock-step), got {p['real_time_factor']}")
        require_positive(p, ("physics_rate", "clock_period", "wheel_state_rate", "ground_truth_rate", "marker_rate",
                             "lockstep_period", "lockstep_timeout", "diagnostics_rate", "lead_pose_rate",
                             *(k for k in param_defaults() if k.startswith("plant.") and not k.startswith("plant.backlash"))))
        if min(p["plant.backlash_left"], p["plant.backlash_right"]) < 0:
            raise ParameterInvalid("plant.backlash_left and plant.backlash_right must be >= 0")
        if p["scan_rate"] < 0 or p["laser_noise_std"] < 0 or p["laser_quantization"] < 0:
            raise ParameterInvalid("scan_rate, laser_noise_std and laser_quantization must be >= 0")
        if p["physics_rate"] < 1000:
            raise ParameterInvalid(f"physics_rate must be >= 1000 Hz, got {p['physics_rate']}")
        return p

    # -- callbacks ----------------------------------------------------------------------------
    def _on_start(self, request, response):
        response.success = not self.running
        response.message = "started" if not self.running else "already running"
        self.running = True
        self._start_requested = time.monotonic()
        return response

    def _listeners_matched(self) -> bool:
        """Sim time starts once every publisher has a matched subscriber (or after 10 s of waiting)."""
        unmatched = [p.topic_name for p in self.publishers if p.get_subscription_count() < 1
                     and p.topic_name not in ("/rosout", "/parameter_events")]
        # and every barrel's WheelCommand publisher has matched this node's reader (its answers must arrive)
        unmatched += [s.topic_name for s in self.wheel_subs if s.get_publisher_count() < 1]
        if unmatched and time.monotonic() - self._start_requested < 10.0:
            return False
        if unmatched:
            self.get_logger().warn(f"starting although nobody listens to {', '.join(unmatched)}")
        return True

    def _on_wheel_cmd(self, k: int, barrel_id: int, msg: WheelCommand) -> None:
        if msg.barrel_id != barrel_id:
            self.wrong_id[barrel_id] += 1
            self.get_logger().warn(f"{topics.barrel_topic(barrel_id, 'wheel_cmd')}: barrel_id {msg.barrel_id} "
                                   "does not match the topic, ignored", throttle_duration_sec=5.0)
            return
        # int8 fields: never NaN or fractional. Beyond +-15 the 4-bit DAC saturates: clipped, counted.
        if max(abs(msg.left), abs(msg.right)) > H_BRIDGE_MAX:
            self.clipped[barrel_id] += 1
        self.plant.set_command(k, msg.left, msg.right)
        self.last_cmd_time[k] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def _on_lead_goal(self, msg: PoseStamped) -> None:
        """The lead's base controller: drive to the goal's x on the shoulder line (rest to rest), steering on the
        lead's own estimate, so it stops where its pose source reads the goal (off the truth by the drift then). A
        repeat of the goal taken is ignored. While the vehicle drives, a goal further on in its direction of travel
        moves its goal on (LeadVehicle.retarget: a lead that drives through); any other is refused and counted."""
        x = msg.pose.position.x
        v = self.vehicle
        if not math.isfinite(x) or msg.header.frame_id != topics.MAP_FRAME:
            self.goals_refused += 1
            self.get_logger().warn(f"{topics.LEAD_GOAL_POSE}: refused x={x!r} in frame {msg.header.frame_id!r} "
                                   f"(a finite x in '{topics.MAP_FRAME}')", throttle_duration_sec=5.0)
            return
        if self.lead_goal is not None and abs(self.lead_goal - x) < 1e-6:
            return
        if not v.arrived:
            ahead = self.lead_goal is not None and (x - self.lead_goal) * (v.goal - v.true_pose[0]) > 0
            try:
                if not ahead:
                    raise ValueError("not further on in its direction of travel")
                v.retarget(x - self.pose_source.drift[0])
            except ValueError as exc:
                self.goals_refused += 1
                self.get_logger().warn(f"{topics.LEAD_GOAL_POSE}: refused x={x:.2f} m while driving to "
                                       f"{self.lead_goal:.2f} m: {exc}", throttle_duration_sec=5.0)
                return
            self.lead_goal = x
            return
        self.lead_goal = x
        took = v.drive_to(x - self.pose_source.drift[0])
        self.get_logger().info(f"lead vehicle: driving from x={v.true_pose[0]:.2f} to {x:.2f} m ({took:.1f} s)")

    def _on_load_goal(self, goal) -> GoalResponse:
        if goal.op not in (Load.Goal.OP_LOAD, Load.Goal.OP_UNLOAD) or goal.barrel_id not in self.ids:
            self.get_logger().warn(f"{topics.LEAD_LOADER_ACTION}: rejected op {goal.op} of barrel {goal.barrel_id} "
                                   f"(OP_LOAD or OP_UNLOAD of one of barrels {self.ids})")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _execute_load(self, goal_handle):
        """One loader job (rsb_sim.loader): refused at once with the reason, or done after loader_duration of sim time."""
        g = goal_handle.request
        op, k = (LOAD if g.op == Load.Goal.OP_LOAD else UNLOAD), self.ids.index(g.barrel_id)
        problem = self.loader.request(self._t(), op, k, (g.drop.x, g.drop.y, g.drop.yaw), self.vehicle.true_pose,
                                      self.vehicle.arrived, self.plant.pose[k, :2])
        if problem:
            self.get_logger().warn(f"loader: cannot {op} barrel {g.barrel_id}: {problem}")
            goal_handle.abort()
            return Load.Result(success=False, message=problem)
        self.get_logger().info(f"loader: {op} barrel {g.barrel_id} ({self.loader.params.duration_s:g} s)")
        self._load_done = Future()
        self._load_handle = goal_handle
        await self._load_done
        self._load_done = None
        goal_handle.succeed()
        return Load.Result(success=True, message=f"barrel {g.barrel_id} {'aboard' if op == LOAD else 'set down'}")

    def _on_inject(self, request, response):
        pose = (request.pose.x, request.pose.y, request.pose.yaw)
        try:
            text = self.faults.inject(self._t(), request.barrel_id, request.kind, request.wheel, request.value,
                                      request.duration, pose)
        except FaultError as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().warn(f"fault injection refused: {exc}")
            return response
        response.success, response.message = True, text
        self.get_logger().warn(f"fault injected: {text}")
        cleared = request.kind == InjectFault.Request.CLEAR
        self._event(SimEvent.FAULT_CLEARED if cleared else SimEvent.FAULT_INJECTED, [request.barrel_id], text)
        return response

    def _t(self) -> float:
        return self.step_count * self.dt

    def _tick(self) -> None:
        if not self.running:
            return
        now = time.monotonic()
        if self.wall_origin is None:
            if not self._listeners_matched():
                return
            self.wall_origin = self.wall_start = now
            self._poll(0.0)
        if self.rtf > 0:
            target_steps = int((now - self.wall_origin) * self.rtf / self.dt)
            # Catch up at most 0.25 s of sim time per tick so callbacks keep being served.
            end = min(target_steps, self.step_count + int(0.25 / self.dt))
            if not self.lockstep:
                self._advance(end)
                return
            # Paced lock-step: sim time follows the wall clock within two clock periods (so /clock keeps its
            # 100 Hz) and crosses into the next control period only once every barrel has answered this one.
            # Time lost waiting (for the barrels, or for this process's own turn on the CPU) beyond that is not
            # caught up: the wall origin moves instead. Sim time never bursts ahead (at most two clock periods per
            # tick), so every node gets each of its timer periods and each scan, whatever the load.
            lag = target_steps - self.step_count - 2 * self.clock_steps
            if lag > 0:
                self.wall_origin += lag * self.dt / self.rtf
                end = self.step_count + 2 * self.clock_steps
            while self.step_count < end:
                if self.step_count % self.lockstep_steps == 0 and not self._barrels_answered(now):
                    return
                period_end = (self.step_count // self.lockstep_steps + 1) * self.lockstep_steps
                self._advance(min(end, period_end))
                if self.step_count == period_end:
                    self.waiting_since = now
            return
        if not self._barrels_answered(now):
            return
        self._advance(self.step_count + self.lockstep_steps)
        self.waiting_since = now

    def _barrels_answered(self, now: float) -> bool:
        """Lock-step: every barrel has sent its WheelCommand of the current period (or the timeout passed, counted)."""
        if self.waiting_since is None:
            return True
        if bool(np.all(self.last_cmd_time >= self._t() - 1e-9)):
            return True
        if now - self.waiting_since < self.lockstep_timeout or self.overdue_since != self._t():
            if now - self.waiting_since >= self.lockstep_timeout:
                # Past the timeout, but judged on the next tick: after a stall of this process the answers that
                # came meanwhile wait in the subscriptions' queues, and the executor runs this timer first.
                self.overdue_since = self._t()
                return False
            if np.any(self.last_cmd_time < 0.0):
                # Start-up handshake: a barrel's /clock reader can match after the first clock messages went out
                # (best effort and volatile, the QoS of rclpy's time source), and then waits for a time this node
                # would only publish after its answer. Until each barrel has answered once (which proves both
                # directions matched), the current time is repeated every tick; never again after that.
                self._publish_clock(self._t())
            return False
        self.lockstep_timeouts += 1
        missing = [i for i, t in zip(self.ids, self.last_cmd_time, strict=True) if t < self._t() - 1e-9]
        self.get_logger().warn(f"lock-step timeout at t={self._t():.2f} s: no WheelCommand for this period from "
                               f"barrel(s) {missing} within {self.lockstep_timeout} s")
        return True

    def _advance(self, end: int) -> None:
        """Step the plant to step `end`, in one compiled call per stretch between publications."""
        while self.step_count < end:
            next_due = min(math.ceil(s.due / self.dt - 1e-6) for s in self.streams)
            n = max(1, min(end, next_due) - self.step_count)
            self.plant.advance(n, self.dt)
            if self.vehicle is not None:
                self.vehicle.step(n * self.dt)
            self.step_count += n
            self._poll(self.step_count * self.dt)

    def _poll(self, t: float) -> None:
        for s in self.streams:
            s.poll(t)

    def _world_tick(self, t: float) -> None:
        """Every clock period: radio deliveries, fault expiry, contact and work-area events."""
        for i, radio in self.radios.items():
            for raw in radio.due(t):
                self.cmd_pubs[i].publish(raw)
        for text in self.faults.tick(t):
            self._event(SimEvent.FAULT_CLEARED, [], f"{text}: ended")
        if self.loader.job is not None:                 # only a lead vehicle serves the loader
            if self.loader.poll(t, self.plant.displace) is not None:
                self._load_done.set_result(True)
            elif self.step_count % round(1.0 / self.dt) < self.clock_steps:     # about 1 Hz
                self._load_handle.publish_feedback(Load.Feedback(remaining=self.loader.remaining(t)))
        for kind, ids, detail in self.world.update(self.plant.pose, self._on_road()):
            self._event(kind, ids, detail)

    def _on_road(self):
        """Per barrel: on the road (not riding on the lead), or None when every one is."""
        if not self.loader.aboard:
            return None
        return np.array([k not in self.loader.aboard for k in range(len(self.ids))])

    def _event(self, kind: int, ids, detail: str) -> None:
        ev = SimEvent(kind=kind, barrel_ids=sorted(int(i) for i in ids), detail=detail)
        ev.header.stamp, ev.header.frame_id = _stamp(self._t()), topics.MAP_FRAME
        self.event_pub.publish(ev)
        if kind in (SimEvent.CONTACT, SimEvent.LEFT_WORK_AREA):
            self.get_logger().warn(detail)

    # -- publications -------------------------------------------------------------------------
    def _publish_diagnostics(self, t: float) -> None:
        now = time.monotonic()
        wall = now - self.wall_start if self.wall_start is not None else 0.0
        lost = self.wall_origin - self.wall_start if self.wall_start is not None else 0.0
        sim = DiagnosticStatus(name="sim", hardware_id="sim_node", level=DiagnosticStatus.OK,
                               message=f"sim time {t:.2f} s")
        if self.lockstep_timeouts or any(self.clipped.values()) or any(self.wrong_id.values()):
            sim.level = DiagnosticStatus.WARN
        sim.values = [KeyValue(key="real_time_factor_achieved", value=f"{t / wall:.2f}" if wall > 0 else "-"),
                      KeyValue(key="wall_lost_s", value=f"{lost:.2f}"),
                      KeyValue(key="lockstep_timeouts", value=str(self.lockstep_timeouts)),
                      KeyValue(key="contacts", value=str(self.world.contacts)),
                      KeyValue(key="active_faults", value="; ".join(a.text for a in self.faults.active) or "none")]
        sim.values += [KeyValue(key=f"barrel_{i}.clipped_commands", value=str(self.clipped[i])) for i in self.ids]
        sim.values += [KeyValue(key=f"barrel_{i}.wrong_id_commands", value=str(self.wrong_id[i])) for i in self.ids]
        sim.values += [KeyValue(key=f"barrel_{i}.radio", value=f"sent {r.sent}, dropped {r.dropped}, "
                                f"delivered {r.delivered}") for i, r in self.radios.items()]
        if self.vehicle is not None:
            x, y, yaw = self.vehicle.true_pose
            sim.values += [KeyValue(key="lead.true_pose", value=f"{x:.3f} {y:.3f} {yaw:.4f}"),
                           KeyValue(key="lead.speed", value=f"{self.vehicle.speed:.3f}"),
                           KeyValue(key="lead.goals_refused", value=str(self.goals_refused))]
        arr = DiagnosticArray(status=[sim])
        arr.header.stamp = _stamp(t)
        self.diag_pub.publish(arr)

    def _publish_clock(self, t: float) -> None:
        self.clock_pub.publish(ClockMsg(clock=_stamp(t)))

    def _scan_ranges(self, rng) -> np.ndarray:
        circles = np.column_stack([self.plant.pose[:, :2], np.full(self.plant.n, self.barrel_radius)])
        if len(self.static_circles):
            circles = np.vstack([circles, self.static_circles])
        pose = self.vehicle.laser_pose if self.vehicle is not None else self.laser_pose
        return scan(pose, self.laser, circles, self.static_segments, rng)

    def _publish_scan(self, t: float) -> None:
        ranges = self._scan_ranges(self.rng)
        msg = LaserScan()
        msg.header.stamp = _stamp(t)
        msg.header.frame_id = topics.LASER_FRAME
        angles = self.laser.angles()
        msg.angle_min, msg.angle_max = float(angles[0]), float(angles[-1])
        msg.angle_increment = float(angles[1] - angles[0])
        msg.time_increment = 0.0          # beams are taken at one instant in this model
        msg.scan_time = float(self.streams[1].period)
        msg.range_min, msg.range_max = self.laser.min_range, self.laser.max_range
        msg.ranges = ranges.astype(np.float32).tolist()
        self.scan_pub.publish(msg)

    def _publish_wheel_states(self, t: float) -> None:
        counts, angles = self.plant.encoder_reading()
        cpr = self.plant.p.counts_per_revolution
        stamp = _stamp(t)
        for k, i in enumerate(self.ids):
            m = WheelState(barrel_id=i, counts_per_revolution=cpr, left_counts=int(counts[k, 0]),
                           right_counts=int(counts[k, 1]), left_angle=float(angles[k, 0]),
                           right_angle=float(angles[k, 1]))
            m.header.stamp = stamp
            m.header.frame_id = topics.barrel_frame(i)
            self.wheel_pubs[k].publish(m)

    def _pose_msg(self, k: int) -> Pose:
        """Barrel k's true pose; NaN while it rides on the lead (not on the road)."""
        if k in self.loader.aboard:
            return planar_to_pose(math.nan, math.nan, 0.0)
        return planar_to_pose(*self.plant.pose[k])

    def _publish_ground_truth(self, t: float) -> None:
        stamp = _stamp(t)
        arr = PoseArray()
        arr.header.stamp, arr.header.frame_id = stamp, topics.MAP_FRAME
        v, w = self.plant.twist()
        for k, i in enumerate(self.ids):
            pose = self._pose_msg(k)
            arr.poses.append(pose)
            odom = Odometry()
            odom.header.stamp, odom.header.frame_id = stamp, topics.MAP_FRAME
            odom.child_frame_id = topics.barrel_frame(i)
            odom.pose.pose = pose
            odom.twist.twist.linear.x, odom.twist.twist.angular.z = float(v[k]), float(w[k])
            self.gt_odom_pubs[k].publish(odom)
        self.gt_pub.publish(arr)
        if self.vehicle is not None:
            odom = Odometry()
            odom.header.stamp, odom.header.frame_id = stamp, topics.MAP_FRAME
            odom.child_frame_id = topics.LEAD_FRAME
            odom.pose.pose = planar_to_pose(*self.vehicle.true_pose)
            odom.twist.twist.linear.x = float(self.vehicle.speed)           # child frame: forward
            self.lead_truth_pub.publish(odom)

    def _publish_lead_pose(self, t: float) -> None:
        """The lead's own localization (PoseSource: drift and white noise), with its nominal covariance."""
        msg = PoseWithCovarianceStamped()
        msg.header.stamp, msg.header.frame_id = _stamp(t), topics.MAP_FRAME
        msg.pose.pose = planar_to_pose(*self.pose_source.measure(self.vehicle.true_pose))
        msg.pose.covariance = covariance36(self.pose_source.covariance, unestimated=1e6)   # z, roll, pitch: not estimated
        self.lead_pose_pub.publish(msg)
        tw = TwistWithCovarianceStamped()           # its wheels and gyro, of the same instant
        tw.header.stamp, tw.header.frame_id = msg.header.stamp, topics.LEAD_FRAME
        speed, rate = self.pose_source.measure_twist(self.vehicle.speed, 0.0)
        tw.twist.twist.linear.x, tw.twist.twist.angular.z = speed, rate
        var_v, var_w = self.pose_source.twist_variances
        tw.twist.covariance = [0.0] * 36
        for k in range(6):
            tw.twist.covariance[7 * k] = {0: var_v, 5: var_w}.get(k, 1e6)     # vy, vz, roll, pitch: not measured
        self.lead_twist_pub.publish(tw)

    def _publish_markers(self, t: float) -> None:
        stamp = _stamp(t)
        arr = MarkerArray()
        for k, i in enumerate(self.ids):
            m = Marker()
            m.header.stamp, m.header.frame_id = stamp, topics.MAP_FRAME
            m.ns, m.id, m.type, m.action = "barrels", i, Marker.CYLINDER, Marker.ADD
            aboard = k in self.loader.aboard                  # drawn on the lead, 1 m up
            m.pose = planar_to_pose(*(self.vehicle.true_pose if aboard else self.plant.pose[k]))
            m.pose.position.z = 0.65 + (1.0 if aboard else 0.0)
            m.scale.x = m.scale.y = 2 * self.barrel_radius
            m.scale.z = 1.3                                # drum about 130 cm high (thesis 1.2)
            m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 0.45, 0.0, 1.0
            arr.markers.append(m)
        area = Marker()
        area.header.stamp, area.header.frame_id = stamp, topics.MAP_FRAME
        area.ns, area.id, area.type, area.action = "work_area", 0, Marker.LINE_STRIP, Marker.ADD
        area.pose.orientation.w = 1.0
        area.scale.x = 0.05
        area.color.g, area.color.a = 1.0, 1.0
        poly = list(self.scenario.world.work_area)
        area.points = [Point(x=float(x), y=float(y)) for x, y in poly + poly[:1]]
        arr.markers.append(area)
        if self.vehicle is not None:                   # the lead vehicle, about 1.6 m x 1.0 m x 1.0 m
            lead = Marker()
            lead.header.stamp, lead.header.frame_id = stamp, topics.MAP_FRAME
            lead.ns, lead.id, lead.type, lead.action = "lead_vehicle", 0, Marker.CUBE, Marker.ADD
            lead.pose = planar_to_pose(*self.vehicle.true_pose)
            lead.pose.position.z = 0.5
            lead.scale.x, lead.scale.y, lead.scale.z = 1.6, 1.0, 1.0
            lead.color.r, lead.color.g, lead.color.b, lead.color.a = 0.2, 0.4, 1.0, 0.9
            arr.markers.append(lead)
        self.marker_pub.publish(arr)


def main(args=None) -> int:
    return run_node(SimNode, args, name="sim_node")


if __name__ == "__main__":
    raise SystemExit(main())
