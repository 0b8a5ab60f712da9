"""Integration: `rsb run --live` serves the running graph on a Foxglove WebSocket; a real client decodes what it gets to
the values the bag holds, and a client that never reads does not slow the graph."""
from __future__ import annotations

import asyncio
import json
import time

import numpy as np
import pytest
from foxglove_client import StalledClient, collect
from rosbags.highlevel import AnyReader

from rsb_common import topics
from rsbtools.bag import typestore

from runhelpers import bag_messages, sim_stamps, start_run

pytestmark = pytest.mark.graph

WANTED = (topics.SCAN, topics.GROUND_TRUTH, topics.LEAD_STATE)


def _live_url(log_dir, proc, timeout=120.0) -> str:
    """The live view's URL from run.json, once the supervisor has it (the server listens then)."""
    path = log_dir / "run.json"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and (url := json.loads(path.read_text()).get("live_url")):
            return url
        time.sleep(0.05)            # polling a path: no file event in the standard library
    out, err = proc.communicate(timeout=60)
    raise AssertionError(f"no live_url in {path}:\n{out[-2000:]}\n{err[-3000:]}")


def _bag_raw(bag) -> dict:
    """topic -> {raw CDR: receive stamp} of the wanted topics in the bag."""
    out = {t: {} for t in WANTED}
    with AnyReader([bag], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic in out]
        for conn, stamp, raw in reader.messages(connections=conns):
            out[conn.topic][bytes(raw)] = stamp
    return out


def test_a_foxglove_client_decodes_the_run_to_the_bags_values(tmp_path):
    """The server advertises our topics with their ros2msg schemas and CDR; what a subscriber receives on /scan,
    /sim/ground_truth and /lead/state decodes with rosbags to the messages the bag recorded, byte for byte."""
    bag = tmp_path / "bag"
    proc = start_run(bag, "--barrels", 2, "--duration", 12, "--live", "--port", 0)
    url = _live_url(tmp_path / "bag.logs", proc)
    assert url.startswith("ws://127.0.0.1:")

    def enough(got):
        return len(got[topics.SCAN]) >= 40 and len(got[topics.GROUND_TRUTH]) >= 20 and got[topics.LEAD_STATE]
    info, channels, got = asyncio.run(collect(url, WANTED, enough))
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    assert f"live view: {url}" in out + err

    ts = typestore()
    table = {t.name: t.type for t in topics.topic_table([1, 2])}
    assert set(table) <= set(channels)
    for name, type_name in table.items():
        ch = channels[name]
        assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == ("cdr", type_name, "ros2msg"), ch
        assert ch["schema"] == ts.generate_msgdef(type_name, ros_version=2)[0]
    recorded = _bag_raw(bag)
    for name in WANTED:
        assert got[name], name
        for stamp, payload in got[name]:
            assert payload in recorded[name], (name, stamp)           # the very message the bag holds
    scan = ts.deserialize_cdr(got[topics.SCAN][-1][1], "sensor_msgs/msg/LaserScan")
    same = [m for t, _, m in bag_messages(bag, topics.SCAN) if t == topics.SCAN and m.header.stamp == scan.header.stamp]
    assert len(same) == 1 and np.array_equal(same[0].ranges, scan.ranges, equal_nan=True)
    assert scan.header.frame_id == topics.LASER_FRAME and len(scan.ranges) == 361
    truth = ts.deserialize_cdr(got[topics.GROUND_TRUTH][-1][1], "geometry_msgs/msg/PoseArray")
    assert truth.header.frame_id == "map" and len(truth.poses) == 2
    state = ts.deserialize_cdr(got[topics.LEAD_STATE][-1][1], "rsb_msgs/msg/LeadState")
    assert [b.barrel_id for b in state.barrels] == [1, 2]


def test_a_viewer_that_never_reads_leaves_the_graphs_rates_within_1_percent(tmp_path):
    """A client subscribes to every topic and never reads (a 4 kB receive buffer): the server's outbox for it fills
    and drops (counted in the live view's /diagnostics), while the simulator holds real time within 1 % and every
    periodic topic its nominal rate within 1 % of sim time."""
    duration, steady_from = 25.0, 3.0
    bag = tmp_path / "bag"
    proc = start_run(bag, "--duration", duration, "--live", "--port", 0)
    url = _live_url(tmp_path / "bag.logs", proc)
    viewer = StalledClient(url, [topics.SCAN])
    viewer.start()
    assert viewer.subscribed.wait(60), viewer.error
    out, err = proc.communicate(timeout=300)
    viewer.close()
    assert proc.returncode == 0, err[-3000:]

    rtf, live = [], []
    for _, _, msg in bag_messages(bag, topics.DIAGNOSTICS):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name == "sim" and values.get("real_time_factor_achieved", "-") != "-":
                rtf.append(float(values["real_time_factor_achieved"]))
            if st.hardware_id == "live_view":
                live.append(values)
    assert live and int(live[-1]["client_backlog_full"]) >= 1, live[-1:]       # the viewer really fell behind
    assert int(live[-1]["queue_dropped"]) == 0, live[-1]
    assert rtf and rtf[-1] == pytest.approx(1.0, abs=0.01), rtf[-5:]
    stamps = sim_stamps(bag)
    checked = 0
    for spec in topics.topic_table(range(1, 6)):
        if spec.nominal_hz is None or spec.nominal_hz < 1.0 or spec.name == topics.DIAGNOSTICS:
            continue
        st = sorted(t for t in stamps[(spec.name, "")] if t >= steady_from)
        rate = (len(st) - 1) / (st[-1] - st[0])
        if spec.name.endswith("/status"):            # and once more on every accepted or rejected command
            assert rate >= 0.99 * spec.nominal_hz, (spec.name, rate)
        else:
            assert rate == pytest.approx(spec.nominal_hz, rel=0.01), (spec.name, rate)
        checked += 1
    assert checked >= 30
    print(f"\nstalled viewer: real-time factor {rtf[-1]:.2f}, {checked} periodic topics at their rates within 1 %; "
          f"the bridge received {live[-1]['received']}, sent {live[-1]['sent']}, queue drops "
          f"{live[-1]['queue_dropped']}, viewer outbox-full episodes {live[-1]['client_backlog_full']}")
