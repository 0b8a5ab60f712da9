"""When `rsb run` ends (rsbtools.runend.RunEnd), in sim time, without ROS."""
from __future__ import annotations

import pytest

from rsbtools import runend
from rsbtools.runend import RunEnd


def test_a_duration_is_the_latest_end_and_the_deployment_can_end_it_earlier():
    end = RunEnd(barrels=3, duration=4.0)
    assert not end.due(3.9) and end.due(4.0) and end.why() == "duration 4 s reached"
    end = RunEnd(barrels=3, duration=100.0)
    assert end.on_state("execute", 10.0) is None
    line = end.on_state("done", 50.0, reason="")
    assert line == "deployment done at 50.0 s sim time; stopping in 3 s"
    assert not end.due(52.9) and end.due(53.0) and end.why() == "deployment done"
    assert RunEnd(barrels=3, duration=51.0).end() == 51.0
    short = RunEnd(barrels=3, duration=51.0)
    short.on_state("failed", 50.0)
    assert short.end() == 51.0               # the tail never goes past the duration


def test_without_a_duration_the_run_ends_a_tail_after_the_deployment():
    end = RunEnd(barrels=5)
    end.on_plan(t0=21.0, makespan=40.0)
    assert "time: planner gave up; stopping" in end.on_state("failed", 70.0, reason="planner gave up")
    assert end.end() == 70.0 + runend.TAIL_S
    assert end.on_state("done", 71.0) is None   # the first end counts


def test_cap_before_a_plan_is_the_identification_and_planning_allowance():
    end = RunEnd(barrels=5)
    assert end.cap() == runend.PLAN_TIMEOUT_BASE_S + 5 * runend.PLAN_TIMEOUT_PER_BARREL_S == 110.0
    assert not end.due(109.9) and end.due(110.0)
    assert "no plan after 110 s" in end.why()
    assert RunEnd(barrels=1000).cap() == runend.ABSOLUTE_LIMIT_S


def test_cap_from_the_plans_makespan():
    """The cap is t0 + 1.5 x makespan + 20 s of corrections (the field test: t0 ~ 20 s, makespan ~ 40 s -> 100 s)."""
    end = RunEnd(barrels=5)
    end.on_plan(t0=20.0, makespan=40.0)
    assert end.cap() == pytest.approx(20.0 + 1.5 * 40.0 + 20.0) == 100.0
    assert not end.due(99.9) and end.due(100.0)
    assert "cap 100.0 s reached" in end.why() and "makespan 40.0 s" in end.why()
    end.on_plan(t0=90.0, makespan=60.0)        # a new plan (retrieval) moves the cap
    assert end.cap() == 90.0 + 90.0 + 20.0
    end.on_plan(t0=0.0, makespan=5000.0)
    assert end.cap() == runend.ABSOLUTE_LIMIT_S


def test_cap_of_a_lead_that_drives_the_shoulder_is_its_stationed_plan_and_each_station_plan_does_not_shorten_it():
    end = RunEnd(barrels=20, stationed=(296.0, 10))
    cap = runend.PLAN_TIMEOUT_BASE_S + runend.MAKESPAN_FACTOR * 296.0 + runend.CORRECTION_ALLOWANCE_S * 10
    assert end.end() == pytest.approx(cap)
    end.on_plan(20.0, 5.0)                       # the first station's plan: 5 s
    assert end.end() == pytest.approx(cap) and not end.due(cap - 0.1) and end.due(cap)
    end.on_state("done", 360.0)
    assert end.end() == pytest.approx(363.0)


def test_idle_and_stay_without_a_duration_run_to_the_absolute_limit():
    for kw in ({"idle": True}, {"stay": True}):
        end = RunEnd(barrels=2, **kw)
        end.on_plan(t0=10.0, makespan=10.0)
        line = end.on_state("done", 40.0)
        assert (line is None) if kw.get("idle") else ("running on until Ctrl-C" in line)
        assert end.end() == runend.ABSOLUTE_LIMIT_S and not end.due(1000.0)
        assert end.why() == f"absolute limit {runend.ABSOLUTE_LIMIT_S:g} s reached"
    stay = RunEnd(barrels=2, duration=110.0, stay=True)
    assert "running on to 110 s" in stay.on_state("done", 60.0)
    assert stay.on_state("done", 60.5) is None        # the lead repeats its state: logged once
    assert stay.on_state("execute", 70.0) is None     # a second deployment (retrieval) ...
    assert stay.on_state("done", 100.0) is not None   # ... ending is logged again
    assert stay.end() == 110.0


def test_preflight_accepts_no_duration_and_refuses_a_bad_one(tmp_path):
    from rsbtools.runner import RunError, preflight

    from conftest import REPO
    text = (REPO / "scenarios" / "default.yaml").read_text()
    nodur = tmp_path / "nodur.yaml"
    nodur.write_text("\n".join(line for line in text.splitlines() if not line.startswith("duration:")) + "\n")
    assert preflight(str(nodur), str(tmp_path / "bag"), None, None).duration is None
    assert preflight(str(nodur), str(tmp_path / "bag"), None, 7.0).duration == 7.0
    assert preflight(str(REPO / "scenarios" / "default.yaml"), str(tmp_path / "bag"), None, None).duration == 20.0
    for bad in (0.0, -1.0, float("nan"), runend.ABSOLUTE_LIMIT_S + 1):
        with pytest.raises(RunError, match="--duration must be > 0 s"):
            preflight(str(nodur), str(tmp_path / "bag"), None, bad)
