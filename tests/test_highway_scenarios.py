"""The full-size example closures (issue 13): the shipped files are what `rsb scenario generate --kind highway`
makes, they are MUTCD-sized (scale 1, 3.6 m lanes), and the 65 mph closure of 40 devices is planned valid from the
lead's stations."""
from __future__ import annotations

from dataclasses import replace

import pytest

from rsb_common.scenario import load_scenario
from rsb_experiments.scenes import HIGHWAY_LAYOUTS, highway_scene, scenario_of
from rsb_lead import formation
from rsb_lead.station_plan import plan_with_stations

from conftest import REPO

SHIPPED = {45: (REPO / "scenarios" / "highway_45mph.yaml", 20), 65: (REPO / "scenarios" / "highway_65mph.yaml", 40)}


@pytest.mark.parametrize("mph", sorted(SHIPPED))
def test_shipped_highway_scenarios_are_current(mph):
    path, n = SHIPPED[mph]
    shipped = load_scenario(path)
    generated = scenario_of(highway_scene(mph, n, HIGHWAY_LAYOUTS[mph]))
    assert replace(shipped, source="") == replace(generated, source="")
    c = shipped.lane_closure
    assert (c.scale, c.lane_width, c.speed_mph, len(shipped.barrels)) == (1.0, 3.6, float(mph), n)
    assert shipped.lead is not None and shipped.laser.max_range == 80.0


def test_the_45_mph_closure_is_its_taper_and_tangent():
    sc = load_scenario(SHIPPED[45][0])
    assert formation.closure_parts(sc.lane_closure, len(sc.barrels))["merging taper"] == 13
    pts = sorted(formation.taper_for_scenario(sc))
    assert pts[12][0] - pts[0][0] == pytest.approx(formation.taper_length_m(3.6, 45), rel=1e-6)   # 540 ft at 45 mph
    tangent = pts[13:]                       # the other 7 along the closed lane's far line, beyond the taper
    assert len(tangent) == 7 and {round(y, 6) for _, y in tangent} == {round(pts[12][1], 6)}


def test_the_65_mph_closure_of_40_devices_is_planned_from_stations():
    sc = load_scenario(SHIPPED[65][0])
    parts = formation.closure_parts(sc.lane_closure, 40)
    assert all(parts[k] > 0 for k in ("shoulder taper", "merging taper", "tangent", "downstream taper")), parts
    p = plan_with_stations(sc)
    assert p.report["ok"], p.report["problems"]
    assert sorted(i for st in p.steps for i in st.barrels) == sc.barrel_ids()
    print(f"65 mph, 40 devices: {p.report['stations']} stations, {p.duration_s:.0f} s "
          f"({p.lead_drive_s:.0f} s of it driving)")
