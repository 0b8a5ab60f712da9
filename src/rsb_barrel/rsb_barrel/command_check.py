"""Acceptance check of a lead command before it can move the barrel (thesis 2.3.1: every command verified).

ROS-free: works on any object with the BarrelCommand field names. The reason codes are the
REJECT_* constants of rsb_msgs/BarrelStatus; a rejected command changes nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

from rsb_common import time_law
from rsb_common.integrity import command_intact, seal_command
from rsb_msgs.msg import BarrelCommand, BarrelStatus

MODE_NAMES = {BarrelCommand.MODE_STOP: "STOP", BarrelCommand.MODE_HOLD: "HOLD", BarrelCommand.MODE_MOVE: "MOVE", BarrelCommand.MODE_TURN_IN_PLACE: "TURN_IN_PLACE"}


@dataclass(frozen=True)
class CommandLimits:
    max_duration: float = 60.0          # s, longest segment accepted
    max_segment_distance: float = 3.0   # m, waypoint to measured pose (thesis 6.2.1: local moves < 2 m)
    max_coordinate: float = 10_000.0    # m, |x|, |y| of any pose in the map frame
    supported_modes: frozenset = frozenset(MODE_NAMES)


@dataclass(frozen=True)
class Verdict:
    accepted: bool
    reason: int = BarrelStatus.REJECT_NONE
    detail: str = ""


def _reject(reason: int, detail: str) -> Verdict:
    return Verdict(False, reason, detail)


def check_command(cmd, barrel_id: int, last_accepted_seq: int, motion_enabled: bool,
                  limits: CommandLimits = CommandLimits()) -> Verdict:
    """Verdict on one command, the checks in order: integrity, addressee, sequence, fields, enable."""
    if not command_intact(cmd):
        return _reject(BarrelStatus.REJECT_INTEGRITY, f"crc32 mismatch on seq {cmd.seq}")
    if cmd.barrel_id != barrel_id:
        return _reject(BarrelStatus.REJECT_WRONG_ID, f"addressed to barrel {cmd.barrel_id}, this is barrel {barrel_id}")
    if cmd.seq == last_accepted_seq:
        return _reject(BarrelStatus.REJECT_DUPLICATE_SEQ, f"seq {cmd.seq} already accepted")
    if cmd.seq < last_accepted_seq:
        return _reject(BarrelStatus.REJECT_STALE_SEQ, f"seq {cmd.seq} older than last accepted {last_accepted_seq}")
    fields = {"measured_pose.x": cmd.measured_pose.x, "measured_pose.y": cmd.measured_pose.y,
              "measured_pose.yaw": cmd.measured_pose.yaw, "waypoint.x": cmd.waypoint.x,
              "waypoint.y": cmd.waypoint.y, "waypoint.yaw": cmd.waypoint.yaw, "duration": cmd.duration}
    bad = [k for k, v in fields.items() if not math.isfinite(v)]
    if bad:
        return _reject(BarrelStatus.REJECT_NOT_FINITE, f"not finite: {', '.join(bad)}")
    if cmd.mode not in MODE_NAMES:
        return _reject(BarrelStatus.REJECT_OUT_OF_RANGE, f"mode {cmd.mode} unknown")
    if cmd.time_law not in time_law.NAMES:
        return _reject(BarrelStatus.REJECT_OUT_OF_RANGE, f"time_law {cmd.time_law} unknown (known: {time_law.known()})")
    if cmd.mode not in limits.supported_modes:
        return _reject(BarrelStatus.REJECT_OUT_OF_RANGE, f"mode {MODE_NAMES[cmd.mode]} not supported by this controller")
    far = [k for k in ("measured_pose.x", "measured_pose.y", "waypoint.x", "waypoint.y")
           if abs(fields[k]) > limits.max_coordinate]
    if far:
        return _reject(BarrelStatus.REJECT_OUT_OF_RANGE, f"{', '.join(far)} beyond +-{limits.max_coordinate:g} m")
    if getattr(cmd, "reset_pose", False) and getattr(cmd, "relative", False):
        return _reject(BarrelStatus.REJECT_OUT_OF_RANGE, "reset_pose with relative: a relative command has no pose")
    if cmd.mode in (BarrelCommand.MODE_MOVE, BarrelCommand.MODE_TURN_IN_PLACE):
        if not 0.0 < cmd.duration <= limits.max_duration:
            return _reject(BarrelStatus.REJECT_OUT_OF_RANGE,
                           f"duration {cmd.duration:g} s outside (0, {limits.max_duration:g}] s")
        if getattr(cmd, "relative", False):
            dist = math.hypot(cmd.waypoint.x, cmd.waypoint.y)          # in the barrel's own frame
        else:
            dist = math.hypot(cmd.waypoint.x - cmd.measured_pose.x, cmd.waypoint.y - cmd.measured_pose.y)
        if dist > limits.max_segment_distance:
            return _reject(BarrelStatus.REJECT_OUT_OF_RANGE, f"waypoint {dist:.2f} m away, limit "
                                                f"{limits.max_segment_distance:g} m")
        if not motion_enabled:
            return _reject(BarrelStatus.REJECT_NOT_ENABLED, f"{MODE_NAMES[cmd.mode]} while run-enable is off")
    elif cmd.duration < 0.0:
        return _reject(BarrelStatus.REJECT_OUT_OF_RANGE, f"duration {cmd.duration:g} s is negative")
    return Verdict(True)


def command_record(barrel_id: int, seq: int, mode: int, measured_pose, waypoint=None, duration: float = 0.0,
                   use_waypoint_yaw: bool = False, stamp=(0, 0), relative: bool = False,
                   law: int = time_law.CUBIC, reset_pose: bool = False, measured_stamp: float = 0.0):
    """A sealed command with BarrelCommand's fields, for in-process use (harness, experiments, tests); measured_stamp
    in s (0: not carried)."""
    def pose(p):
        return SimpleNamespace(x=float(p[0]), y=float(p[1]), yaw=float(p[2]) if len(p) > 2 else 0.0)
    sec, nanosec = divmod(round(measured_stamp * 1e9), 10**9)
    cmd = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=stamp[0], nanosec=stamp[1]),
                                                 frame_id="map"),
                          barrel_id=barrel_id, seq=seq, mode=mode, measured_pose=pose(measured_pose),
                          measured_stamp=SimpleNamespace(sec=sec, nanosec=nanosec),
                          waypoint=pose(waypoint if waypoint is not None else measured_pose),
                          use_waypoint_yaw=use_waypoint_yaw, relative=relative, duration=float(duration),
                          time_law=law, reset_pose=reset_pose, crc32=0)
    return seal_command(cmd)
