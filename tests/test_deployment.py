"""The lead's deployment sequence in process (the nodes' code without DDS): retrieval, and the global stop when a
barrel is struck off its path."""
from __future__ import annotations

import math
import re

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
