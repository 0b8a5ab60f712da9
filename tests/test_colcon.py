"""The ROS user's path (docs/colcon.md): `colcon build` and `colcon test` of the packages in a scratch workspace,
then sim_node and lead_node as colcon installed them join a graph on the loopback profile and a leased domain."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from rsbtools import paths, rosenv
from rsbtools.procs import Child, stop_all

from conftest import REPO

pytestmark = pytest.mark.graph

PACKAGES = sorted(p.parent.name for p in (REPO / "src").glob("*/package.xml"))
TESTED = sorted(p.parent.name for p in (REPO / "src").glob("*/test") if any(p.glob("test_*.py")))
BUILD_TIMEOUT = 1800.0   # s wall: the rosidl build of rsb_msgs dominates; it takes minutes on a loaded 2-core machine
GRAPH_TIMEOUT = 120.0    # s wall, for the first messages of both nodes


def _colcon_env(ws: Path) -> dict:
    """What a new user sets before `colcon`: the venv's ROS wheels as the underlay, no PYTHONPATH, own colcon home."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    env.update(AMENT_PREFIX_PATH=str(paths.VENV), CMAKE_PREFIX_PATH=str(paths.VENV),
               PATH=f"{paths.VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}",
               COLCON_HOME=str(ws / ".colcon"))     # no defaults.yaml or mixins of the user's ~/.colcon
    return env


def _colcon(ws: Path, *args, timeout=BUILD_TIMEOUT) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    proc = subprocess.run([str(paths.VENV / "bin" / "colcon"), *args], cwd=ws, env=_colcon_env(ws),
                          capture_output=True, text=True, timeout=timeout)
    return proc, time.monotonic() - t0


def _repo_entries() -> set:
    """What a colcon run pointed at the repository would leave there: build/install/log folders and egg-info."""
    found = {p for p in (REPO / "install", REPO / "log", REPO / "COLCON_IGNORE") if p.exists()}
    found |= set((REPO / "build").glob("*")) if (REPO / "build").is_dir() else set()
    for pkg in (REPO / "src").iterdir():
        found |= {p for p in pkg.glob("*") if p.name in ("build", "install", "log") or p.name.endswith(".egg-info")}
    return found


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A scratch workspace holding the repository as a user clones it into ws/src/, built by `colcon build`."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    clone = ws / "src" / "rsb"
    for part in ("src", "scenarios"):
        shutil.copytree(REPO / part, clone / part,
                        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", ".pytest_cache"))
    before = _repo_entries()
    proc, wall = _colcon(ws, "build", "--event-handlers", "console_cohesion+")
    print(f"colcon build: {wall:.1f} s wall")
    assert proc.returncode == 0, f"colcon build failed\n{proc.stdout[-4000:]}\n{proc.stderr[-3000:]}"
    assert _repo_entries() == before, "colcon build wrote into the repository"
    return ws


def test_colcon_build_installs_every_package(workspace):
    install = workspace / "install"
    assert sorted(p.name for p in install.iterdir() if p.is_dir()) == PACKAGES
    for pkg, exe in (("rsb_sim", "sim_node"), ("rsb_lead", "lead_node"), ("rsb_barrel", "barrel_node")):
        path = install / pkg / "lib" / pkg / exe               # where `ros2 run` looks
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (install / "rsb_experiments" / "share" / "rsb_experiments" / "launch" / "team.launch.py").is_file()
    assert (install / "rsb_sim" / "share" / "rsb_sim" / "config" / "sim.yaml").is_file()
    assert {d.name for d in workspace.iterdir()} >= {"build", "install", "log"}


def _collected_per_package() -> dict:
    """How many tests pytest collects in each src/<pkg>/test/ of the repository."""
    proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                           *(f"src/{p}/test" for p in TESTED)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:]
    counts = dict.fromkeys(TESTED, 0)
    for line in proc.stdout.splitlines():
        if "::" in line:
            counts[line.split("/")[1]] += 1
    return counts


def test_colcon_test_runs_each_packages_unit_tests(workspace):
    proc, wall = _colcon(workspace, "test", "--event-handlers", "console_cohesion+")
    print(f"colcon test: {wall:.1f} s wall")
    assert proc.returncode == 0, f"colcon test failed\n{proc.stdout[-4000:]}\n{proc.stderr[-3000:]}"
    result, _ = _colcon(workspace, "test-result", "--verbose", timeout=120)
    assert result.returncode == 0, result.stdout[-4000:]          # non-zero on any failure or error
    want = _collected_per_package()
    assert f"Summary: {sum(want.values())} tests, 0 errors, 0 failures, 0 skipped" in result.stdout, result.stdout
    for pkg in TESTED:
        xml = workspace / "build" / pkg / "pytest.xml"
        suite = ET.parse(xml).getroot()
        suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
        ran = {k: int(suite.get(k)) for k in ("tests", "failures", "errors", "skipped")}
        assert ran == {"tests": want[pkg], "failures": 0, "errors": 0, "skipped": 0}, (pkg, ran)
        assert want[pkg] > 0


