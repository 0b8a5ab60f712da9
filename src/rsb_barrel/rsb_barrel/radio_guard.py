"""The barrel's authenticated radio (thesis 2.3.1: commands verified), ROS-free: HMAC, lead session, boot id, order.

A message moves nothing and changes nothing the barrel will accept next unless it passes, in order:
the CRC (link errors), the HMAC under the work zone's key (forgeries), and freshness (replays):
- a command must name this barrel's boot id (drawn at random at its start), so nothing recorded
  before a reboot of the barrel is accepted after it;
- its session (the lead's start time) must not be older than the session this barrel follows; an
  authentic newer one is a restarted lead: the barrel follows it and its sequence numbers start over;
- within the session, command seq numbers (LocalController) and heartbeat counters only increase.
Without a key the barrel accepts nothing and never arms. Every rejection is counted by reason.
A forgery or replay is answered only by the periodic status (`answer_now`): a flood of them must not make the
barrel flood the radio with statuses of its own.
"""
from __future__ import annotations

import os

from rsb_common.integrity import command_authentic, command_intact, heartbeat_authentic, heartbeat_intact
from rsb_msgs.msg import BarrelStatus

from .command_check import Verdict
from .local_controller import LocalController

AUTH_REASONS = frozenset({BarrelStatus.REJECT_AUTHENTICATION, BarrelStatus.REJECT_REPLAY,
                          BarrelStatus.REJECT_STALE_SEQ})    # a forgery or a replay, not a link error or a bad field


DUPLICATE_ANSWER_INTERVAL = 0.1   # s: a repeat of the accepted command is answered at once at most this often


def new_boot_id() -> int:
    """A random, non-zero 64-bit boot id."""
    return int.from_bytes(os.urandom(8), "little") | 1


def _reject(reason: int, detail: str) -> Verdict:
    return Verdict(False, reason, detail)


class RadioGuard:
    def __init__(self, key: bytes | None, boot_id: int | None = None):
        self.key = key
        self.boot_id = new_boot_id() if boot_id is None else boot_id
        self.session = 0            # the lead session followed (0: none yet)
        self.hb_counter = 0         # newest heartbeat counter accepted in the session
        self.commands_rejected = 0
        self.heartbeats_rejected = 0
        self.auth_rejected = 0
        self.last_mac = b""         # of the command accepted last: a repeat of it is acknowledged, not counted
        self._duplicate_answered = -float("inf")

    def _count(self, v: Verdict, heartbeat: bool) -> Verdict:
        if not v.accepted:
            self.auth_rejected += v.reason in AUTH_REASONS
            if heartbeat:
                self.heartbeats_rejected += 1
            else:
                self.commands_rejected += 1
        return v

    def _common(self, msg, intact, authentic, what: str) -> Verdict | None:
        if self.key is None:
            return _reject(BarrelStatus.REJECT_NO_KEY, "no radio key: this barrel accepts nothing and stays unarmed")
        if not intact(msg):
            return _reject(BarrelStatus.REJECT_INTEGRITY, f"{what}: crc32 mismatch")
        if not authentic(msg, self.key):
            return _reject(BarrelStatus.REJECT_AUTHENTICATION, f"{what}: mac does not verify (forged, or another "
                                                               "work zone's key)")
        if msg.session < self.session:
            return _reject(BarrelStatus.REJECT_REPLAY, f"{what}: session {msg.session} is older than the session "
                                                       f"followed, {self.session}")
        return None

    def _follow(self, session: int, ctl: LocalController) -> None:
        if session > self.session:
            self.session, self.hb_counter = session, 0
            ctl.new_session()
            ctl.log.append(("info", f"following lead session {session}"))

    def deliver_heartbeat(self, ctl: LocalController, now: float, hb) -> Verdict:
        """Check one Heartbeat and feed the watchdog with the result (a rejected one never arms or feeds it)."""
        v = self._common(hb, heartbeat_intact, heartbeat_authentic, f"heartbeat {hb.counter}")
        if v is None and hb.session == self.session and hb.counter <= self.hb_counter:
            v = _reject(BarrelStatus.REJECT_REPLAY, f"heartbeat {hb.counter}: counter not newer than "
                                                    f"{self.hb_counter} in session {self.session}")
        if v is None:
            self._follow(hb.session, ctl)
            self.hb_counter = hb.counter
            v = Verdict(True)
        ctl.on_heartbeat(now, hb.counter, hb.run_enable, v.accepted)
        return self._count(v, heartbeat=True)

    def deliver_command(self, ctl: LocalController, now: float, cmd) -> Verdict:
        """Check one BarrelCommand's radio layer, then hand it to the controller (its own checks and seq order)."""
        v = self._common(cmd, command_intact, command_authentic, f"command seq {cmd.seq}")
        if v is None and cmd.barrel_boot != self.boot_id:
            v = _reject(BarrelStatus.REJECT_REPLAY, f"command seq {cmd.seq}: addressed to boot {cmd.barrel_boot}, "
                                                    f"this barrel booted as {self.boot_id}")
        if v is not None:
            ctl.reject(cmd.seq, v)
            return self._count(v, heartbeat=False)
        if cmd.session == self.session and cmd.seq == ctl.last_accepted_seq and bytes(cmd.mac) == self.last_mac:
            # the lead's copy or resend of what we took (its acknowledgement was lost or is under way): answered by
            # the status that follows, neither counted nor reported as a rejection
            return Verdict(False, BarrelStatus.REJECT_DUPLICATE_SEQ, f"seq {cmd.seq}: a repeat of the accepted command")
        if cmd.session == self.session:
            return self._accepted(cmd, self._count(ctl.on_command(now, cmd), heartbeat=False))
        # A newer session (a restarted lead) is followed only if its command is accepted: a rejected command,
        # even an authentic one, changes nothing the barrel accepts next.
        kept, ctl.last_accepted_seq = ctl.last_accepted_seq, 0      # judged as the new session's numbering
        v = ctl.on_command(now, cmd)
        if v.accepted:
            self._follow(cmd.session, ctl)
            ctl.last_accepted_seq = cmd.seq
        else:
            ctl.last_accepted_seq = kept
        return self._accepted(cmd, self._count(v, heartbeat=False))

    def _accepted(self, cmd, v: Verdict) -> Verdict:
        if v.accepted:
            self.last_mac = bytes(cmd.mac)
        return v

    def answer_now(self, now: float, v: Verdict) -> bool:
        """Whether the verdict on a command is answered by a status at once: an accepted command, and the lead's own
        malformed or unsafe one (it must learn why now), are; a forgery, a replay or a missing key is only counted
        in the periodic status; a repeat of the accepted command (the lead's resend, or an overheard copy replayed)
        is acknowledged at most once per DUPLICATE_ANSWER_INTERVAL."""
        if v.accepted:
            return True
        if v.reason in AUTH_REASONS or v.reason == BarrelStatus.REJECT_NO_KEY:
            return False
        if v.reason == BarrelStatus.REJECT_DUPLICATE_SEQ:
            if now - self._duplicate_answered < DUPLICATE_ANSWER_INTERVAL:
                return False
            self._duplicate_answered = now
        return True
