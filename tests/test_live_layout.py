"""The shipped Foxglove layout (config/foxglove/rsb.json) is the one rsbtools.layout builds, and every topic it shows
is a topic of the run."""
from __future__ import annotations

import json

from rsb_common import topics
from rsbtools.layout import DEFAULT_BARRELS, LAYOUT_FILE, layout_json


def _panels(node):
    if node.get("type") == "panel":
        yield node
    for item in node.get("items", []):
        yield from _panels(item["content"])


def test_the_shipped_layout_is_current_and_shows_run_topics():
    assert LAYOUT_FILE.read_text() == layout_json(), "run: python -m rsbtools.layout (from scripts/)"
    doc = json.loads(LAYOUT_FILE.read_text())
    panels = {p["panelType"]: p for p in _panels(doc["content"])}
    assert set(panels) == {"ThreeDee", "RawMessages", "Plot"}
    names = {t.name for t in topics.topic_table(range(1, DEFAULT_BARRELS + 1))}
    shown = set(panels["ThreeDee"]["config"]["topics"])
    assert shown <= names and {topics.SCAN, topics.LEAD_SCENE, topics.GROUND_TRUTH, topics.LEAD_FIXES,
                               topics.LEAD_MARKERS} <= shown
    assert panels["ThreeDee"]["config"]["followTf"] == topics.MAP_FRAME
    assert panels["RawMessages"]["config"]["topicPath"] == topics.LEAD_STATE
    series = [s["value"] for s in panels["Plot"]["config"]["paths"]]
    assert series == [f"/lead/state.barrels[:]{{barrel_id=={i}}}.deviation" for i in range(1, DEFAULT_BARRELS + 1)]