def _installed_env(ws: Path, base: dict) -> dict:
    """`. install/setup.sh` (colcon's own, POSIX sh, no ROS install needed) on top of the run's ROS environment."""
    proc = subprocess.run(["sh", "-c", '. "$0/install/setup.sh" && env -0', str(ws)], env=base,
                          capture_output=True, text=True, check=True, timeout=60)
    return dict(kv.split("=", 1) for kv in proc.stdout.split("\0") if "=" in kv)


def test_installed_nodes_join_a_graph(workspace, tmp_path, ros_domain, rclpy_context):
    """sim_node and lead_node from install/ (their code and rsb_msgs' type support from the workspace, not the
    repository's venv) on default.yaml: an in-process node on the same domain receives /scan and /rsb/heartbeat."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import LaserScan

    from rsb_common import integrity, topics
    from rsb_common.ros_adapter import qos_profile
    from rsb_common.scenario import load_scenario
    from rsb_msgs.msg import Heartbeat

    install = workspace / "install"
    base = rosenv.ros_env(tmp_path, ros_domain)
    env = _installed_env(workspace, base)
    for k in ("ROS_DOMAIN_ID", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
              "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION"):
        assert env[k] == base[k], k                                  # still loopback-only, still our domain
    assert env["AMENT_PREFIX_PATH"].split(os.pathsep)[-1] == str(paths.VENV)
    where = subprocess.run([str(paths.VENV_PYTHON), "-c", "import rsb_common, rsb_lead, rsb_msgs, rsb_sim\n"
                            "for m in (rsb_common, rsb_lead, rsb_msgs, rsb_sim): print(m.__file__)"],
                           env=env, capture_output=True, text=True, check=True, timeout=60).stdout.split()
    assert all(Path(f).is_relative_to(install) for f in where), where

    scenario = workspace / "src" / "rsb" / "scenarios" / "default.yaml"
    n = len(load_scenario(scenario).barrel_ids())
    share = {p: install / p / "share" / p / "config" for p in ("rsb_sim", "rsb_lead")}
    key = integrity.new_key_file(tmp_path / "radio.key")
    commands = {
        "sim_node": [install / "rsb_sim" / "lib" / "rsb_sim" / "sim_node", "--ros-args",
                     "--params-file", share["rsb_sim"] / "sim.yaml",
                     "-p", f"scenario:={scenario}", "-p", f"barrel_count:={n}"],
        "lead_node": [install / "rsb_lead" / "lib" / "rsb_lead" / "lead_node", "--ros-args",
                      "--params-file", share["rsb_lead"] / "lead.yaml",
                      "-p", f"scenario:={scenario}", "-p", f"barrel_count:={n}", "-p", "use_sim_time:=true",
                      "-p", "autostart:=false", "-p", f"key_file:={key}"],
    }
    node = rclpy.create_node("colcon_probe", context=rclpy_context)
    got = {topics.SCAN: 0, topics.HEARTBEAT: 0}

    def count(topic):
        def cb(_msg):
            got[topic] += 1
        return cb

    node.create_subscription(LaserScan, topics.SCAN, count(topics.SCAN), qos_profile("sensor"))
    node.create_subscription(Heartbeat, topics.HEARTBEAT, count(topics.HEARTBEAT), qos_profile("heartbeat"))
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    children = [Child(name, argv, env, tmp_path, echo=False) for name, argv in commands.items()]
    try:
        deadline = time.monotonic() + GRAPH_TIMEOUT
        while min(got.values()) < 5:
            ex.spin_once(timeout_sec=0.1)
            for c in children:
                assert c.alive, f"{c.name} exited with {c.poll()}:\n{c.tail()}"
            assert time.monotonic() < deadline, f"after {GRAPH_TIMEOUT:.0f} s only {got}:\n" + "\n".join(
                f"[{c.name}]\n{c.tail()}" for c in children)
        for c in children:      # the interfaces' C type support was loaded from the workspace's rsb_msgs
            maps = Path(f"/proc/{c.pid}/maps").read_text()
            assert str(install / "rsb_msgs" / "lib") in maps and str(paths.VENV / "lib" / "librsb_msgs") not in maps
    finally:
        ended = stop_all(children)
        ex.shutdown()
        node.destroy_node()
    assert all(how in ("SIGINT", "exited") for how in ended.values()), ended
