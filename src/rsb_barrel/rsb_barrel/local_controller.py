"""The barrel's local controller (thesis 4.1, 4.3 and the safety duties of 2.3.1), ROS-free: accepts or rejects lead commands, runs the wheel PID every control period, dead-reckons, and enforces the heartbeat and the discrepancy check.

barrel_node wraps it for ROS; the simulator's in-process harness steps it directly, so both use
the same code. Times are seconds on one clock (sim time in simulation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rsb_common.geometry import carried, to_map_frame, to_robot_frame, wrap_angle
from rsb_common.odometry_buffer import OdometryBuffer
from rsb_common.paths import plan_local_path
from rsb_common.scenario import RobotParams
from rsb_msgs.msg import BarrelCommand, BarrelStatus

from .command_check import MODE_NAMES, CommandLimits, Verdict, check_command
from .dead_reckoning import DeadReckoning
from .heartbeat import CAUSE_TIMEOUT, TRIPPED, HeartbeatWatchdog
from .pid import WheelPID
from .schemes import SCHEMES, OriginalSegment, RevisedSegment, TrackingGains, TrackingSegment
from .trajectory import time_law_s, waypoints, wheel_setpoints

MEASUREMENT_HORIZON = 5.0   # s of own odometry kept: a measured pose may be this old on arrival (the lead resends for 3 s)

# rsb_msgs/BarrelStatus STATE_* and FAULT_* (a test keeps them equal).


@dataclass(frozen=True)
class ControllerConfig:
    barrel_id: int
    control_period: float = 0.05          # s (thesis 4.3.4)
    kp: float = 20.0                      # thesis 4.4.2
    ki: float = 0.8
    kd: float = 5.0
    pid_form: str = "per_cycle"           # gains per control cycle, or per second (eq. 4-17 literally): pid.py
    heartbeat_timeout: float = 0.5        # s
    wheel_state_timeout: float = 0.5      # s
    wheel_radius: float = 0.10            # m, the controller's model
    track_width: float = RobotParams.track_width   # m, D
    discrepancy_threshold: float = 0.5    # m
    catch_up_limit: float = 1.0           # s: a segment runs on the lead's clock from its command's stamp, if that
                                          # is at most this old on arrival (0: from arrival, as the thesis)
    scheme: str = "revised"               # original (Fig. 4-7) | revised (Fig. 4-8) | tracking (Kanayama)
    tracking: TrackingGains = field(default_factory=TrackingGains)
    hold_deadband: float = 0.05           # rad, tracking scheme at rest: no drive within this wheel error
    limits: CommandLimits = field(default_factory=CommandLimits)

    def __post_init__(self):
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        if not self.control_period > 0:
            raise ValueError(f"control_period must be > 0, got {self.control_period}")
        if not 0.0 <= self.catch_up_limit < math.inf:
            raise ValueError(f"catch_up_limit must be a finite number >= 0, got {self.catch_up_limit}")


# ControllerConfig fields that are plain node parameters (barrel_node, and the experiments read them from
# barrel.yaml); barrel_id, the tracking gains and the command limits are built separately.
PARAMETERS = ("control_period", "kp", "ki", "kd", "pid_form", "scheme", "hold_deadband", "heartbeat_timeout",
              "wheel_state_timeout", "wheel_radius", "track_width", "discrepancy_threshold", "catch_up_limit")


class _Relative:
    """A relative command seen with its waypoint turned into our odometry frame (the rest unchanged)."""

    def __init__(self, cmd, waypoint):
        self._cmd = cmd
        self.waypoint = type("Pose", (), {"x": waypoint[0], "y": waypoint[1], "yaw": waypoint[2]})()

    def __getattr__(self, name):
        return getattr(self._cmd, name)


class LocalController:
    def __init__(self, cfg: ControllerConfig):
        self.cfg = cfg
        self.watchdog = HeartbeatWatchdog(cfg.heartbeat_timeout)
        self.pid = WheelPID(cfg.kp, cfg.ki, cfg.kd, cfg.control_period, form=cfg.pid_form)
        self.odom = DeadReckoning(cfg.wheel_radius, cfg.track_width)            # map frame: reset to every fix
        self.odom_continuous = DeadReckoning(cfg.wheel_radius, cfg.track_width)  # odom frame (REP-105): never reset
        self.odom_history = OdometryBuffer(MEASUREMENT_HORIZON, max_extrapolation_s=0.0)   # odom_continuous by time
        self.pose_known = False
        self.wheels = None               # latest encoder wheel angles (left, right), rad
        self.wheels_time = None
        self.hold_setpoint = None
        self.segment = None              # (start time, wheel-angle set points (k, 2)) of a MOVE / TURN
        self.armed_at = 0
        self.state = BarrelStatus.STATE_IDLE
        self.fault_flags = 0
        self.last_accepted_seq = 0
        self.last_rejected_seq = 0
        self.last_reject_reason = 0
        self.last_reject_detail = ""
        self.log = []                    # (level, text) for the adapter to report; drained by it

    # -- inputs -------------------------------------------------------------------------------
    def on_heartbeat(self, now: float, counter: int, run_enable: bool, intact: bool) -> None:
        self.watchdog.feed(now, counter, run_enable, intact)

    def on_wheels(self, now: float, left_angle: float, right_angle: float) -> None:
        self.wheels = (left_angle, right_angle)
        self.wheels_time = now
        self.odom.update(left_angle, right_angle)
        self.odom_continuous.update(left_angle, right_angle)
        self.odom_history.add(now, self.odom_continuous.pose)

    def _segment_start(self, now: float, cmd) -> float:
        """When the segment began on the shared clock: its command's stamp (the plan's time, so a command the radio
        delayed is caught up, not carried as lag into every later segment), never more than catch_up_limit before
        arrival and never after it; an unstamped command (0) starts on arrival."""
        stamp = getattr(cmd, "header", None)
        issued = stamp.stamp.sec + 1e-9 * stamp.stamp.nanosec if stamp is not None else 0.0
        if issued <= 0.0 or self.cfg.catch_up_limit <= 0.0:
            return now
        return min(now, max(issued, now - self.cfg.catch_up_limit))

    def on_command(self, now: float, cmd) -> Verdict:
        """Check a BarrelCommand (or any object with its fields); a rejected one changes nothing but the report."""
        verdict = check_command(cmd, self.cfg.barrel_id, self.last_accepted_seq, self.watchdog.enabled,
                                self.cfg.limits)
        relative = bool(getattr(cmd, "relative", False))
        if relative:       # no lead fix: plan from our own odometry, the waypoint given in our frame {R}
            measured = self.odom.pose
            x, y = to_map_frame(measured, [(cmd.waypoint.x, cmd.waypoint.y)])[0]
            cmd = _Relative(cmd, (float(x), float(y), measured[2] + cmd.waypoint.yaw))
        else:
            measured = (cmd.measured_pose.x, cmd.measured_pose.y, cmd.measured_pose.yaw)
            if verdict.accepted:
                measured, verdict = self._measured_now(now, cmd, measured)
        plan = None
        if verdict.accepted and cmd.mode in (BarrelCommand.MODE_MOVE, BarrelCommand.MODE_TURN_IN_PLACE):
            plan, verdict = self._plan(cmd, measured)
        if not verdict.accepted:
            return self.reject(cmd.seq, verdict)
        self.last_accepted_seq = cmd.seq
        if not relative:
            if self.pose_known and getattr(cmd, "reset_pose", False):
                self.log.append(("info", f"pose reset by the lead to ({measured[0]:.2f}, {measured[1]:.2f}), "
                                         f"{math.hypot(measured[0] - self.odom.x, measured[1] - self.odom.y):.2f} m "
                                         "from the odometry"))
            elif self.pose_known:
                gap = math.hypot(measured[0] - self.odom.x, measured[1] - self.odom.y)
                if gap > self.cfg.discrepancy_threshold:
                    self._fault(BarrelStatus.FAULT_DISCREPANCY, f"odometry and lead's measurement disagree by {gap:.2f} m "
                                                   f"(threshold {self.cfg.discrepancy_threshold} m)")
            self.odom.reset(measured)
            self.pose_known = True
        if self.state != BarrelStatus.STATE_FAULT:
            if cmd.mode == BarrelCommand.MODE_STOP:
                self.state, self.hold_setpoint, self.segment = BarrelStatus.STATE_STOPPED, None, None
            elif cmd.mode == BarrelCommand.MODE_HOLD:
                self.state, self.hold_setpoint, self.segment = BarrelStatus.STATE_HOLDING, self.wheels, None
                self.pid.reset()
            else:
                self.state, self.segment = BarrelStatus.STATE_MOVING, (self._segment_start(now, cmd), plan)
                self.pid.reset()
        self.log.append(("debug", f"accepted seq {cmd.seq} {MODE_NAMES[cmd.mode]}"))
        return verdict

    def _measured_now(self, now: float, cmd, measured) -> tuple[tuple, Verdict]:
        """The lead's measured pose, of its measured_stamp, carried to now by our own odometry since that instant (the
        radio's delay and the lead's resends cost no error); not carried when unstamped (0) or before any encoder
        reading. Refused when stamped after now (beyond one control period of clock offset) or before the odometry
        kept."""
        ts = getattr(cmd, "measured_stamp", None)
        t = 0.0 if ts is None else ts.sec + 1e-9 * ts.nanosec
        oldest = self.odom_history.oldest_stamp
        if t <= 0.0 or oldest is None:
            return measured, Verdict(True)
        if t > now + self.cfg.control_period:
            return measured, Verdict(False, BarrelStatus.REJECT_OUT_OF_RANGE,
                                     f"measured_stamp {t:.3f} s is after the command's arrival at {now:.3f} s")
        if t < oldest - self.cfg.control_period:
            return measured, Verdict(False, BarrelStatus.REJECT_OUT_OF_RANGE,
                                     f"measured pose {now - t:.2f} s old: older than the {now - oldest:.1f} s of "
                                     "odometry kept")
        return carried(measured, self.odom_history.at(t), self.odom_history.at(now)), Verdict(True)

    def reject(self, seq: int, verdict: Verdict) -> Verdict:
        """Report a rejected command (here or by the radio guard): nothing else changes."""
        self.last_rejected_seq = seq
        self.last_reject_reason, self.last_reject_detail = verdict.reason, verdict.detail
        self.log.append(("warn", f"rejected command seq {seq}: {verdict.detail}"))
        return verdict

    def new_session(self) -> None:
        """A new lead session (radio_guard): its sequence numbers and heartbeat counters start over; the motion
        state stays as it is until the new lead commands."""
        self.last_accepted_seq = 0
        self.watchdog.last_counter = None

    def _plan(self, cmd, measured):
        """(segment, verdict): the local trajectory to the waypoint (4.3.2) and the scheme that executes it."""
        cfg = self.cfg
        if self.wheels is None:
            return None, Verdict(False, BarrelStatus.REJECT_OUT_OF_RANGE, "no encoder reading yet: cannot plan wheel set points")
        n = max(1, round(cmd.duration / cfg.control_period))
        t = np.arange(1, n + 1) * (cmd.duration / n)
        if cmd.mode == BarrelCommand.MODE_TURN_IN_PLACE:
            turn = wrap_angle(float(cmd.waypoint.yaw - measured[2]))
            arc = cfg.track_width / 2.0 * time_law_s(turn, cmd.duration, t, cmd.time_law) / cfg.wheel_radius
            return RevisedSegment(self.wheels, np.column_stack([-arc, arc])), Verdict(True)
        rel_yaw = cmd.waypoint.yaw - measured[2] if cmd.use_waypoint_yaw else None
        try:
            path = plan_local_path(*to_robot_frame(measured, (cmd.waypoint.x, cmd.waypoint.y)),
                                   None if rel_yaw is None else wrap_angle(float(rel_yaw)))
        except ValueError as exc:
            return None, Verdict(False, BarrelStatus.REJECT_OUT_OF_RANGE, f"no local path: {exc}")
        points, s = waypoints(path, cmd.duration, cmd.duration / n, cmd.time_law)
        increments = wheel_setpoints(path, s, cfg.wheel_radius, cfg.track_width)
        if cfg.scheme == "revised":
            return RevisedSegment(self.wheels, increments), Verdict(True)
        plan_map = to_map_frame(measured, points)
        if cfg.scheme == "original":
            return OriginalSegment(plan_map, cfg.wheel_radius, cfg.track_width), Verdict(True)
        return TrackingSegment(self.wheels, increments, plan_map, cfg.control_period, cfg.wheel_radius,
                               cfg.track_width, cfg.tracking), Verdict(True)

    def _fault(self, flag: int, why: str) -> None:
        if not self.fault_flags & flag:
            self.log.append(("error", f"local fault: {why}; motors off"))
        self.fault_flags |= flag
        self.state, self.hold_setpoint, self.segment = BarrelStatus.STATE_FAULT, None, None

    # -- control cycle ------------------------------------------------------------------------
    def step(self, now: float) -> tuple[int, int]:
        """One control period: safety checks, then the H-bridge inputs (left, right)."""
        enabled = self.watchdog.check(now)
        if self.watchdog.arm_count != self.armed_at:
            # The lead re-armed the team (run-enable off, then on): local faults are cleared and
            # the barrel waits for a new command.
            self.armed_at = self.watchdog.arm_count
            self.fault_flags &= ~BarrelStatus.FAULT_DISCREPANCY
            if self.state in (BarrelStatus.STATE_FAULT, BarrelStatus.STATE_STOPPED):
                self.state = BarrelStatus.STATE_IDLE
        flags = self.fault_flags & BarrelStatus.FAULT_DISCREPANCY    # latched until re-armed
        if self.watchdog.state == TRIPPED:
            flags |= BarrelStatus.FAULT_HEARTBEAT_LOST if self.watchdog.cause == CAUSE_TIMEOUT else BarrelStatus.FAULT_RUN_DISABLED
        if not enabled and self.state in (BarrelStatus.STATE_HOLDING, BarrelStatus.STATE_MOVING):
            self.state, self.hold_setpoint, self.segment = BarrelStatus.STATE_STOPPED, None, None
        stale = self.wheels_time is None or now - self.wheels_time > self.cfg.wheel_state_timeout
        if stale and self.wheels_time is not None:
            flags |= BarrelStatus.FAULT_WHEEL_STATE_STALE
        self.fault_flags = flags
        if self.state == BarrelStatus.STATE_HOLDING and self.hold_setpoint is None and self.wheels is not None:
            self.hold_setpoint = self.wheels      # HOLD accepted before the first encoder reading
        setpoint, deadband = None, 0.0
        if self.state in (BarrelStatus.STATE_MOVING, BarrelStatus.STATE_HOLDING) and self.segment is not None and self.wheels is not None:
            t0, segment = self.segment
            k = round((now - t0) / self.cfg.control_period)
            setpoint = segment.setpoint(k, self.odom.pose, self.wheels)
            if k >= segment.periods:      # segment done: the scheme holds its end (state HOLDING)
                self.state = BarrelStatus.STATE_HOLDING
                if isinstance(segment, TrackingSegment):
                    deadband = self.cfg.hold_deadband
        elif self.state == BarrelStatus.STATE_HOLDING:
            setpoint = self.hold_setpoint
        if enabled and not stale and setpoint is not None:
            left, right = self.pid.update(setpoint, self.wheels, deadband)
            return int(left), int(right)
        return 0, 0
