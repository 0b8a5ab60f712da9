"""The lead's deployment sequence in process (the nodes' code without DDS): retrieval, and the global stop when a
barrel is struck off its path."""
from __future__ import annotations

import math
import re

import pytest

from rsb_common.scenario import load_scenario
from rsb_experiments.field_test import run_field_test
from rsb_lead.deployment import DONE, STOPPED
from rsbtools.experiments import configured_controller, configured_plant

from conftest import REPO

SCENARIO = REPO / "scenarios" / "lane_closure_field_test.yaml"


def test_deploy_then_retrieve_to_the_start_poses():
    sc = load_scenario(SCENARIO)
    plant, errors = configured_plant(seed=sc.seed)
    r = run_field_test(sc, plant, errors, configured_controller(), max_time=200.0, retrieve=True)
    assert r.phase == DONE, r.reason
    assert set(r.final_errors) == set(sc.barrel_ids())
    assert max(r.final_errors.values()) <= 0.06, r.final_errors      # back where they were placed
    assert r.collisions == 0 and r.work_area_violations == 0


def test_barrel_struck_off_its_path_stops_the_team():
    """A car knocks barrel 3 sideways by 1 m in the middle of the plan: its fix leaves the 0.5 m gate, and where it
    now stands it can hide a moving barrel from the laser. Within the lost-from-view timeout (2 s) plus a scan the
    lead stops everything, naming the barrel it lost or the one off its path; nothing collides."""
    sc = load_scenario(SCENARIO)
    plant, errors = configured_plant(seed=sc.seed)
    hit = {"done": False, "t": None}

    def strike(h, dep):
        if dep.phase == "execute" and not hit["done"] and h.t - dep.t0 > 7.0:
            k = sc.barrel_ids().index(3)
            h.plant.displace(k, (h.plant.pose[k, 0], h.plant.pose[k, 1] - 1.0, h.plant.pose[k, 2] + 0.5))
            hit["done"], hit["t"] = True, h.t

    r = run_field_test(sc, plant, errors, configured_controller(), trace=strike)
    assert hit["done"] and r.phase == STOPPED, (r.phase, r.reason)
    assert re.fullmatch(r"barrel \d (is [\d.]+ m off its planned path .*|lost from view for [\d.]+ s while moving)",
                        r.reason), r.reason
    assert r.time_s - hit["t"] <= 2.0 + 0.5, (r.time_s, hit["t"])
    assert r.collisions == 0 and not math.isnan(r.min_separation_m)


def test_the_limiting_barrel_is_the_nudged_one_the_last_to_arrive_or_the_one_that_lags():
    """LeadState.limiting_barrel: while identifying, the barrel being nudged (the one that truly moves); from the
    plan on, the barrel whose path ends last; a barrel pushed 0.35 m off its path (inside the 0.5 m stop gate) is
    named by its deviation at the next scan."""
    sc = load_scenario(SCENARIO)
    plant, errors = configured_plant(seed=sc.seed)
    seen = {"identify": set(), "last": None, "lag": []}
    hit = {"t": None, "k": sc.barrel_ids().index(2)}

    def watch(h, dep):
        i, why = dep.limiting(h.t)
        if dep.phase == "identify" and i:
            seen["identify"].add(i)
        if dep.phase == "execute":
            ends = {b: bp.completion_periods * bp.period for b, bp in dep.plan.plan.barrels.items()}
            if hit["t"] is None and why.startswith("sets the makespan"):
                seen["last"] = (i, max(ends, key=ends.get))
            if hit["t"] is None and h.t - dep.t0 > 6.0:
                k = hit["k"]
                h.plant.displace(k, (h.plant.pose[k, 0], h.plant.pose[k, 1] + 0.35, h.plant.pose[k, 2]))
                hit["t"] = h.t
            elif hit["t"] is not None and h.t - hit["t"] < 0.3:
                seen["lag"].append((i, why))

    r = run_field_test(sc, plant, errors, configured_controller(), trace=watch)
    assert seen["identify"] == set(sc.barrel_ids()), seen["identify"]
    assert seen["last"] is not None and seen["last"][0] == seen["last"][1], seen["last"]
    assert any(i == 2 and why.startswith("largest deviation") for i, why in seen["lag"]), seen["lag"]
    assert r.collisions == 0


def test_rest_average_judges_a_standing_barrel_by_the_mean_of_its_fixes():
    """DeployConfig.rest_average (a lead that reads scans while it drives): once the barrels stand, a correction
    judges each by the mean of its fixes since then; without it, by its latest fix."""
    from rsb_lead.deployment import DeployConfig, Deployment
    from rsb_lead.localization.circle_fit import Detection

    def det(x, y):
        return Detection(x=x, y=y, beams=9, residual=0.003, sigma=0.01, radius_free=0.25, radius_sigma=0.01,
                         first_beam=0, last_beam=8)

    for average, want in ((True, (10.0, 5.0)), (False, (10.04, 5.0))):
        d = Deployment([1], DeployConfig(rest_average=average))
        d.tracks[1].fix = (10.0, 5.0)
        d._rest_at(0.0)
        for k, x in enumerate((9.96, 10.0, 10.04)):
            d.on_scan(1.0 + 0.2 * k, [det(x, 5.0)])
        assert d._rest_fix(1) == pytest.approx(want)
        d._rest_at(2.0)                          # a correction move: it stands again from 2 s on
        d.on_scan(1.9, [det(10.2, 5.0)])         # still moving: not counted
        d.on_scan(2.1, [det(10.1, 5.0)])
        assert d._rest_fix(1) == pytest.approx((10.1, 5.0))
