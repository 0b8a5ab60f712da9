"""The chapter-6.3 field test through the real graph (sim, lead and five barrel nodes as processes, recorded),
judged from the bag alone by `rsb analyze` against the project's own figures (the thesis's are 23 / 11 cm): max
deviation from the path <= 12 cm, max final error <= 5 cm, no collision, no barrel out of the work area, the safety
distance kept."""
from __future__ import annotations

import json

import pytest

from rsb_common.scenario import load_scenario

from conftest import REPO, rsb

SCENARIO = REPO / "scenarios" / "lane_closure_field_test.yaml"
MAX_DEVIATION_M = 0.12       # the project's goal (README results); the thesis measured 0.23 m
MAX_FINAL_ERROR_M = 0.05     # the lead's final_tolerance; the thesis measured 0.11 m

pytestmark = pytest.mark.graph


def test_field_test_through_the_graph_meets_the_goals(tmp_path):
    """Run without --duration on a scenario without a `duration` key: the run ends when the deployment does."""
    scenario = tmp_path / "field_test_no_duration.yaml"
    scenario.write_text("".join(line for line in SCENARIO.read_text().splitlines(True)
                                if not line.startswith("duration:")))
    assert load_scenario(scenario).duration is None
    bag = tmp_path / "bag"
    run = rsb("run", scenario, "--bag", bag, "--quiet", timeout=400)
    assert run.returncode == 0, (run.stdout[-2000:], run.stderr[-3000:])
    assert "until the deployment ends" in run.stdout
    assert "(deployment done); stopping" in run.stdout
    assert "deployment completed" in run.stdout
    out = tmp_path / "analysis.json"
    ana = rsb("analyze", bag, "--json", out, "--report", tmp_path / "report", check=True)
    f = json.loads(out.read_text())
    print(ana.stdout)
    assert f["phase"] == "done"
    assert f["max_deviation_m"] <= MAX_DEVIATION_M, f
    assert f["max_final_error_m"] <= MAX_FINAL_ERROR_M, f
    assert f["collisions"] == 0 and f["work_area_violations"] == 0, f
    assert f["min_separation_m"] >= load_scenario(SCENARIO).robot.safety_distance, f
    assert f["completion_time_s"] >= f["lower_bound_s"] > 0
    assert (tmp_path / "report" / "field_test_paths.png").exists()


def test_operator_retrieves_the_barrels_through_the_graph(tmp_path):
    """Deploy three barrels, then `rsb lead retrieve` on the running graph: the lead plans from the barrels it
    already knows (no second identification) and brings them back to their start poses."""
    import math

    from rsb_common import topics

    from runhelpers import bag_messages, deploy_then

    bag = tmp_path / "bag"
    call, out, err, rc = deploy_then(bag, SCENARIO, "--barrels", 3, duration=300)
    assert call.returncode == 0 and "result:          done" in call.stdout, (call.stdout, call.stderr)
    assert rc == 130 and "interrupted by SIGINT" in err, err[-3000:]
    from rsb_lead.lead_interfaces import phase_name
    states = [phase_name(m.phase) for _, _, m in bag_messages(bag, topics.LEAD_STATE)]
    phases = [p for k, p in enumerate(states) if k == 0 or p != states[k - 1]]      # the transitions
    assert phases.count("done") == 2 and phases.count("identify") == 1, phases
    last = None
    for _, _, msg in bag_messages(bag, topics.GROUND_TRUTH):
        last = msg
    starts = sorted(load_scenario(SCENARIO).barrels, key=lambda b: b.id)[:3]
    for b, pose in zip(starts, last.poses, strict=True):
        assert math.hypot(pose.position.x - b.pose[0], pose.position.y - b.pose[1]) <= 0.06, (b.id, pose.position)
