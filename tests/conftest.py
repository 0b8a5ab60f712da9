"""Shared fixtures: the loopback DDS environment for in-process rclpy, and running scripts/rsb."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RSB = REPO / "scripts" / "rsb"
sys.path.insert(0, str(REPO / "scripts"))

from rsbtools import rosenv  # noqa: E402


@pytest.fixture(scope="session")
def ros_domain(tmp_path_factory):
    """A leased ROS_DOMAIN_ID with the loopback profile set for this test process (in-process rclpy)."""
    lease = rosenv.DomainLease()
    saved = dict(os.environ)
    rosenv.enter(tmp_path_factory.mktemp("ros"), lease.domain_id)
    yield lease.domain_id
    lease.release()
    os.environ.clear()
    os.environ.update(saved)


@pytest.fixture
def rclpy_context(ros_domain):
    """An initialized rclpy context on the test's private domain."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def rsb(*args, timeout=300, check=False, **kw) -> subprocess.CompletedProcess:
    """Run scripts/rsb with the test interpreter's environment; capture its output."""
    proc = subprocess.run([sys.executable, str(RSB), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO, **kw)
    if check and proc.returncode != 0:
        raise AssertionError(f"rsb {' '.join(map(str, args))} exited {proc.returncode}\n"
                             f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def pids_alive(pids) -> list[int]:
    return [p for p in pids if Path(f"/proc/{p}").exists() and
            "zombie" not in Path(f"/proc/{p}/status").read_text().lower()]


GRAPH_MARKERS = ("sim_node", "lead_node", "barrel_node", "barrel_fleet", "rsbtools.recorder", "radio_link",
                 "rsbtools.live", "multiprocessing.forkserver", "multiprocessing.spawn", "scripts/rsb")
LEAK_GRACE_S = 10.0


def _parent(pid: int) -> int:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return 0


def graph_processes() -> dict[int, str]:
    """Every live process of this checkout's product or test tools (its path in the command line, or a descendant of
    this pytest), not this pytest itself: pid -> command line. Another checkout's run on the machine is not ours."""
    me, found = os.getpid(), {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == me:
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
            zombie = "zombie" in (d / "status").read_text().lower()
        except OSError:
            continue
        if not cmd or zombie or not any(m in cmd for m in GRAPH_MARKERS):
            continue
        pid, ours = int(d.name), str(REPO) + "/" in cmd
        p = pid
        while not ours and p > 1:
            p = _parent(p)
            ours = p == me
        if ours:
            found[pid] = cmd
    return found


@pytest.fixture(scope="module", autouse=True)
def no_leftover_processes():
    """A test module leaves no process behind: a leftover node or worker would take CPU from every later test (a
    starved graph misses its heartbeat). Survivors after LEAK_GRACE_S are killed and named, and the module errors."""
    import signal
    import time
    before = set(graph_processes())
    yield
    deadline = time.monotonic() + LEAK_GRACE_S
    while True:
        left = {p: c for p, c in graph_processes().items() if p not in before}
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    for p in left:
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, "processes left behind (killed now): " + "; ".join(f"{p}: {c[:160]}" for p, c in left.items())
