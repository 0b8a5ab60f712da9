"""`rsb plan` and `rsb campaign` on the shipped scenarios, and the lead refusing an impossible goal in a graph run."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rsb_common.scenario import load_scenario

from conftest import REPO, rsb


def test_scenario_generate_then_plan(tmp_path):
    """`rsb scenario generate` writes closures the loader accepts (10 and 20 barrels in one row, 40 in two), a random
    scene, and refuses what one laser cannot see; `rsb plan` plans the 10-barrel closure, validated."""
    for n in (10, 20, 40):
        out = tmp_path / f"closure{n}.yaml"
        proc = rsb("scenario", "generate", "--barrels", n, "-o", out, check=True)
        assert f"{n} barrels close the right lane" in proc.stdout
        sc = load_scenario(out)
        assert len(sc.barrels) == n and sc.lane_closure is not None and sc.laser.resolution_deg == 0.25
    rand = tmp_path / "random.yaml"
    rsb("scenario", "generate", "--barrels", 12, "--kind", "random", "--seed", 4, "-o", rand, check=True)
    assert len(load_scenario(rand).targets) == 12
    again = rsb("scenario", "generate", "--barrels", 12, "--kind", "random", "-o", rand)
    assert again.returncode == 1 and "already exists" in again.stderr
    far = rsb("scenario", "generate", "--barrels", 50, "-o", tmp_path / "c50.yaml")
    assert far.returncode == 1 and "beyond the 22.9 m" in far.stderr and not (tmp_path / "c50.yaml").exists()
    plan = tmp_path / "plan.json"
    proc = rsb("plan", tmp_path / "closure10.yaml", "--json", plan, check=True)
    doc = json.loads(plan.read_text())
    assert doc["mode"] == "prioritized" and doc["in_work_area"] and doc["visibility_ok"] and doc["speed_ok"]
    assert len(doc["barrels"]) == 10


def test_scenario_generate_layouts_sides_staging_and_targets(tmp_path):
    """The generator's options: the full closure layout (here a tangent and a downstream taper), the left lane (the
    mirror image of the right), seeded random staging on the shoulder, and explicit targets; every file loads, and a
    layout that needs another number of barrels is refused naming the parts."""
    base = ("--barrels", 18, "--scale", 0.15, "--tangent", 40, "--downstream-taper", 30)
    right, left = tmp_path / "right.yaml", tmp_path / "left.yaml"
    rsb("scenario", "generate", *base, "-o", right, check=True)
    proc = rsb("scenario", "generate", *base, "--side", "left", "--staging", "random", "--seed", 3, "-o", left,
               check=True)
    assert "close the left lane" in proc.stdout and "downstream taper 30 m" in proc.stdout
    r, lf = load_scenario(right), load_scenario(left)
    assert r.lane_closure.layout.tangent == 40 and lf.lane_closure.side == "left"
    import numpy as np

    from rsb_lead.formation import taper_for_scenario
    assert np.allclose(np.asarray(taper_for_scenario(lf)) * (1, -1), taper_for_scenario(r))
    assert len({round(b.pose[2], 3) for b in lf.barrels}) > 1                # random headings
    assert all(3.0 < b.pose[1] < 5.0 for b in lf.barrels)                    # on the left shoulder
    wrong = rsb("scenario", "generate", *base[2:], "--barrels", 20, "-o", tmp_path / "wrong.yaml")
    assert wrong.returncode == 1 and "exactly 18 devices" in wrong.stderr and not (tmp_path / "wrong.yaml").exists()
    points = tmp_path / "points.yaml"
    points.write_text("[[1, -1], [3, -1.5], [5, -2]]\n")
    rsb("scenario", "generate", "--barrels", 3, "--kind", "targets", "--targets", points, "-o", tmp_path / "t.yaml",
        check=True)
    t = load_scenario(tmp_path / "t.yaml")
    assert sorted(tuple(x.position) for x in t.targets) == [(1, -1), (3, -1.5), (5, -2)] and t.lane_closure is None
    bad = rsb("scenario", "generate", "--barrels", 3, "--kind", "targets", "-o", tmp_path / "t2.yaml")
    assert bad.returncode == 1 and "--targets FILE" in bad.stderr


def test_rsb_plan_plans_generated_20_and_50_barrel_closures(tmp_path):
    """`rsb plan` succeeds on the generated 20-barrel closure and on the 50 packed at 0.9 m (one fixed laser sees
    it); each plan passes the validator (rsb plan exits 0 only then)."""
    for n, spacing in ((20, 1.0), (50, 0.9)):
        scene, plan = tmp_path / f"closure{n}.yaml", tmp_path / f"plan{n}.json"
        rsb("scenario", "generate", "--barrels", n, "--spacing", spacing, "-o", scene, check=True)
        proc = rsb("plan", scene, "--json", plan, check=True)
        assert f"plan of closure-{n}: {n} barrels" in proc.stdout
        doc = json.loads(plan.read_text())
        assert doc["in_work_area"] and doc["visibility_ok"] and doc["speed_ok"] and len(doc["barrels"]) == n


@pytest.mark.parametrize("name", ["lane_closure_field_test.yaml", "default.yaml", "targets_small.yaml"])
def test_rsb_plan_writes_a_valid_plan(tmp_path, name):
    out = tmp_path / "plan.json"
    proc = rsb("plan", REPO / "scenarios" / name, "--json", out, check=True)
    assert "makespan" in proc.stdout
    doc = json.loads(out.read_text())
    assert doc["in_work_area"] and doc["visibility_ok"] and doc["speed_ok"]
    sc = load_scenario(REPO / "scenarios" / name)
    assert doc["min_separation_m"] >= sc.robot.safety_distance
    assert doc["makespan_s"] >= doc["lower_bound_s"] > 0 and doc["plan_time_s"] > 0
    assert sorted(b["id"] for b in doc["barrels"]) == sc.barrel_ids()
    for b in doc["barrels"]:
        traj = np.array(b["trajectory"])
        assert traj[0, 0] == 0.0 and traj[-1, 0] == pytest.approx(doc["makespan_s"])
        start = next(s.pose for s in sc.barrels if s.id == b["id"])
        assert traj[0, 1:3] == pytest.approx(start[:2], abs=1e-4) and traj[-1, 1:3] == pytest.approx(b["target"], abs=1e-4)


def test_rsb_plan_infeasible_request_writes_nothing(tmp_path):
    text = (REPO / "scenarios" / "targets_small.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("[8.0, -1.5]", "[4.5, -3.9]"))   # barrel 1's target is barrel 2's start, 2 stays...
    bad.write_text(bad.read_text().replace("- {id: 2, position: [10.0, -0.5]}", "- {id: 2, position: [4.5, -3.9]}"))
    out = tmp_path / "plan.json"
    proc = rsb("plan", bad, "--json", out)
    assert proc.returncode != 0 and not out.exists()
    assert "rsb plan:" in proc.stderr and "Traceback" not in proc.stderr


def _bad_closure(tmp_path):
    bad = tmp_path / "bad_taper.yaml"
    bad.write_text((REPO / "scenarios" / "lane_closure_field_test.yaml").read_text()
                   .replace("start_x: 6.0", "start_x: 24.0"))            # the taper runs past the work area (x <= 25)
    return bad


def test_rsb_plan_rejects_an_impossible_lane_closure(tmp_path):
    out = tmp_path / "plan.json"
    proc = rsb("plan", _bad_closure(tmp_path), "--json", out)
    assert proc.returncode == 1 and not out.exists()
    assert "outside the work area" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.graph
def test_lead_refuses_an_impossible_goal_before_moving_any_barrel(tmp_path):
    """Through the graph: the lead checks the goal first; no barrel gets a command, the run says why."""
    from rsb_common import topics

    from runhelpers import bag_messages
    bag = tmp_path / "bag"
    proc = rsb("run", _bad_closure(tmp_path), "--bag", bag, "--duration", 3, "--quiet", timeout=120)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "deployment not completed: failed" in proc.stderr and "the goal cannot be planned" in proc.stderr
    assert not list(bag_messages(bag, topics.RADIO_PREFIX))              # nothing was sent to any barrel


def test_campaign_runs_seeded_placements(tmp_path):
    """`rsb campaign`: two seeded shoulder placements in process, both completed with no collision."""
    out = tmp_path / "campaign.json"
    proc = rsb("campaign", "--runs", 2, "--json", out, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(out.read_text())
    assert doc["summary"]["completed"] == 2 and doc["summary"]["collisions"] == 0
    assert [r["seed"] for r in doc["runs"]] == [1, 2]
    assert all(r["max_final_error_m"] <= 0.11 and r["completion_time_s"] >= r["lower_bound_s"] for r in doc["runs"])


def test_rsb_plan_plans_a_moving_lead_from_stations(tmp_path):
    """A scenario with a lead block: `rsb plan` prints the stations, each with its drive, dwell and barrels, and the
    time per device beside the serial cone machine's; the JSON holds every step's validated plan."""
    out = tmp_path / "plan.json"
    proc = rsb("plan", REPO / "scenarios" / "highway_45mph.yaml", "--json", out, check=True)
    assert "deployment of highway-45mph-20 from" in proc.stdout and "serial cone machine: 10 s" in proc.stdout
    doc = json.loads(out.read_text())
    assert sorted(i for s in doc["steps"] for i in s["barrels"]) == list(range(1, 21))
    assert doc["stations"] == len(doc["steps"]) > 1
    assert all(s["plan"]["min_separation_m"] is None or s["plan"]["min_separation_m"] >= 0.8 for s in doc["steps"])
    back = rsb("plan", REPO / "scenarios" / "highway_45mph.yaml", "--retrieve", check=True)
    assert "retrieval of highway-45mph-20" in back.stdout
    drive = rsb("plan", REPO / "scenarios" / "highway_45mph.yaml", "--drive", check=True)
    assert "(stopping only where it must)" in drive.stdout
    refused = rsb("plan", REPO / "scenarios" / "highway_45mph.yaml", "--drive", "--retrieve")
    assert refused.returncode == 1 and "deployment along +x only" in refused.stderr


def test_scenario_generate_names_barrels_hidden_where_they_start(tmp_path):
    """Two staging rows (over 20 barrels) hide part of the far row from the laser: the file is written (plans do not
    need it), and a note names them; one row hides none."""
    from rsb_experiments.scenes import closure_scene, hidden_at_start
    many = rsb("scenario", "generate", "--barrels", 40, "-o", tmp_path / "c40.yaml", check=True)
    assert "note: barrels [" in many.stderr and "hidden from the laser" in many.stderr
    few = rsb("scenario", "generate", "--barrels", 10, "-o", tmp_path / "c10.yaml", check=True)
    assert "hidden" not in few.stderr
    assert hidden_at_start(closure_scene(20, per_row=20)) == []
    assert len(hidden_at_start(closure_scene(40))) > 0
