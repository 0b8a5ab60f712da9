"""Integrity and authentication of radio messages (thesis 2.3.1: "all communication ... verified").

Two checks over one canonical little-endian packing of the message's fields:
- `crc32`: CRC-32 (IEEE 802.3, zlib.crc32) over every field but crc32 and mac. Catches link errors;
  anyone can compute it, so it proves nothing about the sender.
- `mac`: HMAC-SHA256 (the standard library's `hmac`) under the work zone's secret key over a
  per-type label and every field but mac, truncated to MAC_BYTES (128 bits). Only a holder of
  the key can make one.
Works on any object with the message's attribute names (rsb_msgs messages or test doubles), so it
needs no ROS import. Floats are packed as IEEE doubles, so NaN payloads still hash
deterministically; range checks are the receiver's job. docs/security.md has the protocol.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import stat
import struct
import zlib
from pathlib import Path

MAC_BYTES = 16                 # 128 bits of the 256-bit HMAC-SHA256 (the size of rsb_msgs' uint8[16] mac)
KEY_BYTES = 32                 # a fresh key: 256 bits
MIN_KEY_BYTES = 16             # a shorter key file is refused
_LABELS = {"command": b"rsb/BarrelCommand/2", "heartbeat": b"rsb/Heartbeat/1", "status": b"rsb/BarrelStatus/1"}
_POSE = struct.Struct("<ddd")


class RadioKeyError(ValueError):
    """A radio key file that cannot be used; the message names the file and what is wrong."""


def _header(h) -> bytes:
    frame = h.frame_id.encode("utf-8")
    return struct.pack("<iIH", h.stamp.sec, h.stamp.nanosec, len(frame)) + frame


def _stamp(t) -> bytes:
    return struct.pack("<iI", 0, 0) if t is None else struct.pack("<iI", t.sec, t.nanosec)


def _pose(p) -> bytes:
    return _POSE.pack(p.x, p.y, p.yaw)


def _text(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def _command_body(cmd) -> bytes:
    return (_header(cmd.header)
            + struct.pack("<HQQI", cmd.barrel_id, getattr(cmd, "session", 0), getattr(cmd, "barrel_boot", 0), cmd.seq)
            + _pose(cmd.measured_pose) + _stamp(getattr(cmd, "measured_stamp", None)) + _pose(cmd.waypoint)
            + struct.pack("<?dB?B?", bool(cmd.use_waypoint_yaw), cmd.duration, cmd.mode,
                          bool(getattr(cmd, "relative", False)), cmd.time_law, bool(getattr(cmd, "reset_pose", False))))


def _heartbeat_body(hb) -> bytes:
    return _header(hb.header) + struct.pack("<QI?", getattr(hb, "session", 0), hb.counter, bool(hb.run_enable))


def _status_body(st) -> bytes:
    return (_header(st.header)
            + struct.pack("<HIIB", st.barrel_id, st.last_accepted_seq, st.last_rejected_seq, st.last_reject_reason)
            + _text(st.last_reject_detail) + struct.pack("<B", st.state) + _pose(st.odom_pose)
            + struct.pack("<IQQIII", st.fault_flags, st.boot_id, st.session, st.commands_rejected,
                          st.heartbeats_rejected, st.auth_rejected))


# -- CRC (link errors) -----------------------------------------------------------------------------
def command_crc(cmd) -> int:
    """CRC-32 of a BarrelCommand's fields (all but crc32 and mac)."""
    return zlib.crc32(_command_body(cmd)) & 0xFFFFFFFF


def heartbeat_crc(hb) -> int:
    """CRC-32 of a Heartbeat's fields (all but crc32 and mac)."""
    return zlib.crc32(_heartbeat_body(hb)) & 0xFFFFFFFF


def command_intact(cmd) -> bool:
    return cmd.crc32 == command_crc(cmd)


def heartbeat_intact(hb) -> bool:
    return hb.crc32 == heartbeat_crc(hb)


# -- HMAC (authentication) -------------------------------------------------------------------------
def _mac(key: bytes, kind: str, body: bytes) -> bytes:
    return hmac.new(key, _LABELS[kind] + body, hashlib.sha256).digest()[:MAC_BYTES]


def command_mac(cmd, key: bytes) -> bytes:
    return _mac(key, "command", _command_body(cmd) + struct.pack("<I", cmd.crc32))


def heartbeat_mac(hb, key: bytes) -> bytes:
    return _mac(key, "heartbeat", _heartbeat_body(hb) + struct.pack("<I", hb.crc32))


def status_mac(st, key: bytes) -> bytes:
    return _mac(key, "status", _status_body(st))


def _equal(received, expected: bytes) -> bool:
    try:
        got = bytes(received)     # a numpy uint8 array, a list of ints or bytes
    except (TypeError, ValueError):
        return False
    return hmac.compare_digest(got, expected)


def command_authentic(cmd, key: bytes) -> bool:
    return _equal(cmd.mac, command_mac(cmd, key))


def heartbeat_authentic(hb, key: bytes) -> bool:
    return _equal(hb.mac, heartbeat_mac(hb, key))


def status_authentic(st, key: bytes) -> bool:
    return _equal(st.mac, status_mac(st, key))


def seal_command(cmd, key: bytes | None = None):
    """Set crc32 and, with a key, mac (the caller has set every other field)."""
    cmd.crc32 = command_crc(cmd)
    if key is not None:
        cmd.mac = list(command_mac(cmd, key))     # a list of ints: what rosidl's uint8[16] takes
    return cmd


def seal_heartbeat(hb, key: bytes | None = None):
    hb.crc32 = heartbeat_crc(hb)
    if key is not None:
        hb.mac = list(heartbeat_mac(hb, key))
    return hb


def seal_status(st, key: bytes | None):
    if key is not None:
        st.mac = list(status_mac(st, key))
    return st


# -- the work zone's key file ----------------------------------------------------------------------
def new_key_file(path) -> Path:
    """Write a fresh random key (KEY_BYTES, hex) to a new file readable by its owner only (mode 0600)."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(os.urandom(KEY_BYTES).hex() + "\n")
    return path


def load_key(path) -> bytes:
    """The key in a key file (hex, at least MIN_KEY_BYTES); refuses a file that others may read or write."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        raise RadioKeyError(f"radio key file {path}: not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RadioKeyError(f"radio key file {path}: cannot be read ({exc})") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise RadioKeyError(f"radio key file {path}: mode {stat.S_IMODE(mode):04o} lets others read it; chmod 600 {path}")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise RadioKeyError(f"radio key file {path}: not a hex string") from None
    if len(key) < MIN_KEY_BYTES:
        raise RadioKeyError(f"radio key file {path}: {len(key) * 8} bits, at least {MIN_KEY_BYTES * 8} needed")
    return key
