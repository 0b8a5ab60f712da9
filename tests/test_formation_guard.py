"""The formation guard after the deployment: the verdicts, and the policy in process (the nodes' code without DDS,
the field test's five barrels): a barrel struck 1 m is reported at the next scan and re-placed; a barrel carried away
is reported missing and nothing moves."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_common.scenario import load_scenario
from rsb_experiments.field_test import run_field_test
from rsb_lead import formation_guard as fg
from rsb_lead.deployment import DONE, REPLACE
from rsbtools.experiments import configured_controller, configured_plant

from conftest import REPO
from runhelpers import report

SCENARIO = REPO / "scenarios" / "lane_closure_field_test.yaml"


def test_verdicts():
    places = {1: (0.0, 0.0), 2: (2.0, 0.0), 3: (4.0, 0.0)}
    v = fg.judge(places, {1: (0.1, 0.0), 2: (2.0, 0.2), 3: None}, 0.15)
    assert [v[i].state for i in (1, 2, 3)] == [fg.OK, fg.DISPLACED, fg.MISSING]
    assert v[2].distance == pytest.approx(0.2) and math.isnan(v[3].distance)
    assert "displaced 0.20 m" in v[2].describe(2, 0.15) and "missing" in v[3].describe(3, 0.15)


def test_reacquire_takes_the_nearest_free_detection_within_the_radius():
    detections = [(0.0, 0.0), (4.0, -1.0), (9.0, 0.0)]
    got = fg.reacquire({3: (4.0, 0.0), 7: (20.0, 0.0)}, detections, claimed={0}, radius=3.0)
    assert got == {3: 1}                                     # 7 has nothing near; 0 belongs to another barrel
    assert fg.reacquire({3: (0.5, 0.0)}, detections, claimed={0}, radius=3.0) == {}


def _field(strike, guard_for):
    sc = load_scenario(SCENARIO)
    plant, errors = configured_plant(seed=sc.seed)
    seen = {"struck": None, "reported": None, "phases": [], "dep": None}

    def trace(h, dep):
        seen["dep"], seen["last"] = dep, h.plant.pose[:, :2].copy()
        if not seen["phases"] or seen["phases"][-1] != dep.phase:
            seen["phases"].append(dep.phase)
        if dep.phase == DONE and seen["struck"] is None and h.t - dep.events[-1][0] > 2.0:
            seen["struck"], seen["before"] = h.t, h.plant.pose[:, :2].copy()
            strike(h, sc.barrel_ids().index(3))
        if seen["struck"] is not None and seen["reported"] is None and 3 in dep.guard \
                and dep.guard[3].state != fg.OK:
            seen["reported"], seen["verdict"] = h.t, dep.guard[3]
            seen["at_report"] = h.plant.pose[:, :2].copy()
    r = run_field_test(sc, plant, errors, configured_controller(), max_time=300.0, trace=trace, guard_for=guard_for)
    return r, seen


def test_a_struck_barrel_is_reported_at_the_next_scan_and_re_placed():
    """A car knocks barrel 3 one metre towards the shoulder and turns it 0.5 rad, 2 s after the closure stands."""
    def strike(h, k):
        x, y, yaw = h.plant.pose[k]
        h.plant.displace(k, (x, y - 1.0, yaw + 0.5))
    r, seen = _field(strike, guard_for=15.0)
    assert seen["struck"] is not None and seen["reported"] is not None
    assert seen["reported"] - seen["struck"] <= 0.05 + 1e-9       # the next scan (one per control period here)
    assert seen["verdict"].state == fg.DISPLACED and seen["verdict"].distance == pytest.approx(1.0, abs=0.1)
    assert REPLACE in seen["phases"][seen["phases"].index(DONE):], seen["phases"]
    assert r.phase == DONE, r.reason
    assert max(r.final_errors.values()) <= 0.06, r.final_errors
    assert r.collisions == 0 and r.work_area_violations == 0
    print(f"struck 1.0 m: reported after {seen['reported'] - seen['struck']:.2f} s, re-placed: final error "
          f"{r.final_errors[3] * 100:.1f} cm, phases {seen['phases']}")


@pytest.mark.faults
def test_a_barrel_carried_away_is_reported_missing_and_nothing_moves():
    def strike(h, k):
        h.plant.displace(k, (-50.0, -50.0, 0.0))                  # out of the laser's view and the work area
    r, seen = _field(strike, guard_for=10.0)
    assert seen["verdict"].state == fg.MISSING
    assert seen["reported"] - seen["struck"] <= 0.05 + 1e-9
    report("a placed barrel carried away (in process)", "reported missing at the next scan; the others hold",
           seen["reported"] - seen["struck"], None, 0, seen["verdict"].state == fg.MISSING)
    assert REPLACE not in seen["phases"][seen["phases"].index(DONE):]
    dep = seen["dep"]
    assert dep.phase == DONE and dep.guard[3].state == fg.MISSING
    others = [k for k, i in enumerate(load_scenario(SCENARIO).barrel_ids()) if i != 3]
    moved = np.hypot(*(seen["last"] - seen["at_report"])[others].T)       # the 10 s after the report: they hold
    assert moved.max() < 0.005, moved
