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


def _enough(got):
    return len(got[topics.SCAN]) >= 40 and len(got[topics.GROUND_TRUTH]) >= 20 and got[topics.LEAD_STATE]


@pytest.fixture(scope="module")
def watched(tmp_path_factory):
    """A 2-barrel idle run with --live, watched by a client on WANTED until it has 40 scans."""
    bag = tmp_path_factory.mktemp("live") / "bag"
    proc = start_run(bag, "--barrels", 2, "--duration", 12, "--live", "--port", 0)
    url = _live_url(bag.parent / "bag.logs", proc)
    info, channels, got = asyncio.run(collect(url, WANTED, _enough))
    out, err = proc.communicate(timeout=300)
    return {"bag": bag, "url": url, "rc": proc.returncode, "out": out, "err": err, "channels": channels, "got": got}


def test_a_foxglove_client_decodes_the_run_to_the_bags_values(watched):
    """The server advertises our topics with their ros2msg schemas and CDR; what a subscriber receives on /scan,
    /sim/ground_truth and /lead/state decodes with rosbags to the messages the bag recorded, byte for byte."""
    bag, url, channels, got = watched["bag"], watched["url"], watched["channels"], watched["got"]
    assert watched["rc"] == 0, watched["err"][-3000:]
    assert url.startswith("ws://127.0.0.1:") and f"live view: {url}" in watched["out"] + watched["err"]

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


def test_a_bag_plays_into_the_live_view(watched):
    """`rsb play BAG --live`: a client of the bridge receives the bag's own messages as it plays."""
    import subprocess
    import sys
    import threading

    from conftest import REPO, RSB
    proc = subprocess.Popen([sys.executable, str(RSB), "play", str(watched["bag"]), "--live", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO)
    lines, found = [], threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line)
            if "[rsb play] live view: ws://" in line:
                found.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert found.wait(120), "".join(lines)[-3000:]
        url = next(x for x in lines if "[rsb play] live view: ws://" in x).split("live view: ")[1].strip()
        _, _, got = asyncio.run(collect(url, WANTED, _enough))
        assert proc.wait(timeout=120) == 0, "".join(lines)[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
    recorded = _bag_raw(watched["bag"])
    for name in WANTED:
        assert got[name] and all(payload in recorded[name] for _, payload in got[name]), name


def test_a_viewer_that_never_reads_leaves_the_graphs_rates_within_1_percent(tmp_path):
    """A client subscribes to every topic and never reads (a 4 kB receive buffer): the bridge reads all 47 topics for
    it, the server's outbox for it fills and drops (counted in the live view's /diagnostics), while every barrel answers
    every control period (no lock-step timeout) and every periodic topic holds its nominal rate within 1 % of sim time."""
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

    rtf, live, timeouts = [], [], []
    for _, _, msg in bag_messages(bag, topics.DIAGNOSTICS):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name == "sim" and values.get("real_time_factor_achieved", "-") != "-":
                rtf.append(float(values["real_time_factor_achieved"]))
                timeouts.append(int(values["lockstep_timeouts"]))
            if st.hardware_id == "live_view":
                live.append(values)
    assert live and int(live[-1]["client_backlog_full"]) >= 1, live[-1:]       # the viewer really fell behind
    assert int(live[-1]["topics_watched"]) == len(topics.topic_table(range(1, 6))), live[-1]   # it watched them all
    # every barrel answered every control period (the real-time factor itself is the machine's: 5 barrel processes
    # on 2 cores run at about 0.5-0.6 of real time with or without a viewer, docs/results.md#barrels-in-the-graph)
    assert rtf and timeouts and timeouts[-1] == 0, (rtf[-5:], timeouts[-5:])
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
          f"the bridge forwarded {live[-1]['forwarded']} messages of {live[-1]['topics_watched']} topics, viewer "
          f"outbox-full episodes {live[-1]['client_backlog_full']}")
