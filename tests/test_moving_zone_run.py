"""The moving work zone (issue 13, part 3) in process: the shipped scenario is what `rsb scenario generate` makes, and
`rsb campaign` advances its closure shift by shift at 1 m/min with the taper never out of place for more than one
command period (the issue's goal), every device within 10 cm of its slot, the activity area held, and no contact.
Seeds 3 and 13 are the ones whose second shift missed the goal (3) or failed (13) while a reversing chord fused after
the plan's execution counted as forward (rsb_lead.localization.heading takes the direction from the odometry)."""
from __future__ import annotations

import json
from dataclasses import replace

import pytest

from rsb_common.scenario import load_scenario
from rsb_experiments.scenes import highway_scene, scenario_of
from rsb_lead.deployment import DeployConfig

from conftest import REPO, rsb

ZONE = REPO / "scenarios" / "highway_45mph_moving_zone.yaml"


def test_the_shipped_moving_zone_scenario_is_current():
    shipped = load_scenario(ZONE)
    generated = scenario_of(highway_scene(45, 20, zone={"speed": 1 / 60, "length": 30.0}, zone_shifts=4))
    assert replace(shipped, source="") == replace(generated, source="")
    assert shipped.moving_zone.speed * 60 == 1.0


@pytest.mark.parametrize("seed", [3, 13])
def test_rsb_campaign_advances_a_moving_zone_at_1_m_per_min(tmp_path, seed):
    shifts = 2
    out = tmp_path / "zone.json"
    proc = rsb("campaign", "--scenario", ZONE, "--runs", 1, "--first-seed", seed, "--shifts", shifts, "--json", out,
               timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "1 moving zones (highway-45mph-20-moving-zone, 20 devices, the activity area 30 m at 1.00 m/min" in proc.stdout
    row = json.loads(out.read_text())["runs"][0]
    sc = load_scenario(ZONE)
    assert row["phase"] == "done" and row["shifts_done"] == shifts, row
    assert row["moved"] == 13 * shifts                         # per shift 12 taper devices across, 1 leapfrogged
    assert row["zone_s"] == shifts * 13.5 * 60                # each shift's whole period, one column at 1 m/min
    assert row["taper_out_s"] <= DeployConfig().period, row    # the goal: at most one command period
    assert row["max_final_error_m"] <= 0.10, row               # every device, the leapfrogged one too, at its slot
    assert row["min_separation_m"] >= sc.robot.safety_distance and row["collisions"] == 0, row
    assert row["work_area_violations"] == 0, row
    assert row["min_buffer_m"] > 0 and row["min_cover_m"] > 0, row     # the activity area inside the closure
    assert row["cycle_s_max"] < 13.5 * 60, row                 # the lead keeps up with the zone
    print(f"moving zone, seed {seed}, {shifts} shifts at 1 m/min: taper out of place at most {row['taper_out_s']:.2f} s, cycle "
          f"{row['cycle_s_max']:.0f} s, final error {row['max_final_error_m'] * 100:.1f} cm")
