"""The pieces of the lossy-radio work without a network: the bed's link emulator (on datagram socket pairs), the
heartbeat budget behind lead.yaml's rate, the lead's link-loss bookkeeping, and a barrel acknowledging a repeat."""
from __future__ import annotations

import copy
import random
import socket

import numpy as np
import pytest
import yaml
from test_fuzz import BOOT, KEY, SESSION, _armed

from rsb_common.integrity import seal_command
from rsb_lead.command_link import Link as CommandLink
from rsb_msgs.msg import BarrelCommand, BarrelStatus
from rsbtools.heartbeat_budget import false_trips_per_hour
from rsbtools.radio_link import Link, Radio

from conftest import REPO

ISSUE_LINK = {"loss": 0.30, "delay": 0.200, "jitter": 0.100}


def test_a_link_refuses_impossible_settings():
    for bad in ({"loss": 1.5}, {"loss": -0.1}, {"delay": 0.1, "jitter": 0.2}):
        with pytest.raises(ValueError, match="need 0 <= loss <= 1"):
            Link().set(**bad)


def test_a_link_draws_netems_model():
    link, rng = Link(), random.Random(7)
    link.set(**ISSUE_LINK)
    lags = [link.latency(rng) for _ in range(20000)]
    kept = np.array([x for x in lags if x is not None])
    assert 1 - len(kept) / len(lags) == pytest.approx(0.30, abs=0.015)
    assert kept.min() >= 0.1 - 1e-9 and kept.max() <= 0.3 + 1e-9
    assert kept.mean() == pytest.approx(0.2, abs=0.005)
    link.set(loss=1.0)
    assert all(link.latency(rng) is None for _ in range(100))        # a cut link


def _packet(src: str, dst: str, payload: bytes = b"x") -> bytes:
    header = bytes([0x45, 0, 0, 20 + len(payload)]) + bytes(8) + bytes(map(int, src.split("."))) \
        + bytes(map(int, dst.split(".")))
    return header + payload


def test_the_radio_routes_only_between_the_lead_and_each_barrel():
    addr = {"lead": "10.0.0.1", "b1": "10.0.0.2", "b2": "10.0.0.3"}
    pairs = {h: socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM) for h in addr}
    for outer, _ in pairs.values():
        outer.setblocking(False)
    radio = Radio({h: {"fd": pairs[h][0].fileno(), "addr": a} for h, a in addr.items()}, "lead", seed=1)
    pairs["lead"][1].send(_packet(addr["lead"], addr["b1"], b"to b1"))
    pairs["b2"][1].send(_packet(addr["b2"], addr["lead"], b"to lead"))
    pairs["b1"][1].send(_packet(addr["b1"], addr["b2"], b"sideways"))       # barrel to barrel: not a radio link
    for h in addr:
        radio.receive(h, 0.0)
    radio.deliver(0.0)
    assert pairs["b1"][1].recv(100).endswith(b"to b1")
    assert pairs["lead"][1].recv(100).endswith(b"to lead")
    assert radio.unroutable == 1
    radio.links["b1"].set(delay=0.5)
    pairs["lead"][1].send(_packet(addr["lead"], addr["b1"], b"later"))
    radio.receive("lead", 1.0)
    radio.deliver(1.4)
    pairs["b1"][1].setblocking(False)
    with pytest.raises(BlockingIOError):
        pairs["b1"][1].recv(100)                                            # not before its delay
    radio.deliver(1.5)
    assert pairs["b1"][1].recv(100).endswith(b"later")
    for a, b in pairs.values():
        a.close()
        b.close()


def test_the_heartbeat_rate_in_lead_yaml_meets_the_false_trip_budget():
    """At the issue's link the 10 Hz heartbeat trips a barrel every 20 s; lead.yaml's rate keeps false trips under
    0.1 per barrel-hour at the barrels' 0.5 s timeout (docs/reliability.md)."""
    lead = yaml.safe_load((REPO / "src" / "rsb_lead" / "config" / "lead.yaml").read_text())["lead_node"]["ros__parameters"]
    barrel = yaml.safe_load((REPO / "src" / "rsb_barrel" / "config" / "barrel.yaml").read_text())["/**"]["ros__parameters"]
    timeout = barrel["heartbeat_timeout"]
    assert false_trips_per_hour(10.0, timeout, **ISSUE_LINK, hours=5) > 100
    assert false_trips_per_hour(lead["heartbeat_rate"], timeout, **ISSUE_LINK, hours=200) < 0.1


