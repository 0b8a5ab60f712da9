"""A generated 20-barrel lane closure through the real graph: `rsb run --fleet` (sim, lead, the recorder and one
barrel_fleet process holding the 20 barrel controllers) completes with no contact, no barrel out of the work
area, the safety distance kept, every final fix within the lead's 5-cm tolerance and every true final error within
7 cm (the tolerance plus 2 cm of localization error at up to 13 m from the laser), the 20 Hz control cycle held
(no lock-step timeout: the simulator never waited 2 s for a barrel's answer), and every command received is in
the fleet's command-latency diagnostics."""
from __future__ import annotations

import json
import re

import pytest

from rsb_common import topics
from rsb_common.scenario import load_scenario

from conftest import rsb
from runhelpers import bag_messages

BARRELS = 20
FINAL_TOLERANCE_CM = 5.0     # the lead's final_tolerance, on its own fixes
MAX_TRUE_FINAL_ERROR_M = 0.07

pytestmark = pytest.mark.graph


def test_twenty_barrel_closure_through_the_graph(tmp_path):
    from rsb_experiments.scenes import closure_scene, write_scene
    scenario = tmp_path / "closure20.yaml"
    write_scene(closure_scene(BARRELS), scenario, "20 barrels close the right lane (tests/test_fleet_graph.py)")
    bag = tmp_path / "bag"
    run = rsb("run", scenario, "--bag", bag, "--fleet", "--quiet", timeout=900)
    assert run.returncode == 0, (run.stdout[-2000:], run.stderr[-3000:])
    assert "deployment completed" in run.stdout and "barrel_fleet: SIGINT" in run.stdout
    fixes = re.search(r"final fixes within tolerance \(([^)]*)\)", run.stdout)
    errors = {int(i): float(e) for i, e in re.findall(r"(\d+): ([\d.]+) cm", fixes.group(1))}
    assert sorted(errors) == list(range(1, BARRELS + 1)) and max(errors.values()) <= FINAL_TOLERANCE_CM, errors
    out = tmp_path / "analysis.json"
    ana = rsb("analyze", bag, "--json", out, check=True)
    f = json.loads(out.read_text())
    print(ana.stdout)
    assert f["phase"] == "done"
    assert f["max_final_error_m"] <= MAX_TRUE_FINAL_ERROR_M, f
    assert f["collisions"] == 0 and f["work_area_violations"] == 0, f
    assert f["min_separation_m"] >= load_scenario(scenario).robot.safety_distance, f
    timeouts = [int(kv.value) for _, _, d in bag_messages(bag, topics.DIAGNOSTICS) for st in d.status
                if st.name == "sim" for kv in st.values if kv.key == "lockstep_timeouts"]
    assert timeouts and timeouts[-1] == 0, timeouts[-5:]
    # every command the barrels received is in the fleet's latency log (its /diagnostics at 1 Hz)
    from rsb_barrel.barrel_node import END_TO_END, LAST_HOP
    latency = [(d.header.stamp.sec + d.header.stamp.nanosec * 1e-9, {kv.key: kv.value for kv in st.values})
               for _, _, d in bag_messages(bag, topics.DIAGNOSTICS) for st in d.status if st.name == "barrel_fleet"]
    t_last, last = latency[-1]
    delivered = sum(1 for topic, _, m in bag_messages(bag, "/barrel_") if topic.endswith("/command")
                    and m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 < t_last - 0.5)
    assert int(last[f"{END_TO_END}_count"]) >= delivered > 0, (last, delivered)
    assert int(last[f"{LAST_HOP}_count"]) == int(last[f"{END_TO_END}_count"]), last
    print(f"command latency: sim {last[f'{END_TO_END}_p50_ms']} / {last[f'{END_TO_END}_p99_ms']} ms (p50 / p99), "
          f"last hop {last[f'{LAST_HOP}_p50_ms']} / {last[f'{LAST_HOP}_p99_ms']} ms wall")
    counts = {}
    for topic, _, _ in bag_messages(bag, "/barrel_"):
        if topic.endswith("/wheel_cmd"):
            counts[topic] = counts.get(topic, 0) + 1
    assert len(counts) == BARRELS and max(counts.values()) - min(counts.values()) <= 1, counts
