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

from conftest import REPO, rsb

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


def test_the_45_mph_closure_is_deployed_in_process_from_a_lead_that_drives_and_localizes_itself():
    """The nodes' code without DDS (rsb_experiments.highway): the lead's StationedDeployment sends its base (the sim's
    LeadVehicle, steering on its own estimate) to each station, localizes itself there from its pose source (the
    scenario's RTK GNSS/INS) and the barrels it placed, deploys that station's barrels from their drop tracks with the
    laser riding on it, and drives on; the closure ends within the field test's 5 cm of the true targets. Then it
    collects the closure from the deployment's tracks, the stations in reverse, each barrel back to its drop spot."""
    from rsb_experiments.highway import run_highway
    sc = load_scenario(SHIPPED[45][0])
    r = run_highway(sc, seed=3, retrieve=True)
    assert r.phase == "done", r.reason
    assert r.stations == 10 and sorted(r.final_errors) == sc.barrel_ids()
    assert max(r.final_errors.values()) <= 0.05, r.final_errors
    assert r.collisions == 0 and r.work_area_violations == 0
    assert r.min_separation_m >= sc.robot.safety_distance
    assert r.max_lead_error_m <= 0.03, r.lead_errors
    back = r.retrieval
    assert back is not None and back.phase == "done", back
    assert back.stations == 5 and max(back.final_errors.values()) <= 0.05, back.final_errors
    assert len(r.lead_errors) == r.stations + back.stations
    print(f"45 mph in process: {r.time_s:.1f} s ({r.per_device_s:.1f} s per device), max final error "
          f"{max(r.final_errors.values()) * 100:.1f} cm, the lead's own pose at its stations within "
          f"{r.max_lead_error_m * 100:.1f} cm; retrieval {back.time_s:.1f} s from {back.stations} stations, each "
          f"barrel within {max(back.final_errors.values()) * 100:.1f} cm of its drop spot")


def test_the_45_mph_closure_is_deployed_by_a_lead_that_drives_through_within_the_cone_machines_time():
    """mode "drive" (rsb_lead.drive_through): the lead never stands to localize itself. It starts each device's step
    as its laser enters that device's interval, reads every scan with its pose filtered from its RTK fixes and its
    base's wheel speed and gyro, and stops only where a step is still under way. The closure is done within the
    serial cone machine's 10 s per device, at the stationed run's accuracy."""
    from rsb_experiments.highway import SERIAL_CONE_MACHINE_S, run_highway
    sc = load_scenario(SHIPPED[45][0])
    r = run_highway(sc, seed=3, mode="drive")
    assert r.phase == "done", r.reason
    assert r.stations == 20 and sorted(r.final_errors) == sc.barrel_ids()
    assert max(r.final_errors.values()) <= 0.05, r.final_errors
    assert r.collisions == 0 and r.work_area_violations == 0
    assert r.min_separation_m >= sc.robot.safety_distance
    assert r.max_lead_error_m <= 0.03, r.lead_errors
    assert r.per_device_s <= SERIAL_CONE_MACHINE_S, r.time_s
    print(f"45 mph in process, driving through: {r.time_s:.1f} s ({r.per_device_s:.2f} s per device), max final "
          f"error {max(r.final_errors.values()) * 100:.1f} cm, the lead's own pose at each step's start within "
          f"{r.max_lead_error_m * 100:.1f} cm")


def test_rsb_campaign_runs_a_highway_closure_by_seeds(tmp_path):

    out = tmp_path / "c.json"
    proc = rsb("campaign", "--scenario", SHIPPED[45][0], "--runs", 1, "--first-seed", 5, "--json", out, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "1 closures (highway-45mph-20, 20 devices from 10 stations, seeds 5..5)" in proc.stdout
    assert "completed:              1 / 1" in proc.stdout
