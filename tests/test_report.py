"""`rsb analyze BAG --report DIR` on a bag written here without a ROS graph (a real plan of two field-test barrels,
their true paths 2 cm off it): the HTML index names every figure with its value and links images that exist, and
Fig. 6-6 draws the road (lane and edge lines, curb, work area, the laser and its field of view) beneath the paths."""
from __future__ import annotations

import json
import math
from html.parser import HTMLParser

import numpy as np
import pytest
import yaml

from rsb_common.road import road_lines
from rsb_common.scenario import load_scenario

from conftest import REPO, rsb

FIELD_TEST = REPO / "scenarios" / "lane_closure_field_test.yaml"
OFFSET_M = 0.02          # the true paths lie this far to the left (+y) of the plan
RATE_HZ = 10.0           # ground truth


def _write(writer, conns, topic, msgtype, t, msg):
    from rclpy.serialization import serialize_message

    from rsbtools.bag import typestore
    if topic not in conns:
        conns[topic] = writer.add_connection(topic, msgtype, typestore=typestore())
    writer.write(conns[topic], int(round(t * 1e9)) + 1, bytes(serialize_message(msg)))


def _truth_at(plan, t) -> list:
    """The planned positions at time t (s, lead clock), OFFSET_M to the left: the barrels' true positions."""
    out = []
    for i in plan["ids"]:
        tr = plan["trajectory"][i]
        tau = t - plan["t0"]
        out.append((float(np.interp(tau, tr[:, 0], tr[:, 1])), float(np.interp(tau, tr[:, 0], tr[:, 2])) + OFFSET_M))
    return out


def write_field_bag(bag, scenario, t0: float = 2.0) -> dict:
    """A bag as `rsb run` records it: /lead/plan, /sim/ground_truth, the MOVE commands with their fixes, and the
    final /lead/state (done). Returns the plan's summary."""
    from geometry_msgs.msg import Pose, PoseArray
    from rosbags.rosbag2 import StoragePlugin, Writer

    from rsb_common import topics
    from rsb_lead.lead_interfaces import PHASE_CODES, plan_message, plan_summary, to_time
    from rsb_lead.planner import plan_scenario
    from rsb_msgs.msg import BarrelCommand, LeadState, PlanarPose

    msg = plan_message(plan_scenario(scenario), t0)
    plan = plan_summary(msg)
    end = t0 + plan["makespan_s"] + 2.0
    conns: dict = {}
    with Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as w:
        _write(w, conns, topics.LEAD_PLAN, "rsb_msgs/msg/Plan", t0, msg)
        for t in np.arange(0.0, end, 1.0 / RATE_HZ):
            gt = PoseArray()
            to_time(t, gt.header.stamp)
            for x, y in _truth_at(plan, t):
                p = Pose()
                p.position.x, p.position.y = x, y
                gt.poses.append(p)
            _write(w, conns, topics.GROUND_TRUTH, "geometry_msgs/msg/PoseArray", t, gt)
        for seq, t in enumerate(np.linspace(t0, t0 + plan["makespan_s"], 5), start=1):
            for i, (x, y) in zip(plan["ids"], _truth_at(plan, t), strict=True):
                cmd = BarrelCommand(barrel_id=i, seq=seq, mode=BarrelCommand.MODE_MOVE, relative=False,
                                    measured_pose=PlanarPose(x=x, y=y, yaw=0.0))
                to_time(t, cmd.header.stamp)
                _write(w, conns, topics.RADIO_PREFIX + topics.barrel_topic(i, "command"),
                       "rsb_msgs/msg/BarrelCommand", t, cmd)
        state = LeadState(phase=PHASE_CODES["done"], has_plan=True)
        to_time(end, state.header.stamp)
        to_time(t0, state.plan_start)
        _write(w, conns, topics.LEAD_STATE, "rsb_msgs/msg/LeadState", end, state)
    return plan


@pytest.fixture(scope="module")
def field_bag(tmp_path_factory):
    """A two-barrel field-test bag whose run.json names its scenario, as `rsb run` leaves it."""
    root = tmp_path_factory.mktemp("report")
    scenario = load_scenario(FIELD_TEST).with_barrel_count(2)
    path = root / "scenario.yaml"
    path.write_text(yaml.safe_dump(scenario.to_dict(), sort_keys=False))
    bag = root / "field-run"
    write_field_bag(bag, scenario)
    logs = root / "field-run.logs"
    logs.mkdir()
    (logs / "run.json").write_text(json.dumps({"scenario": str(path), "bag": str(bag)}))
    return bag


