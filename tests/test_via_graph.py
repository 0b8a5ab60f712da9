"""A path through an intermediate point, executed through the real graph: on the field test's shoulder placement of
seed 22 the lead's plan sends barrel 4 through a point beside its straight way (two tangent parabolas, chosen by
completion time). The barrels drive it with the existing commands (a MOVE per period to the next point of the path,
its heading imposed), and the run meets the project's field figures: max deviation from the path <= 12 cm, final
error <= 5 cm, no contact, no barrel out of the work area."""
from __future__ import annotations

import json

import pytest
import yaml

from rsb_common.scenario import load_scenario
from rsb_lead.placement import random_shoulder

from conftest import REPO, rsb

SCENARIO = REPO / "scenarios" / "lane_closure_field_test.yaml"
MAX_DEVIATION_M = 0.12
MAX_FINAL_ERROR_M = 0.05

pytestmark = pytest.mark.graph


def test_barrel_drives_through_an_intermediate_point(tmp_path):
    scenario = tmp_path / "seed22.yaml"
    doc = random_shoulder(load_scenario(SCENARIO), 22).to_dict()
    doc.pop("duration", None)
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    bag = tmp_path / "bag"
    run = rsb("run", scenario, "--bag", bag, "--quiet", timeout=400)
    why = [line for line in run.stderr.splitlines() if line.startswith("rsb run:")]   # the reason, before the nodes' tails
    assert run.returncode == 0, (why, run.stdout[-2000:], run.stderr[-3000:])
    assert "deployment completed" in run.stdout
    lead_log = (tmp_path / "bag.logs" / "lead_node.log").read_text()
    assert "plan: barrel 4 drives through the intermediate point" in lead_log, lead_log[-3000:]
    out = tmp_path / "analysis.json"
    rsb("analyze", bag, "--json", out, check=True)
    f = json.loads(out.read_text())
    assert f["phase"] == "done"
    assert f["max_deviation_m"] <= MAX_DEVIATION_M, f
    assert f["max_final_error_m"] <= MAX_FINAL_ERROR_M, f
    assert f["collisions"] == 0 and f["work_area_violations"] == 0, f
    assert f["min_separation_m"] >= load_scenario(scenario).robot.safety_distance, f
