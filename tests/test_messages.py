"""rsb_msgs: the rosidl-built types round-trip through CDR, agree with rosbags' view of the .msg files, and carry integrity checks."""
from __future__ import annotations

import copy
import json
import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from rsb_barrel import command_check as cc
from rsb_common import integrity
from rsb_msgs.msg import (
    BarrelCommand,
    BarrelProgress,
    BarrelStatus,
    Heartbeat,
    LeadState,
    PlanarPose,
    WheelCommand,
    WheelState,
)
from rsb_msgs.msg import Plan as PlanMsg
from rsbtools.bag import msg_dir, typestore

KEY = bytes(range(32))


def _command(**kw) -> BarrelCommand:
    cmd = BarrelCommand(barrel_id=3, session=1_765_000_000_123_456_789, barrel_boot=0xDEAD_BEEF_0000_0001, seq=42,
                        mode=BarrelCommand.MODE_MOVE, duration=5.0, use_waypoint_yaw=True)
    cmd.header.stamp.sec, cmd.header.stamp.nanosec, cmd.header.frame_id = 12, 500_000_000, "map"
    cmd.measured_pose = PlanarPose(x=1.5, y=-2.25, yaw=0.3)
    cmd.waypoint = PlanarPose(x=2.5, y=-1.25, yaw=1.1)
    for k, v in kw.items():
        setattr(cmd, k, v)
    return integrity.seal_command(cmd, KEY)


def _status() -> BarrelStatus:
    s = BarrelStatus(barrel_id=7, last_accepted_seq=9, last_rejected_seq=10,
                     last_reject_reason=BarrelStatus.REJECT_STALE_SEQ, last_reject_detail="seq 10 older than 11",
                     state=BarrelStatus.STATE_FAULT,
                     fault_flags=BarrelStatus.FAULT_DISCREPANCY | BarrelStatus.FAULT_HEARTBEAT_LOST)
    s.odom_pose = PlanarPose(x=-3.0, y=4.0, yaw=-math.pi / 2)
    s.boot_id, s.session, s.commands_rejected, s.heartbeats_rejected, s.auth_rejected = 99, 12345, 7, 3, 4
    return integrity.seal_status(s, KEY)


def _lead_state() -> LeadState:
    msg = LeadState(phase=LeadState.PHASE_EXECUTE, reason="", run_enable=True, has_plan=True, max_deviation=0.042)
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 31, 250_000_000, "map"
    msg.plan_start.sec = 20
    msg.barrels = [BarrelProgress(barrel_id=1, fix=PlanarPose(x=1.0, y=-2.0, yaw=0.5), fix_age=0.03, progress=0.4,
                                  deviation=0.02, final_error=0.01, barrel_state=BarrelStatus.STATE_MOVING,
                                  fault_flags=0, last_reject_reason=BarrelStatus.REJECT_STALE_SEQ,
                                  last_reject_detail="seq 3 older than 4"),
                   BarrelProgress(barrel_id=2, fix=PlanarPose(x=3.0, y=4.0, yaw=-1.0), fix_age=1.5, progress=1.0,
                                  deviation=0.1, final_error=0.03, barrel_state=BarrelStatus.STATE_HOLDING)]
    return msg


def _plan() -> PlanMsg:
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    msg = PlanMsg(barrel_ids=[1, 2], period=5.0, time_law=BarrelCommand.TIME_LAW_TRAPEZOID, makespan=35.0,
                  lower_bound=21.5, plan_time=3.9, combinations_tried=4, priority_first=[2], priority_second=[1],
                  min_separation=0.83, in_work_area=True, visibility_ok=True, speed_ok=False)
    msg.header.stamp.sec, msg.header.frame_id = 20, "map"
    for i in (1, 2):
        path = Path()
        path.header.frame_id = "map"
        for k in range(3):
            ps = PoseStamped()
            ps.header.stamp.sec, ps.header.stamp.nanosec = 20, k * 100_000_000
            ps.pose.position.x, ps.pose.position.y, ps.pose.orientation.w = float(i), 0.1 * k, 1.0
            path.poses.append(ps)
        msg.paths.append(path)
        msg.targets.append(PlanarPose(x=float(i), y=0.2, yaw=0.0))
    return msg


