"""A generated 20-barrel lane closure through the real graph: `rsb run --fleet` (sim, lead, the recorder and one
barrel_fleet process holding the 20 barrel controllers) completes with no contact, no barrel out of the work
area, the safety distance kept, every final error within the lead's tolerance, and the 20 Hz control cycle held
(no lock-step timeout: the simulator never waited 2 s for a barrel's answer)."""
from __future__ import annotations

import json

import pytest

from rsb_common import topics
from rsb_common.scenario import load_scenario

from conftest import rsb
from runhelpers import bag_messages

BARRELS = 20
MAX_FINAL_ERROR_M = 0.05     # the lead's final_tolerance

pytestmark = pytest.mark.graph


def test_twenty_barrel_closure_through_the_graph(tmp_path):
    from rsb_experiments.scenes import closure_scene, write_scene
    scenario = tmp_path / "closure20.yaml"
    write_scene(closure_scene(BARRELS), scenario, "20 barrels close the right lane (tests/test_fleet_graph.py)")
    bag = tmp_path / "bag"
    run = rsb("run", scenario, "--bag", bag, "--fleet", "--quiet", timeout=900)
    assert run.returncode == 0, (run.stdout[-2000:], run.stderr[-3000:])
    assert "deployment completed" in run.stdout and "barrel_fleet: SIGINT" in run.stdout
    out = tmp_path / "analysis.json"
    ana = rsb("analyze", bag, "--json", out, check=True)
    f = json.loads(out.read_text())
    print(ana.stdout)
    assert f["phase"] == "done"
    assert f["max_final_error_m"] <= MAX_FINAL_ERROR_M, f
    assert f["collisions"] == 0 and f["work_area_violations"] == 0, f
    assert f["min_separation_m"] >= load_scenario(scenario).robot.safety_distance, f
    timeouts = [int(kv.value) for _, _, d in bag_messages(bag, topics.DIAGNOSTICS) for st in d.status
                if st.name == "sim" for kv in st.values if kv.key == "lockstep_timeouts"]
    assert timeouts and timeouts[-1] == 0, timeouts[-5:]
    counts = {}
    for topic, _, _ in bag_messages(bag, "/barrel_"):
        if topic.endswith("/wheel_cmd"):
            counts[topic] = counts.get(topic, 0) + 1
    assert len(counts) == BARRELS and max(counts.values()) - min(counts.values()) <= 1, counts
