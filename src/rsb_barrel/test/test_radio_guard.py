"""The barrel's authenticated radio (radio_guard): forged, replayed and keyless messages move nothing and change
nothing the barrel accepts next; a restarted lead (newer session) and a rebooted barrel (new boot id) are handled."""
from __future__ import annotations

import copy
import os

import pytest

from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_barrel.radio_guard import RadioGuard
from rsb_common.integrity import seal_command, seal_heartbeat
from rsb_msgs.msg import BarrelCommand, BarrelStatus, Heartbeat

KEY = os.urandom(32)
SESSION = 1_765_000_000_000_000_000
BOOT = 0x1234_5678_9ABC_DEF1


def heartbeat(counter, run_enable=True, session=SESSION, key=KEY):
    return seal_heartbeat(Heartbeat(session=session, counter=counter, run_enable=run_enable), key)


def move(seq, session=SESSION, boot=BOOT, key=KEY, relative=False, mode=BarrelCommand.MODE_MOVE):
    c = BarrelCommand(barrel_id=1, session=session, barrel_boot=boot, seq=seq, mode=mode,
                      duration=5.0, relative=relative)
    c.header.frame_id = "map"
    c.waypoint.x, c.waypoint.y = 1.5, 0.0
    return seal_command(c, key)


@pytest.fixture
def barrel():
    """An armed barrel at rest: (guard, controller, clock)."""
    guard, ctl = RadioGuard(KEY, BOOT), LocalController(ControllerConfig(barrel_id=1))
    ctl.on_wheels(0.0, 0.0, 0.0)
    assert guard.deliver_heartbeat(ctl, 0.0, heartbeat(1)).accepted
    ctl.step(0.0)
    assert ctl.watchdog.enabled
    return guard, ctl


def still(guard, ctl, t=0.25):
    """The controller's wheel outputs over a few cycles, with the lead's heartbeats: {(0, 0)} when nothing moves."""
    out = set()
    for k in range(5):
        guard.deliver_heartbeat(ctl, t + k * 0.05, heartbeat(guard.hb_counter + 1))
        ctl.on_wheels(t + k * 0.05, 0.0, 0.0)
        out.add(ctl.step(t + k * 0.05))
    return out


def test_authentic_command_accepted_and_moves(barrel):
    guard, ctl = barrel
    v = guard.deliver_command(ctl, 0.1, move(1))
    assert v.accepted, v.detail
    assert ctl.state == BarrelStatus.STATE_MOVING and guard.session == SESSION
    assert (guard.commands_rejected, guard.auth_rejected) == (0, 0)


@pytest.mark.parametrize("forge", ["crc_only", "wrong_key", "mac_zeroed", "field_changed_after_sealing"])
def test_forged_relative_move_moves_nothing_and_changes_nothing(barrel, forge):
    """The attack of issue 11: a relative MOVE 1.5 m ahead, seq 4 000 000 000, sealed with the public CRC."""
    guard, ctl = barrel
    assert guard.deliver_command(ctl, 0.1, move(1, mode=BarrelCommand.MODE_HOLD)).accepted
    before = (ctl.last_accepted_seq, ctl.state, guard.session)
    forged = move(4_000_000_000, relative=True, key=None if forge == "crc_only" else os.urandom(32))
    if forge == "mac_zeroed":
        forged = move(4_000_000_000, relative=True)
        forged.mac = [0] * 16
    if forge == "field_changed_after_sealing":
        forged = move(4_000_000_000, relative=True)
        forged.waypoint.x = 1.6
        seal_command(forged)                     # a fresh CRC, the old mac
    v = guard.deliver_command(ctl, 0.2, forged)
    assert not v.accepted and v.reason == BarrelStatus.REJECT_AUTHENTICATION, v
    assert "mac does not verify" in v.detail
    assert (ctl.last_accepted_seq, ctl.state, guard.session) == before
    assert still(guard, ctl) == {(0, 0)} and ctl.watchdog.enabled
    assert (guard.commands_rejected, guard.auth_rejected) == (1, 1)
    assert ctl.last_rejected_seq == 4_000_000_000 and ctl.last_reject_reason == BarrelStatus.REJECT_AUTHENTICATION
    assert guard.deliver_command(ctl, 0.5, move(2)).accepted       # the lead's next command still goes through