class _Page(HTMLParser):
    """The title, table rows (cell texts) and image sources of an HTML page."""

    def __init__(self):
        super().__init__()
        self.rows, self.images, self.title, self._row, self._cell, self._in = [], [], "", None, None, None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = ""
        elif tag == "img":
            self.images.append(dict(attrs)["src"])
        self._in = tag

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data
        elif self._in == "h1":
            self.title += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._row is not None:
            self._row.append(self._cell)
            self._cell = None
        elif tag == "tr":
            self.rows.append(tuple(self._row))
            self._row = None
        self._in = None


def test_the_report_names_every_figure_and_links_its_images(field_bag, tmp_path):
    from rsbtools.analysis import analyze, barrel_rows, figure_rows

    out = tmp_path / "report"
    proc = rsb("analyze", field_bag, "--report", out, check=True)
    assert f"report: {out / 'index.html'}" in proc.stdout
    page = _Page()
    page.feed((out / "index.html").read_text(encoding="utf-8"))
    assert page.title == "Field test report: field-run"
    f = analyze(field_bag)["figures"]
    rows = figure_rows(f)
    assert [r[0] for r in rows] == ["max deviation from the path", "max final error", "min separation", "collisions",
                                    "work-area violations", "completion time", "lower bound"]
    assert ("figure", "value", "unit", "thesis") in page.rows
    for row in rows:
        assert row in page.rows, (row, page.rows)
    assert ("max deviation from the path", format(f["max_deviation_m"] * 100, ".1f"), "cm", "23") in page.rows
    assert ("max final error", "2.0", "cm", "11") in page.rows            # the true paths end 2 cm off the target
    assert 0 < f["max_deviation_m"] <= OFFSET_M + 1e-6
    assert f["phase"] == "done" and f["collisions"] == 0 and f["work_area_violations"] == 0
    assert barrel_rows(f) == [("1", format(f["deviation_m"][1] * 100, ".1f"), "2.0"),
                              ("2", format(f["deviation_m"][2] * 100, ".1f"), "2.0")]
    for row in barrel_rows(f):
        assert row in page.rows
    assert page.images == ["field_test_paths.png"]
    for src in page.images:
        assert (out / src).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "analysis.json").read_text())
    assert doc["max_final_error_m"] == pytest.approx(OFFSET_M, abs=1e-6) and doc["phase"] == "done"


def test_figure_6_6_draws_the_road_beneath_the_paths(field_bag):
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    from rsbtools.analysis import MARGIN_M, analyze, field_test_axes

    res = analyze(field_bag)
    scenario = res["scenario"]
    fig, ax = field_test_axes(res)
    try:
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        for name in ("lane line", "road edge line", "curb", "work area", "laser field of view", "laser",
                     "desired path", "actual path (ground truth)", "barrel 1", "barrel 2"):
            assert name in legend, legend
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert set(lines["curb"].get_ydata()) == {-5.0} and lines["curb"].get_linestyle() == "-"
        assert set(lines["lane line"].get_ydata()) == {0.0} and lines["lane line"].get_linestyle() == "--"
        assert set(lines["road edge line"].get_ydata()) == {-3.0}
        assert tuple(lines["laser"].get_xydata()[0]) == pytest.approx(scenario.laser.pose[:2])
        patches = {p.get_label(): p for p in ax.patches if isinstance(p, Polygon)}
        fan = patches["laser field of view"].get_xy()
        assert np.hypot(*(fan - scenario.laser.pose[:2]).T).max() == pytest.approx(scenario.laser.max_range)
        assert patches["laser field of view"].zorder < patches["work area"].zorder < lines["barrel 1"].zorder
        area = np.asarray(scenario.world.work_area)
        assert ax.get_xlim() == pytest.approx((area[:, 0].min() - MARGIN_M, area[:, 0].max() + MARGIN_M))
        assert ax.get_ylim() == pytest.approx((area[:, 1].min() - MARGIN_M, area[:, 1].max() + MARGIN_M))
        assert ax.get_xlabel() == "x along the road (m)" and ax.get_ylabel() == "y across the road (m)"
    finally:
        plt.close(fig)


def test_road_lines_of_the_default_scenario():
    """Right-side closure, edge line y = -2.1, 3.6-m lanes, two lanes: lines at -2.1, 1.5, 5.1; the curb at -5.5."""
    lines = road_lines(load_scenario(REPO / "scenarios" / "default.yaml"))
    painted = [(ln.kind, ln.points[0][1]) for ln in lines if ln.kind != "curb"]
    assert [k for k, _ in painted] == ["edge", "lane", "edge"]
    assert [y for _, y in painted] == pytest.approx([-2.1, 1.5, 5.1])
    for ln in lines:
        ys = {p[1] for p in ln.points}
        assert len(ys) == 1                                 # along the road
        assert math.isclose(min(p[0] for p in ln.points), -2.0) and math.isclose(max(p[0] for p in ln.points), 30.0)
    curbs = [ln for ln in lines if ln.kind == "curb"]
    assert len(curbs) == 1 and {p[1] for p in curbs[0].points} == {-5.5}
