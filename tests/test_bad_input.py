"""Bad input: `rsb run` refuses with one clear line before starting anything; nodes refuse invalid parameters."""
from __future__ import annotations

import subprocess

import pytest

from rsbtools import paths

from conftest import REPO, rsb

GOOD = REPO / "scenarios" / "default.yaml"


def _refused(tmp_path, scenario, *extra, bag=None, capsys=None):
    """`rsb run` with these arguments, in process (the same parser and main_run as scripts/rsb): exit 1 with one line."""
    from rsbtools import cli, runner
    bag = bag or tmp_path / "bag"
    args = cli._parser().parse_args(["run", str(scenario), "--bag", str(bag), "--duration", "1", *map(str, extra)])
    assert runner.main_run(args) == 1
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert not (bag.parent / f"{bag.name}.logs").exists(), "a process was started"
    assert "[rsb run] domain" not in out
    return lines[0]


def test_missing_scenario_through_the_cli(tmp_path):
    bag = tmp_path / "bag"
    proc = rsb("run", tmp_path / "nope.yaml", "--bag", bag, "--duration", 1, timeout=60)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()] and "file not found" in proc.stderr
    assert not (tmp_path / "bag.logs").exists() and "[rsb run] domain" not in proc.stdout


def test_missing_scenario(tmp_path, capsys):
    assert "file not found" in _refused(tmp_path, tmp_path / "nope.yaml", capsys=capsys)


def test_malformed_scenario(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text("name: x\nseed: [1,\n")
    assert "invalid YAML" in _refused(tmp_path, f, capsys=capsys)


def test_unknown_key(tmp_path, capsys):
    f = tmp_path / "extra.yaml"
    f.write_text(GOOD.read_text() + "\nspeed_limit: 3\n")
    assert "speed_limit: unknown key" in _refused(tmp_path, f, capsys=capsys)


@pytest.mark.parametrize("n,text", [(-2, "--barrels must be >= 1, got -2"), (0, "--barrels must be >= 1"),
                                    (99, "--barrels")])
def test_bad_barrel_count(tmp_path, capsys, n, text):
    assert text in _refused(tmp_path, GOOD, "--barrels", n, capsys=capsys)


def test_unwritable_bag_path(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert "cannot create it" in _refused(tmp_path, GOOD, bag=blocker / "bag", capsys=capsys)


def test_existing_bag_path(tmp_path, capsys):
    (tmp_path / "bag").mkdir()
    assert "already exists" in _refused(tmp_path, GOOD, capsys=capsys)


def test_bag_path_read_as_ros1(tmp_path, capsys):
    """rosbags opens a path ending in .bag as a ROS 1 bag file, so the run's own summary could not read it."""
    assert "read as a ROS 1 bag file" in _refused(tmp_path, GOOD, bag=tmp_path / "run.bag", capsys=capsys)
    assert not (tmp_path / "run.bag").exists()


def test_bad_duration(tmp_path, capsys):
    from rsbtools import cli, runner
    args = cli._parser().parse_args(["run", str(GOOD), "--bag", str(tmp_path / "bag"), "--duration", "-1"])
    assert runner.main_run(args) == 1
    assert "--duration must be > 0" in capsys.readouterr().err


def test_drive_without_a_lead_block_is_refused(tmp_path, capsys):
    line = _refused(tmp_path, GOOD, "--drive", capsys=capsys)
    assert "--drive" in line and "no lead block" in line, line


def test_missing_dds_profile_refused(tmp_path, capsys, monkeypatch):
    from rsbtools import cli, runner
    monkeypatch.setenv("RSB_DDS_PROFILE", str(tmp_path / "missing.xml"))
    args = cli._parser().parse_args(["run", str(GOOD), "--bag", str(tmp_path / "bag")])
    assert runner.main_run(args) == 1
    err = capsys.readouterr().err
    assert "missing" in err and "refusing" in err
    assert not (tmp_path / "bag.logs").exists()


def _node(tmp_path, ros_domain, exe, *params):
    from rsbtools import rosenv
    env = rosenv.ros_env(tmp_path, ros_domain)
    args = [str(paths.VENV / "bin" / exe), "--ros-args"] + [a for p in params for a in ("-p", p)]
    return subprocess.run(args, env=env, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("exe,params,text", [
    ("barrel_node", ["barrel_id:=0"], "barrel_id must be in 1..65535, got 0"),
    ("barrel_node", ["barrel_id:=70000"], "barrel_id must be in 1..65535, got 70000"),
    ("barrel_node", ["barrel_id:=abc"], "barrel_id"),
    ("barrel_node", ["barrel_id:=1", "control_period:=-0.05"], "control_period must be a finite number > 0"),
    ("barrel_node", ["barrel_id:=1", "scheme:=fancy"], "scheme must be one of original, revised, tracking"),
    ("sim_node", [], "scenario: a scenario YAML path is required"),
    ("sim_node", [f"scenario:={GOOD}", "real_time_factor:=-1.0"], "real_time_factor must be >= 0"),
    ("lead_node", ["scenario:=/nonexistent.yaml"], "file not found"),
    ("lead_node", [f"scenario:={GOOD}", "time_law:=quintic"], "time law must be one of cubic, trapezoid, got 'quintic'"),
    ("lead_node", [f"scenario:={GOOD}", "planner_mode:=fast"],
     "planner_mode must be one of prioritized, exhaustive, got 'fast'"),
    ("lead_node", [f"scenario:={GOOD}", "lead_mode:=fly"], "lead_mode must be one of stop, drive, got 'fly'"),
    ("barrel_fleet", ["barrel_ids:=[1,2,1]"], "barrel_ids has duplicates: [1, 2, 1]"),
    ("barrel_fleet", ["barrel_ids:=[3,0]"], "barrel_id must be in 1..65535, got 0"),
])
def test_node_refuses_invalid_parameter(tmp_path, ros_domain, exe, params, text):
    proc = _node(tmp_path, ros_domain, exe, *params)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert text in proc.stdout + proc.stderr
    assert "invalid parameter" in proc.stdout + proc.stderr