def test_replays_are_rejected(barrel):
    guard, ctl = barrel
    first = move(1, mode=BarrelCommand.MODE_HOLD)
    assert guard.deliver_command(ctl, 0.1, first).accepted
    assert guard.deliver_command(ctl, 0.2, move(2, mode=BarrelCommand.MODE_HOLD)).accepted
    v = guard.deliver_command(ctl, 0.3, copy.deepcopy(first))              # an old recorded command
    assert v.reason == BarrelStatus.REJECT_STALE_SEQ
    v = guard.deliver_command(ctl, 0.3, move(3, boot=BOOT + 2))               # recorded before the barrel rebooted
    assert v.reason == BarrelStatus.REJECT_REPLAY and "boot" in v.detail
    v = guard.deliver_command(ctl, 0.3, move(3, session=SESSION - 1))         # from an earlier start of the lead
    assert v.reason == BarrelStatus.REJECT_REPLAY and "older" in v.detail
    assert ctl.last_accepted_seq == 2 and guard.auth_rejected == 3 and ctl.state == BarrelStatus.STATE_HOLDING


def test_a_newer_session_is_followed_and_the_older_one_refused(barrel):
    """A restarted lead numbers from 1 again in a newer session; the old lead's messages are then replays."""
    guard, ctl = barrel
    assert guard.deliver_command(ctl, 0.1, move(7, mode=BarrelCommand.MODE_HOLD)).accepted
    new = SESSION + 10**9
    assert guard.deliver_heartbeat(ctl, 0.2, heartbeat(1, session=new)).accepted     # counter restarts, accepted
    assert guard.session == new and ctl.last_accepted_seq == 0
    assert guard.deliver_command(ctl, 0.3, move(1, session=new, mode=BarrelCommand.MODE_HOLD)).accepted
    assert guard.deliver_command(ctl, 0.4, move(8)).reason == BarrelStatus.REJECT_REPLAY
    assert guard.deliver_heartbeat(ctl, 0.4, heartbeat(50)).reason == BarrelStatus.REJECT_REPLAY
    assert ctl.last_accepted_seq == 1


def test_forged_or_replayed_heartbeats_never_rearm_a_stopped_team(barrel):
    """Issue 11: a forged heartbeat pair (run-enable off, then on) re-armed a stopped team. Neither a forged nor a
    replayed pair does now; the lead's own pair does."""
    guard, ctl = barrel
    old_off, old_on = heartbeat(2, run_enable=False), heartbeat(3)
    assert guard.deliver_heartbeat(ctl, 0.1, old_off).accepted and guard.deliver_heartbeat(ctl, 0.2, old_on).accepted
    assert guard.deliver_heartbeat(ctl, 0.3, heartbeat(4, run_enable=False)).accepted        # the lead stops
    ctl.step(0.3)
    assert not ctl.watchdog.enabled
    for t, hb in ((0.35, heartbeat(5, False, key=os.urandom(32))), (0.36, heartbeat(6, key=os.urandom(32))),
                  (0.37, seal_heartbeat(Heartbeat(session=SESSION, counter=7, run_enable=True))),   # crc only
                  (0.38, old_off), (0.39, old_on)):                                               # replayed
        assert not guard.deliver_heartbeat(ctl, t, hb).accepted
        ctl.step(t)
        assert not ctl.watchdog.enabled
    assert guard.heartbeats_rejected == 5 and guard.auth_rejected == 5
    assert guard.deliver_heartbeat(ctl, 0.4, heartbeat(8, False)).accepted
    assert guard.deliver_heartbeat(ctl, 0.5, heartbeat(9)).accepted
    ctl.step(0.5)
    assert ctl.watchdog.enabled


