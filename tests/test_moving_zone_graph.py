"""The moving work zone through the real graph (issue 13, part 3): `rsb run --fleet --stay` of the 45 mph moving-zone
closure (sim with the lead vehicle, its loader and the laser riding on it, lead, recorder, one barrel_fleet process)
deploys the 20 devices; the operator then advances the zone one shift (`rsb lead advance --shifts 1`: the Deploy
action, KIND_ADVANCE). In that shift the 12 taper devices step across, and the rearmost device drives onto the shoulder,
is loaded by the lead's base (the rsb_msgs/Load action the simulator serves), carried to the front, set down, and
driven to its new slot. From the bag (`rsb analyze`): the zone done, every device within 10 cm of a slot of the zone's
lattice at the end (true position), the leapfrogged device aboard for a while and on the road again, no contact and no
work-area exit over the whole run, and the activity area on /lead/markers (what the live view shows) advancing."""
from __future__ import annotations

import pytest

from rsb_common import topics
from rsb_common.scenario import load_scenario
from rsb_lead.moving_zone import plan_moving_zone
from rsb_lead.station_plan import closure_targets

from conftest import REPO
from runhelpers import bag_messages, deploy_then_analyze

SCENARIO = REPO / "scenarios" / "highway_45mph_moving_zone.yaml"
MAX_TRUE_FINAL_ERROR_M = 0.10      # issue 13's goal

pytestmark = pytest.mark.graph


def test_a_moving_zone_advances_one_shift_through_the_graph(tmp_path):
    sc = load_scenario(SCENARIO)
    zone = plan_moving_zone(sc, closure_targets(sc, {b.id: tuple(b.pose) for b in sc.barrels}))
    freed = zone.shift(1, zone.holders).freed
    # the shift is about 370 s of sim time; its call may take 4x that in wall time, as the highway test allows its
    # retrieval (235 s in 900 s): on a loaded machine the lock-step graph runs at 0.4x real time
    f, bag = deploy_then_analyze(tmp_path, SCENARIO, "--fleet", then=("advance", "--shifts", "1"), duration=1500,
                                  then_timeout=1500)
    assert f["phase"] == "done" and f["placed"] == 20, f
    z = f["moving_zone"]
    assert z["phase"] == "done", z
    assert z["max_final_error_m"] <= MAX_TRUE_FINAL_ERROR_M, z["final_error_m"]
    assert list(z["aboard_s"]) == [str(freed)] and z["aboard_s"][str(freed)] >= 10.0, z   # loaded, carried, set down
    assert z["on_road_at_end"] == 20, z
    assert f["collisions"] == 0 and f["work_area_violations"] == 0, f           # the whole run
    assert f["min_separation_m"] >= sc.robot.safety_distance, f
    # the live view's activity area: on /lead/markers while the zone ran, moving downstream at the zone's speed
    areas = [(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.pose.position.x)
             for _, _, arr in bag_messages(bag, topics.LEAD_MARKERS) for m in arr.markers
             if m.ns == "activity_area" and m.id == 0]
    assert len(areas) >= 60, len(areas)
    (t0, x0), (t1, x1) = areas[0], areas[-1]
    assert x1 - x0 == pytest.approx(zone.speed * (t1 - t0), abs=0.01) and x1 - x0 > 1.0, areas[::20]