def _samples():
    hb = integrity.seal_heartbeat(Heartbeat(session=5, counter=77, run_enable=True), KEY)
    ws = WheelState(barrel_id=2, left_counts=-1234, right_counts=98765, counts_per_revolution=2000,
                    left_angle=-3.877, right_angle=310.27)
    return [_command(), _status(), hb, WheelCommand(barrel_id=5, left=-15, right=15), ws, _lead_state(), _plan()]


@pytest.mark.parametrize("msg", _samples(), ids=lambda m: type(m).__name__)
def test_rclpy_round_trip(msg):
    back = deserialize_message(serialize_message(msg), type(msg))
    assert back == msg


@pytest.mark.parametrize("msg", _samples(), ids=lambda m: type(m).__name__)
def test_rosbags_reads_rclpy_bytes_and_back(msg):
    """rosbags' types, parsed from our .msg files, decode rclpy's CDR and re-encode it to the same message."""
    ts = typestore()
    name = f"rsb_msgs/msg/{type(msg).__name__}"
    decoded = ts.deserialize_cdr(bytes(serialize_message(msg)), name)
    again = deserialize_message(bytes(ts.serialize_cdr(decoded, name)), type(msg))
    assert again == msg


def test_rosbags_type_hash_matches_rosidl():
    """The RIHS01 hash rosbags computes from the .msg text equals the one rosidl generated at build time,
    so bags written with rosbags carry the type hashes ROS tools expect."""
    ts = typestore()
    names = [f.stem for f in msg_dir().glob("*.msg")]
    assert set(names) >= {"BarrelCommand", "BarrelStatus", "Heartbeat", "WheelCommand", "WheelState", "PlanarPose",
                          "LeadState", "BarrelProgress", "Plan"}
    for name in names:
        generated = json.loads((msg_dir() / f"{name}.json").read_text())["type_hashes"]
        expected = {h["type_name"]: h["hash_string"] for h in generated}[f"rsb_msgs/msg/{name}"]
        assert ts.hash_rihs01(f"rsb_msgs/msg/{name}") == expected, name


def test_wheel_command_range_constants():
    assert (WheelCommand.MIN_COMMAND, WheelCommand.MAX_COMMAND) == (-15, 15)


def test_protocol_constants_come_from_the_interfaces():
    """The ROS-free controller uses the generated message constants; it keeps no Python copies."""
    copies = [n for n in vars(cc) if n.startswith(("MODE_STOP", "MODE_HOLD", "MODE_MOVE", "MODE_TURN", "REJECT_"))]
    assert copies == []
    assert set(cc.MODE_NAMES) == {getattr(BarrelCommand, f"MODE_{n}") for n in ("STOP", "HOLD", "MOVE", "TURN_IN_PLACE")}
    from rsb_common import time_law
    assert {code: name for code, name in time_law.NAMES.items()} == {
        getattr(BarrelCommand, f"TIME_LAW_{n.upper()}"): n for n in time_law.NAMES.values()}
    assert BarrelCommand().time_law == time_law.CUBIC           # a zeroed command is the thesis's law


FIELD_CHANGES = [
    ("barrel_id", 4), ("seq", 43), ("mode", BarrelCommand.MODE_HOLD), ("duration", 5.000001),
    ("use_waypoint_yaw", False), ("relative", True), ("measured_pose.x", 1.5000001), ("measured_pose.y", 0.0),
    ("measured_pose.yaw", 0.31), ("waypoint.x", 2.0), ("waypoint.y", 9.0), ("waypoint.yaw", -1.1),
    ("header.stamp.sec", 13), ("header.stamp.nanosec", 1), ("header.frame_id", "odom"), ("time_law", 1),
    ("measured_stamp.sec", 12), ("measured_stamp.nanosec", 7),
]