def test_a_forged_heartbeat_does_not_keep_a_barrel_alive(barrel):
    """The watchdog is fed only by authentic heartbeats: with the lead gone, forgeries cannot hold motors on."""
    guard, ctl = barrel
    for k in range(20):
        guard.deliver_heartbeat(ctl, 0.1 * k, heartbeat(100 + k, key=os.urandom(32)))
        ctl.step(0.1 * k)
    assert not ctl.watchdog.enabled and ctl.fault_flags & BarrelStatus.FAULT_HEARTBEAT_LOST


def test_without_a_key_nothing_is_accepted_and_it_never_arms():
    guard, ctl = RadioGuard(None, BOOT), LocalController(ControllerConfig(barrel_id=1))
    ctl.on_wheels(0.0, 0.0, 0.0)
    for k in range(5):
        v = guard.deliver_heartbeat(ctl, 0.1 * k, heartbeat(k + 1))
        assert v.reason == BarrelStatus.REJECT_NO_KEY
        ctl.step(0.1 * k)
    assert not ctl.watchdog.enabled
    v = guard.deliver_command(ctl, 0.6, move(1))
    assert v.reason == BarrelStatus.REJECT_NO_KEY and "no radio key" in v.detail
    assert still(guard, ctl, 0.6) == {(0, 0)} and ctl.last_accepted_seq == 0


def test_a_corrupt_message_is_a_link_error_not_an_attack(barrel):
    guard, ctl = barrel
    c = move(1)
    c.crc32 ^= 1
    v = guard.deliver_command(ctl, 0.1, c)
    assert v.reason == BarrelStatus.REJECT_INTEGRITY
    assert (guard.commands_rejected, guard.auth_rejected) == (1, 0)


def test_boot_ids_differ_between_starts():
    assert len({RadioGuard(KEY).boot_id for _ in range(50)}) == 50 and all(RadioGuard(KEY).boot_id for _ in range(9))


def test_only_the_leads_own_commands_are_answered_at_once(barrel):
    """A forgery, a replay and a stale seq are counted, never answered by a status of their own (a flood of them would
    make every barrel flood the radio); the accepted command and the lead's own bad one are; a repeat of the accepted
    command is acknowledged at most once per DUPLICATE_ANSWER_INTERVAL."""
    from rsb_barrel.radio_guard import DUPLICATE_ANSWER_INTERVAL
    guard, ctl = barrel
    accepted = move(5)
    v = guard.deliver_command(ctl, 0.1, accepted)
    assert v.accepted and guard.answer_now(0.1, v)
    forged = guard.deliver_command(ctl, 0.11, move(6, key=os.urandom(32)))
    stale = guard.deliver_command(ctl, 0.12, move(4))
    other_boot = guard.deliver_command(ctl, 0.13, move(7, boot=BOOT + 2))
    assert [r.reason for r in (forged, stale, other_boot)] == [BarrelStatus.REJECT_AUTHENTICATION,
                                                              BarrelStatus.REJECT_STALE_SEQ, BarrelStatus.REJECT_REPLAY]
    assert not any(guard.answer_now(0.13, r) for r in (forged, stale, other_boot))
    bad = guard.deliver_command(ctl, 0.14, move(8, mode=77))
    assert bad.reason == BarrelStatus.REJECT_OUT_OF_RANGE and guard.answer_now(0.14, bad)
    repeats = [guard.deliver_command(ctl, 0.2 + k * 0.01, accepted) for k in range(30)]    # 0.3 s of repeats
    assert {r.reason for r in repeats} == {BarrelStatus.REJECT_DUPLICATE_SEQ}
    answered = [k for k, r in enumerate(repeats) if guard.answer_now(0.2 + k * 0.01, r)]
    assert answered[0] == 0 and len(answered) == 3
    assert all(b - a >= round(DUPLICATE_ANSWER_INTERVAL / 0.01) for a, b in zip(answered, answered[1:], strict=False))
