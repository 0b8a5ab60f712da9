"""The workspace itself: idempotent set-up, rebuild triggers, package layout, README topic table, DDS profile."""
from __future__ import annotations

import py_compile
import shutil
import time
import xml.etree.ElementTree as ET

import pytest

from rsb_common import topics
from rsbtools import paths, rosenv, setup_env

from conftest import REPO, rsb


def test_setup_on_a_set_up_tree_returns_quickly():
    t0 = time.monotonic()
    proc = rsb("setup", timeout=120)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr
    assert "installing" not in proc.stdout and "built" not in proc.stdout, proc.stdout
    assert elapsed < 10.0, f"idempotent setup took {elapsed:.1f} s"


def test_stamp_matches_inputs():
    """What the installed venv was built from is exactly what the tree holds now."""
    assert setup_env._load_stamp() == setup_env.input_hashes()


def _fake_repo(tmp_path, monkeypatch):
    root = tmp_path / "repo"
    shutil.copytree(REPO / "src", root / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    shutil.copy(REPO / "requirements.txt", root / "requirements.txt")
    monkeypatch.setattr(paths, "REPO", root)
    monkeypatch.setattr(paths, "SRC", root / "src")
    monkeypatch.setattr(paths, "MSG_PACKAGE", root / "src" / "rsb_msgs")
    monkeypatch.setattr(paths, "REQUIREMENTS", root / "requirements.txt")
    return root


def test_msg_change_rebuilds_only_rsb_msgs(tmp_path, monkeypatch):
    root = _fake_repo(tmp_path, monkeypatch)
    before = setup_env.input_hashes()
    msg = root / "src" / "rsb_msgs" / "msg" / "Heartbeat.msg"
    msg.write_text(msg.read_text() + "uint8 extra\n")
    after = setup_env.input_hashes()
    changed = {k for k in before if before[k] != after[k]}
    assert changed == {"rsb_msgs"}


def test_pin_change_reinstalls_and_rebuilds(tmp_path, monkeypatch):
    root = _fake_repo(tmp_path, monkeypatch)
    before = setup_env.input_hashes()
    (root / "requirements.txt").write_text((root / "requirements.txt").read_text().replace("numpy==", "numpy>="))
    after = setup_env.input_hashes()
    assert {k for k in before if before[k] != after[k]} == {"requirements", "rsb_msgs"}


def test_entry_point_change_reinstalls_that_package(tmp_path, monkeypatch):
    root = _fake_repo(tmp_path, monkeypatch)
    before = setup_env.input_hashes()
    (root / "src" / "rsb_lead" / "config" / "lead.yaml").write_text("lead_node: {}\n")
    (root / "src" / "rsb_lead" / "rsb_lead" / "lead_node.py").write_text("# code edits need no reinstall\n")
    after = setup_env.input_hashes()
    assert {k for k in before if before[k] != after[k]} == {"pkg:rsb_lead"}


def test_cmake_exports_point_at_real_dirs():
    """The /opt/python include dirs of the wheels' CMake exports were rewritten inside the venv."""
    offenders = [f for f in (paths.VENV / "share").glob("*/cmake/*.cmake") if "/opt/python/cp311" in f.read_text()]
    assert offenders == []


@pytest.mark.parametrize("pkg", ["rsb_sim", "rsb_lead", "rsb_barrel"])
def test_ament_python_layout(pkg):
    root = REPO / "src" / pkg
    for f in ("package.xml", "setup.py", "setup.cfg", f"resource/{pkg}", f"{pkg}/__init__.py"):
        assert (root / f).exists(), f
    assert ET.parse(root / "package.xml").getroot().get("format") == "3"
    assert list((root / "launch").glob("*.launch.py")) and list((root / "config").glob("*.yaml"))
    for launch in (root / "launch").glob("*.launch.py"):
        py_compile.compile(str(launch), doraise=True)
    assert f"lib/{pkg}" in (root / "setup.cfg").read_text()      # where ros2 run looks
    assert (paths.VENV / "bin" / {"rsb_sim": "sim_node", "rsb_lead": "lead_node",
                                  "rsb_barrel": "barrel_node"}[pkg]).exists()


def test_team_launch_file_sits_above_the_nodes_it_starts():
    """The whole simulated team's launch file starts sim, lead and barrels, so it belongs to rsb_experiments."""
    launch = REPO / "src" / "rsb_experiments" / "launch" / "team.launch.py"
    py_compile.compile(str(launch), doraise=True)
    assert not list((REPO / "src" / "rsb_lead" / "launch").glob("team*"))


def test_documented_topic_table_is_the_code_table():
    """docs/interfaces.md carries the table rsb_common.topics generates, unchanged."""
    doc = (REPO / "docs" / "interfaces.md").read_text()
    assert topics.markdown_table() in doc
    assert topics.markdown_table(moving_lead_only=True) in doc


def test_dds_profile_is_loopback_only():
    ns = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
    root = ET.parse(rosenv.dds_profile()).getroot()
    participant = next(p for p in root.iter(ns + "participant") if p.get("is_default_profile") == "true")
    assert participant.find(f"{ns}rtps/{ns}useBuiltinTransports").text == "false"
    addresses = [a.text for a in root.iter(ns + "address")]
    assert addresses and set(addresses) == {"127.0.0.1"}
    kinds = {d.find(ns + "type").text for d in root.iter(ns + "transport_descriptor")}
    assert kinds == {"SHM", "UDPv4"}


def test_child_env_never_widens_transports(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT")
    env = rosenv.ros_env(tmp_path, 42)
    assert "ROS_LOCALHOST_ONLY" not in env and "FASTDDS_BUILTIN_TRANSPORTS" not in env
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(paths.DDS_PROFILE)
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_LOG_DIR"].startswith(str(tmp_path))


def test_domain_leases_are_exclusive():
    a = rosenv.DomainLease()
    try:
        with pytest.raises(rosenv.EnvError, match="no free ROS_DOMAIN_ID"):
            rosenv.DomainLease(a.domain_id)
        b = rosenv.DomainLease()
        assert b.domain_id != a.domain_id
        b.release()
    finally:
        a.release()
    rosenv.DomainLease(a.domain_id).release()     # freed with its holder


@pytest.mark.parametrize("pkg", ["rsb_common", "rsb_sim", "rsb_lead", "rsb_barrel"])
def test_colcon_test_finds_the_unit_tests(pkg):
    """`colcon test` runs pytest on an ament_python package only when setup.py names pytest as a test extra;
    rosdep installs it from package.xml's test_depend; the tests are in test/, which pytest.ini's testpaths cover."""
    import ast
    import configparser

    root = REPO / "src" / pkg
    call = next(n for n in ast.walk(ast.parse((root / "setup.py").read_text()))
                if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup")
    extras = next(ast.literal_eval(k.value) for k in call.keywords if k.arg == "extras_require")
    assert "pytest" in extras["test"]
    assert "python3-pytest" in {d.text for d in ET.parse(root / "package.xml").getroot().iter("test_depend")}
    assert list((root / "test").glob("test_*.py"))
    ini = configparser.ConfigParser()
    ini.read(REPO / "pytest.ini")
    assert any(root / "test" in REPO.glob(tp) for tp in ini["pytest"]["testpaths"].split()), "not in testpaths"