@pytest.mark.parametrize("path,value", FIELD_CHANGES, ids=[p for p, _ in FIELD_CHANGES])
def test_command_crc_covers_every_field(path, value):
    cmd = _command()
    assert integrity.command_intact(cmd)
    tampered = copy.deepcopy(cmd)
    obj, attr = tampered, path
    *parents, attr = path.split(".")
    for p in parents:
        obj = getattr(obj, p)
    setattr(obj, attr, value)
    assert not integrity.command_intact(tampered)


def test_heartbeat_crc_covers_counter_and_enable():
    hb = integrity.seal_heartbeat(Heartbeat(counter=5, run_enable=True))
    assert integrity.heartbeat_intact(hb)
    for change in ({"counter": 6}, {"run_enable": False}):
        other = copy.deepcopy(hb)
        for k, v in change.items():
            setattr(other, k, v)
        assert not integrity.heartbeat_intact(other)


# -- the HMAC covers every field, found from the message definitions (a field added later is covered or this fails)
def _leaves(msg, prefix=""):
    """(dotted path, ROS type) of every scalar field of a message, nested messages walked."""
    for name, kind in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            yield from _leaves(value, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", kind


def _changed(value, kind):
    if kind == "boolean":
        return not value
    if kind == "string":
        return value + "x"
    if kind in ("double", "float"):
        return value + 0.5
    if kind.startswith("uint8["):
        return [int(value[0]) ^ 1, *map(int, value[1:])]
    limit = {"uint8": 255, "uint16": 65535, "uint32": 2**32 - 1, "int32": 2**31 - 1, "uint64": 2**64 - 1}[kind]
    return value + 1 if value < limit else value - 1


def _set(msg, path, value):
    *parents, attr = path.split(".")
    for p in parents:
        msg = getattr(msg, p)
    setattr(msg, attr, value)


def _get(msg, path):
    for p in path.split("."):
        msg = getattr(msg, p)
    return msg


AUTHENTICATED = [(_command, integrity.command_authentic, integrity.command_intact),
                 (lambda: integrity.seal_heartbeat(Heartbeat(session=5, counter=77, run_enable=True), KEY),
                  integrity.heartbeat_authentic, integrity.heartbeat_intact),
                 (_status, integrity.status_authentic, None)]


@pytest.mark.parametrize("make,authentic,intact", AUTHENTICATED, ids=["BarrelCommand", "Heartbeat", "BarrelStatus"])
def test_mac_covers_every_field_and_crc_every_field_but_the_mac(make, authentic, intact):
    msg = make()
    assert authentic(msg, KEY) and not authentic(msg, bytes(32))
    leaves = list(_leaves(msg))
    assert ("mac", "uint8[16]") in leaves and len(leaves) > 5
    for path, kind in leaves:
        tampered = copy.deepcopy(msg)
        _set(tampered, path, _changed(_get(msg, path), kind))
        assert not authentic(tampered, KEY), path
        if intact is not None and path not in ("mac", "crc32"):
            assert not intact(tampered), path
        if intact is not None and path == "mac":
            assert intact(tampered)                  # the CRC is for link errors: the mac is not in it


def test_key_files(tmp_path):
    path = integrity.new_key_file(tmp_path / "radio.key")
    assert (path.stat().st_mode & 0o777) == 0o600
    key = integrity.load_key(path)
    assert len(key) == integrity.KEY_BYTES and integrity.load_key(path) == key
    assert integrity.load_key(integrity.new_key_file(tmp_path / "other.key")) != key
    with pytest.raises(FileExistsError):
        integrity.new_key_file(path)                 # never overwritten
    path.chmod(0o644)
    with pytest.raises(integrity.RadioKeyError, match="mode 0644 lets others read it; chmod 600"):
        integrity.load_key(path)
    short = tmp_path / "short.key"
    short.write_text("00" * 8)
    short.chmod(0o600)
    with pytest.raises(integrity.RadioKeyError, match="64 bits, at least 128 needed"):
        integrity.load_key(short)
    short.write_text("not hex")
    with pytest.raises(integrity.RadioKeyError, match="not a hex string"):
        integrity.load_key(short)
    with pytest.raises(integrity.RadioKeyError, match="not found"):
        integrity.load_key(tmp_path / "missing.key")
