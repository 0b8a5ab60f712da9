"""`rsb experiment` commands: figures and JSON beside the thesis values."""
from __future__ import annotations

import json

import pytest

from conftest import rsb


def test_rootlocus_experiment_json(tmp_path):
    out = tmp_path / "rl.json"
    proc = rsb("experiment", "rootlocus", "--json", out, check=True)
    assert "breakaway 1" in proc.stdout and "thesis" in proc.stdout
    data = json.loads(out.read_text())
    assert set(data) >= {"kp0_poles", "breakaways", "parameters"}
    assert len(data["kp0_poles"]) == 4 and all(len(z) == 2 for z in data["kp0_poles"])
    fast = sorted(z[0] for z in data["kp0_poles"])[:2]
    assert fast == pytest.approx([-46.8, -41.7], rel=0.05)
    assert [(b["kp"], b["s"]) for b in data["breakaways"]] == [pytest.approx((17.6, -21.0), rel=0.05),
                                                               pytest.approx((19.6, -23.5), rel=0.05)]
    assert data["parameters"]["mass_kg"] < 12.0 and data["parameters"]["wheel_radius_m"] == 0.1
    assert data["sampled_pid"]["per_second"]["translation"]["max_abs_z"] > 1.0         # the literal PID form
    assert data["sampled_pid"]["per_cycle"]["translation"]["max_abs_z"] < 1.0
    assert "per_second" in proc.stdout and "unstable" in proc.stdout


SIM_SCALE = 0.05     # the benchmark's sim seconds, scaled: not a timing test, and the full one takes minutes


def test_bench_sim_prints_figures_and_json(tmp_path, monkeypatch, capsys):
    """Not a timing test: the benchmark (in process, each simulator run SIM_SCALE as long) runs both simulators on
    every size and writes its JSON; our scan count is the LMS200's 37.5 Hz over the sim time."""
    import argparse

    from rsbtools import bench, bench_irsim
    ours, peer = bench.run_ours, bench_irsim.run_irsim
    monkeypatch.setattr(bench, "run_ours", lambda n, sim_seconds, **kw: ours(n, sim_seconds * SIM_SCALE, **kw))
    monkeypatch.setattr(bench_irsim, "run_irsim", lambda n, sim_seconds: peer(n, max(0.01, sim_seconds * SIM_SCALE)))
    out = tmp_path / "bench.json"
    assert bench.BENCHES["sim"](argparse.Namespace(json=str(out))) == 0
    stdout = capsys.readouterr().out
    assert "ir-sim" in stdout and "barrels" in stdout
    sizes = json.loads(out.read_text())["sizes"]
    assert [s["n"] for s in sizes] == [5, 20, 100]
    for s in sizes:
        assert s["rtf"] > 0 and s["peer_rtf"] > 0 and s["ratio"] == pytest.approx(s["rtf"] / s["peer_rtf"])
        sim_s = (20.0 if s["n"] <= 20 else 5.0) * SIM_SCALE
        assert abs(s["ours"]["scans"] - 37.5 * sim_s) <= 1      # the device rate


def test_cli_names_match_the_registries():
    from rsbtools import bench, cli, experiments
    assert set(cli.EXPERIMENT_NAMES) == set(experiments.EXPERIMENTS)
    assert set(cli.BENCH_NAMES) == set(bench.BENCHES)


def test_repeat_experiment_table_json_and_figures(tmp_path):
    """`rsb experiment repeat`: the side-by-side table with the thesis, the issue's JSON, the four PNGs per scheme."""
    out, report = tmp_path / "repeat.json", tmp_path / "report"
    proc = rsb("experiment", "repeat", "--runs", 20, "--json", out, "--report", report, check=True)
    assert "original" in proc.stdout and "tracking" in proc.stdout and "thesis" in proc.stdout
    assert "onboard error mean (cm)" in proc.stdout and "4.20" in proc.stdout
    doc = json.loads(out.read_text())
    assert doc["scheme"] == "revised" and doc["runs"] == 20
    for side in ("onboard", "external"):
        assert set(doc[side]) >= {"mean_m", "var_m2", "gamma_shape"} and 0.0 < doc[side]["mean_m"] < 0.5
    assert -1.0 <= doc["rho"] <= 1.0 and 0.0 <= doc["major_axis_deg"] < 180.0
    assert doc["final_heading_deg"] == pytest.approx(63.43, abs=0.01)
    assert set(doc["comparison"]) == {"original", "revised", "tracking"}
    assert doc["comparison"]["tracking"]["onboard"]["mean_m"] < doc["comparison"]["revised"]["onboard"]["mean_m"]
    for scheme in ("original", "revised", "tracking"):
        for name in (f"final_positions_{scheme}.png", f"error_magnitudes_{scheme}.png"):
            assert (report / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_response_experiment_one_scheme(tmp_path):
    out, report = tmp_path / "response.json", tmp_path / "report"
    proc = rsb("experiment", "response", "--scheme", "revised", "--json", out, "--report", report, check=True)
    doc = json.loads(out.read_text())
    assert list(doc["schemes"]) == ["revised"] and "revised" in proc.stdout
    assert doc["schemes"]["revised"]["final_error_external_m"] < 0.2
    assert (report / "revised" / "wheel_response.png").exists() and (report / "revised" / "paths.png").exists()


@pytest.mark.parametrize("args, text", [(["--runs", "1"], "--runs must be >= 2"),
                                        (["--scheme", "fancy"], "--scheme must be one of original, revised, tracking"),
                                        (["--time-law", "linear"],
                                         "--time-law: time law must be one of cubic, trapezoid, got 'linear'")])
def test_repeat_experiment_bad_input(tmp_path, args, text):
    proc = rsb("experiment", "repeat", *args, "--report", tmp_path / "r")
    assert proc.returncode == 1 and text in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "r").exists()                 # refused before anything is written


def test_odometry_calibration_rejects_a_bad_friction_bound():
    proc = rsb("experiment", "odometry", "--coulomb-max", "0.1")
    assert proc.returncode == 1 and "Coulomb friction's upper bound must be in (0.3, 10] N m" in proc.stderr
    assert "Traceback" not in proc.stderr