def test_the_status_rate_and_link_timeout_meet_the_false_alarm_budget():
    """The lead reads statuses best effort; at the issue's link the old 2 Hz with a 3-s timeout would report a lost
    link 8 times a barrel-hour; barrel.yaml's status_rate with lead.yaml's link_timeout stays under 0.002 (a
    100-barrel team: under one false alarm in 5 h), while a cut link is still found within two periods."""
    lead = yaml.safe_load((REPO / "src" / "rsb_lead" / "config" / "lead.yaml").read_text())["lead_node"]["ros__parameters"]
    barrel = yaml.safe_load((REPO / "src" / "rsb_barrel" / "config" / "barrel.yaml").read_text())["/**"]["ros__parameters"]
    assert false_trips_per_hour(2.0, 3.0, **ISSUE_LINK, hours=200) > 5
    assert false_trips_per_hour(barrel["status_rate"], lead["link_timeout"], **ISSUE_LINK, hours=2000) < 0.002
    assert lead["link_timeout"] < 2 * lead["command_period"]


def test_a_silent_link_is_lost_once_and_comes_back():
    link = CommandLink(3)
    assert not link.newly_lost(100.0, 3.0)               # never heard: not judged
    link.heard_from(10.0)
    assert not link.newly_lost(13.0, 3.0)
    assert link.newly_lost(13.1, 3.0) and link.lost
    assert not link.newly_lost(20.0, 3.0)               # reported once
    assert link.heard_from(21.0) and not link.lost


def test_only_a_refusal_of_a_pending_command_of_ours_counts():
    """A stranger's rejected seq (a forged 4e9, an old replay) or an authentication failure of our own seq (a forger
    racing the lead) is not the barrel refusing our command; a semantic refusal of our pending seq is, once."""
    link = CommandLink(1)
    link.issue(0.0), link.issue(5.0)
    assert not link.acknowledge(1, 4_000_000_001, "mac does not verify")     # not a seq we sent
    assert not link.acknowledge(1, 1, "stale")                                # one it accepted
    assert not link.acknowledge(1, 2, "mac does not verify", refusal=False)   # ours, but a stranger's copy
    assert link.acknowledge(1, 2, "run-enable is off") and link.rejected == {2: "run-enable is off"}
    assert not link.acknowledge(1, 2, "run-enable is off")                    # reported once
    assert not link.acknowledge(2, 2, "") and link.acknowledged


def test_a_repeat_of_the_accepted_command_is_acknowledged_not_counted():
    guard, ctl = _armed()
    c = BarrelCommand(barrel_id=1, session=SESSION, barrel_boot=BOOT, seq=1, mode=BarrelCommand.MODE_HOLD)
    c.header.frame_id = "map"
    seal_command(c, KEY)
    assert guard.deliver_command(ctl, 0.1, c).accepted
    repeat = guard.deliver_command(ctl, 0.2, copy.deepcopy(c))
    assert not repeat.accepted and "repeat" in repeat.detail
    assert guard.commands_rejected == 0 and ctl.last_rejected_seq == 0
    other = copy.deepcopy(c)                              # the same seq with other content: a replay or a forgery
    other.mode = BarrelCommand.MODE_STOP
    seal_command(other, KEY)
    v = guard.deliver_command(ctl, 0.3, other)
    assert not v.accepted and v.reason == BarrelStatus.REJECT_DUPLICATE_SEQ and guard.commands_rejected == 1



def test_a_late_segment_runs_on_the_lead_clock_within_the_catch_up_limit():
    """A MOVE the radio delayed by 0.4 s starts 0.4 s into its set points (so the barrel catches up rather than
    carrying the lag into every later segment); 3 s late it is caught up by 1 s at most; a stamp from the future
    or none starts on arrival."""
    from rsb_barrel.local_controller import ControllerConfig, LocalController
    ctl = LocalController(ControllerConfig(barrel_id=1, catch_up_limit=1.0))
    c = BarrelCommand()
    for stamp, now, start in ((9.6, 10.0, 9.6), (7.0, 10.0, 9.0), (10.5, 10.0, 10.0), (0.0, 10.0, 10.0)):
        c.header.stamp.sec, c.header.stamp.nanosec = int(stamp), round((stamp % 1) * 1e9)
        assert ctl._segment_start(now, c) == pytest.approx(start), (stamp, now)
    c.header.stamp.sec, c.header.stamp.nanosec = 9, 600_000_000
    assert LocalController(ControllerConfig(barrel_id=1, catch_up_limit=0.0))._segment_start(10.0, c) == 10.0
    with pytest.raises(ValueError, match="catch_up_limit"):
        ControllerConfig(barrel_id=1, catch_up_limit=-1.0)
