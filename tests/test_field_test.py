"""Issue 5: the chapter-6.3 field test through the real graph (sim, lead and five barrel nodes as processes, recorded),
judged from the bag alone by `rsb analyze` against the thesis's figures: max deviation from the path <= 23 cm, max
final error <= 11 cm, no collision, no barrel out of the work area, the safety distance kept."""
from __future__ import annotations

import json

from rsb_common.scenario import load_scenario

from conftest import REPO, rsb

SCENARIO = REPO / "scenarios" / "lane_closure_field_test.yaml"


def test_field_test_through_the_graph_meets_the_thesis(tmp_path):
    bag = tmp_path / "bag"
    run = rsb("run", SCENARIO, "--bag", bag, "--quiet", timeout=400)
    assert run.returncode == 0, (run.stdout[-2000:], run.stderr[-3000:])
    assert "deployment completed" in run.stdout
    out = tmp_path / "analysis.json"
    ana = rsb("analyze", bag, "--json", out, "--report", tmp_path / "report", check=True)
    f = json.loads(out.read_text())
    print(ana.stdout)
    assert f["phase"] == "done"
    assert f["max_deviation_m"] <= 0.23, f
    assert f["max_final_error_m"] <= 0.11, f
    assert f["collisions"] == 0 and f["work_area_violations"] == 0, f
    assert f["min_separation_m"] >= load_scenario(SCENARIO).robot.safety_distance, f
    assert f["completion_time_s"] >= f["lower_bound_s"] > 0
    assert (tmp_path / "report" / "field_test_paths.png").exists()


def test_operator_retrieves_the_barrels_through_the_graph(tmp_path):
    """Deploy three barrels, then `rsb lead retrieve` on the running graph: the lead plans from the barrels it
    already knows (no second identification) and brings them back to their start poses."""
    import math
    import subprocess
    import sys

    from rsb_common import topics

    from conftest import RSB
    from runhelpers import bag_messages, wait_for_json

    bag = tmp_path / "bag"
    proc = subprocess.Popen([sys.executable, str(RSB), "run", str(SCENARIO), "--bag", str(bag), "--barrels", "3",
                             "--duration", "110", "--stay", "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO)
    info = wait_for_json(tmp_path / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    for line in proc.stdout:
        if "deployment done" in line:
            break
    else:
        raise AssertionError(proc.communicate())
    call = rsb("lead", "retrieve", "--domain-id", info["domain_id"], timeout=300)    # the Deploy action, to its end
    assert call.returncode == 0 and "result:          done" in call.stdout, (call.stdout, call.stderr)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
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
