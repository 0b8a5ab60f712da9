"""Property-based fuzzing (hypothesis) of every input handler: radio commands and heartbeats, the simulator's wheel
commands and fault requests, laser scans, the scenario loader and the bag reader. No exception escapes, every
rejection names its reason, and nothing moves on a rejected input."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_barrel.radio_guard import RadioGuard
from rsb_common.integrity import seal_command, seal_heartbeat
from rsb_common.scenario import ScenarioError, load_scenario, load_scenario_dict
from rsb_msgs.msg import BarrelCommand, BarrelStatus, Heartbeat

from conftest import REPO

KEY = os.urandom(32)
BOOT, SESSION = 0x5EED_0000_0000_0001, 1_765_000_000_000_000_000
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

floats = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.sampled_from([0.0, 1.5, -1.0, 1e308])
u8, u16, u32, u64 = (st.integers(0, 2**b - 1) for b in (8, 16, 32, 64))


def _armed():
    guard, ctl = RadioGuard(KEY, BOOT), LocalController(ControllerConfig(barrel_id=1))
    ctl.on_wheels(0.0, 0.0, 0.0)
    guard.deliver_heartbeat(ctl, 0.0, seal_heartbeat(Heartbeat(session=SESSION, counter=1, run_enable=True), KEY))
    ctl.step(0.0)
    assert ctl.watchdog.enabled
    return guard, ctl


@st.composite
def commands(draw):
    c = BarrelCommand(barrel_id=draw(st.sampled_from([1, 1, 2]) | u16), seq=draw(u32), mode=draw(u8),
                      session=draw(st.sampled_from([SESSION, SESSION - 1, SESSION + 1]) | u64),
                      barrel_boot=draw(st.sampled_from([BOOT, BOOT + 2]) | u64), duration=draw(floats),
                      use_waypoint_yaw=draw(st.booleans()), relative=draw(st.booleans()),
                      reset_pose=draw(st.booleans()), time_law=draw(st.sampled_from([0, 1]) | u8))
    c.header.frame_id = draw(st.sampled_from(["map", "", "odom"]))
    for pose in (c.measured_pose, c.waypoint):
        pose.x, pose.y, pose.yaw = draw(floats), draw(floats), draw(floats)
    sealing = draw(st.sampled_from(["key", "crc", "wrong_key", "none"]))
    if sealing == "key":
        seal_command(c, KEY)
    elif sealing == "crc":
        seal_command(c)
    elif sealing == "wrong_key":
        seal_command(c, os.urandom(32))
    return c


@FUZZ
@given(cmd=commands())
def test_any_command_is_accepted_or_rejected_with_a_reason_and_a_rejected_one_moves_nothing(cmd):
    guard, ctl = _armed()
    before = (ctl.last_accepted_seq, ctl.state, guard.session, ctl.pose_known)
    v = guard.deliver_command(ctl, 0.1, cmd)
    if v.accepted:
        assert bytes(cmd.mac) != bytes(16)          # only a command made with the key gets through
        return
    assert v.reason != BarrelStatus.REJECT_NONE and v.detail
    assert (ctl.last_accepted_seq, ctl.state, guard.session, ctl.pose_known) == before
    assert ctl.last_reject_reason == v.reason
    for k in range(4):
        guard.deliver_heartbeat(ctl, 0.1 + 0.05 * k, seal_heartbeat(
            Heartbeat(session=SESSION, counter=2 + k, run_enable=True), KEY))
        assert ctl.step(0.1 + 0.05 * k) == (0, 0)


@st.composite
def heartbeats(draw):
    hb = Heartbeat(session=draw(st.sampled_from([SESSION, SESSION - 1]) | u64), counter=draw(u32),
                   run_enable=draw(st.booleans()))
    sealing = draw(st.sampled_from(["crc", "wrong_key", "none", "key_old_session"]))
    if sealing == "crc":
        seal_heartbeat(hb)
    elif sealing == "wrong_key":
        seal_heartbeat(hb, os.urandom(32))
    elif sealing == "key_old_session":
        hb.session = SESSION - 1
        seal_heartbeat(hb, KEY)
    return hb


@FUZZ
@given(hbs=st.lists(heartbeats(), min_size=1, max_size=6))
def test_no_forged_or_replayed_heartbeat_rearms_a_stopped_barrel(hbs):
    guard, ctl = _armed()
    assert guard.deliver_heartbeat(ctl, 0.05, seal_heartbeat(Heartbeat(session=SESSION, counter=2,
                                                                        run_enable=False), KEY)).accepted
    ctl.step(0.05)
    for k, hb in enumerate(hbs):
        v = guard.deliver_heartbeat(ctl, 0.1 + 0.01 * k, hb)
        assert not v.accepted and v.detail
        ctl.step(0.1 + 0.01 * k)
        assert not ctl.watchdog.enabled


@FUZZ
@given(left=st.integers(-128, 127), right=st.integers(-128, 127))
def test_sim_wheel_commands_are_clipped_to_the_h_bridge(left, right):
    from rsb_sim.dynamics import H_BRIDGE_MAX, BarrelPlant
    plant = BarrelPlant(np.zeros((1, 3)))
    plant.set_command(0, left, right)
    plant.advance(10, 0.001)
    assert np.all(np.isfinite(plant.pose)) and np.all(np.abs(plant.command) <= H_BRIDGE_MAX)


@FUZZ
@given(barrel=st.integers(-5, 70000), kind=st.integers(0, 255), wheel=st.integers(-3, 5), value=floats,
       duration=floats, pose=st.tuples(floats, floats, floats))
def test_any_fault_request_is_applied_or_refused_naming_the_field(barrel, kind, wheel, value, duration, pose):
    from rsb_sim.dynamics import BarrelPlant
    from rsb_sim.faults import FaultError, FaultInjector
    plant = BarrelPlant(np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    inj = FaultInjector(plant, {}, [1, 2])
    try:
        text = inj.inject(0.0, barrel, kind, wheel, value, duration, pose)
    except FaultError as exc:
        assert str(exc)
        return
    assert text and np.all(np.isfinite(plant.pose))


@FUZZ
@given(ranges=st.lists(floats | st.floats(0.0, 40.0), min_size=0, max_size=400),
       inc=st.sampled_from([math.radians(0.5), math.radians(1.0), 0.0, -0.01, math.nan]))
def test_any_scan_gives_finite_detections_or_a_named_error(ranges, inc):
    from rsb_lead.localization.localizer import Localizer
    loc = Localizer((8.0, -5.3, math.pi / 2))
    try:
        res = loc.detect(np.asarray(ranges, np.float64), -math.pi / 2, math.pi / 2, inc, 0.1, 32.0)
    except ValueError as exc:
        assert str(exc)
        return
    for d in res.detections:
        assert math.isfinite(d.x) and math.isfinite(d.y)


DEFAULT = load_scenario(REPO / "scenarios" / "default.yaml")


def _mutations():
    import yaml
    base = yaml.safe_load((REPO / "scenarios" / "default.yaml").read_text())
    paths = [("seed",), ("duration",), ("laser", "pose"), ("laser", "resolution_deg"), ("laser", "max_range"),
             ("robot", "radius"), ("robot", "max_speed"), ("robot", "safety_distance"), ("barrels",),
             ("world", "work_area"), ("goal",), ("goal", "lane_closure", "side"), ("name",)]
    junk = st.none() | st.booleans() | floats | st.integers(-10**6, 10**6) | st.text(max_size=5) | \
        st.lists(floats, max_size=4) | st.dictionaries(st.text(max_size=3), floats, max_size=2)
    return base, st.lists(st.tuples(st.sampled_from(paths), junk), min_size=1, max_size=3)


BASE, MUTATIONS = _mutations()


@FUZZ
@given(changes=MUTATIONS)
def test_any_scenario_loads_or_is_refused_naming_the_field(changes):
    import copy
    data = copy.deepcopy(BASE)
    for path, value in changes:
        obj = data
        for key in path[:-1]:
            obj = obj.setdefault(key, {}) if isinstance(obj, dict) else obj
        if isinstance(obj, dict):
            obj[path[-1]] = value
    try:
        load_scenario_dict(data)
    except ScenarioError as exc:
        assert str(exc)


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    from rosbags.rosbag2 import StoragePlugin, Writer

    from rsbtools.bag import typestore
    path = tmp_path_factory.mktemp("fuzz") / "bag"
    ts = typestore()
    String = ts.types["std_msgs/msg/String"]
    with Writer(path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        for k in range(200):
            w.write(conn, 1_000_000 * (k + 1), ts.serialize_cdr(String(data=f"{k:06d}" + "x" * 100),
                                                                  "std_msgs/msg/String"))
    return path


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0), u8), max_size=4),
       metadata=st.booleans())
def test_any_damaged_bag_reads_or_fails_in_one_line(small_bag, tmp_path_factory, cut, flips, metadata):
    """The bag reader on a bag cut short, with bytes changed, with or without its metadata.yaml."""
    import shutil

    from rsbtools.bag import DamagedBag, open_reader
    bag = tmp_path_factory.mktemp("damaged") / "bag"
    shutil.copytree(small_bag, bag)
    mcap = next(bag.glob("*.mcap"))
    body = bytearray(mcap.read_bytes()[:int(cut * mcap.stat().st_size)])
    for where, value in flips:
        if body:
            body[min(len(body) - 1, int(where * len(body)))] = value
    mcap.write_bytes(bytes(body))
    if not metadata:
        (bag / "metadata.yaml").unlink()
    try:
        with open_reader(Path(bag)) as reader:
            for _ in reader.messages():
                pass
    except DamagedBag as exc:
        assert "\n" not in str(exc) and str(bag) in str(exc)
    except Exception as exc:            # noqa: BLE001 - reading on after a good open: name what was met
        pytest.fail(f"{type(exc).__name__} escaped the bag reader: {exc}")


def test_the_fuzzers_reach_acceptance():
    """A sanity check of the command strategy: an authentic, valid command is accepted (so the property above
    is not vacuous)."""
    guard, ctl = _armed()
    c = BarrelCommand(barrel_id=1, session=SESSION, barrel_boot=BOOT, seq=1, mode=BarrelCommand.MODE_HOLD)
    c.header.frame_id = "map"
    assert guard.deliver_command(ctl, 0.1, seal_command(c, KEY)).accepted
    with pytest.raises(ScenarioError):
        load_scenario_dict({"name": "x"})
    assert DEFAULT.barrel_ids()
