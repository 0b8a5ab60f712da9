"""The full-size 45 mph closure (20 devices) through the real graph with a lead that drives the shoulder (issue 13):
`rsb run --fleet --drive --stay` (sim with the lead vehicle and the laser riding on it, lead, recorder, one
barrel_fleet process) completes the deployment with the lead driving through (one step per device, each begun as the
laser enters its interval, every scan read with the lead's filtered pose at its stamp, the base's goal moved on while
it drives); the operator then retrieves the closure (`rsb lead retrieve`: 5 stations in reverse, the lead standing at
each, every barrel back to its drop spot from the deployment's tracks). From the bag (`rsb analyze`): every device
placed within 10 cm of its target (true position) and brought back within 10 cm of its drop spot, no contact, no
work-area exit, the safety distance kept over the whole run, the lead's own pose within 5 cm of the truth at each
step's start and each station, and its base never refused a goal. The stationed deployment runs through the graph in
tests/test_moving_zone_graph.py."""
from __future__ import annotations

import pytest

from rsb_common import topics
from rsb_common.scenario import load_scenario

from conftest import REPO
from runhelpers import bag_messages, deploy_then_analyze

SCENARIO = REPO / "scenarios" / "highway_45mph.yaml"
MAX_TRUE_FINAL_ERROR_M = 0.10      # issue 13's goal
MAX_LEAD_POSE_ERROR_M = 0.05       # the RTK fixes (2 cm) filtered with the wheel speed (1 % scale error) while it drives

pytestmark = pytest.mark.graph


def test_a_full_size_closure_from_a_lead_that_drives_through_then_retrieved(tmp_path):
    sc = load_scenario(SCENARIO)
    f, bag = deploy_then_analyze(tmp_path, SCENARIO, "--fleet", "--drive", duration=1400, then_timeout=900)
    assert f["phase"] == "done" and f["stations"] == 20 and f["placed"] == len(sc.barrels) == 20, f
    assert f["max_final_error_m"] <= MAX_TRUE_FINAL_ERROR_M, f["final_error_m"]
    back = f["retrieval"]
    assert back["phase"] == "done" and back["stations"] == 5, back
    assert back["max_final_error_m"] <= MAX_TRUE_FINAL_ERROR_M, back["final_error_m"]
    assert f["collisions"] == 0 and f["work_area_violations"] == 0, f           # the whole run
    assert f["min_separation_m"] >= sc.robot.safety_distance, f
    assert len(f["lead_pose_error_m"]) == 25 and f["max_lead_pose_error_m"] <= MAX_LEAD_POSE_ERROR_M, f
    # the lead drove: its true pose went from its start past the last station, and the sim's base took every goal
    lead_x = [m.pose.pose.position.x for _, _, m in bag_messages(bag, topics.SIM_LEAD_TRUTH)]
    assert lead_x[0] == pytest.approx(sc.lead.start_x) and max(lead_x) > 250.0, (lead_x[0], max(lead_x))
    refused = [kv.value for _, _, d in bag_messages(bag, topics.DIAGNOSTICS) for st in d.status
               if st.name == "sim" for kv in st.values if kv.key == "lead.goals_refused"]
    assert refused and refused[-1] == "0", refused[-3:]
    timeouts = [int(kv.value) for _, _, d in bag_messages(bag, topics.DIAGNOSTICS) for st in d.status
                if st.name == "sim" for kv in st.values if kv.key == "lockstep_timeouts"]
    assert timeouts and timeouts[-1] == 0, timeouts[-5:]
