"""The run supervisor: stop escalation by PID, Ctrl-C, a crashing node; nothing is ever left running."""
from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from rsbtools.procs import Child, stop_all

from conftest import pids_alive
from runhelpers import start_run, wait_for_json, wait_for_sim_time

STUBBORN = ("import signal, time\n"
            "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "{term}\n"
            "print('ready', flush=True)\n"
            "time.sleep(60)\n")


def _child(tmp_path, name, code):
    c = Child(name, [sys.executable, "-c", code], dict(os.environ), tmp_path, echo=False)
    deadline = time.monotonic() + 10
    while "ready" not in c.log_path.read_text() and time.monotonic() < deadline:
        time.sleep(0.02)
    return c


def test_stop_escalates_sigint_sigterm_sigkill(tmp_path):
    polite = _child(tmp_path, "polite", "import time\nprint('ready', flush=True)\ntime.sleep(60)")
    term = _child(tmp_path, "term_only", STUBBORN.format(term=""))
    deaf = _child(tmp_path, "deaf", STUBBORN.format(term="signal.signal(signal.SIGTERM, signal.SIG_IGN)"))
    t0 = time.monotonic()
    ended = stop_all([polite, term, deaf], sigint_wait=0.5, sigterm_wait=0.5)
    assert ended == {"polite": "SIGINT", "term_only": "SIGTERM", "deaf": "SIGKILL"}
    assert deaf.proc.returncode == -signal.SIGKILL
    assert pids_alive([polite.pid, term.pid, deaf.pid]) == []
    assert time.monotonic() - t0 < 5.0


def test_children_hear_sigint_even_when_rsb_runs_with_it_ignored(tmp_path):
    """A shell starts background jobs (nohup, &) with SIGINT ignored; the children must still end on stop_all's SIGINT."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        polite = _child(tmp_path, "polite", "import time\nprint('ready', flush=True)\ntime.sleep(60)")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert stop_all([polite], sigint_wait=3.0, sigterm_wait=0.5) == {"polite": "SIGINT"}


def test_child_output_is_streamed_to_its_log(tmp_path):
    c = Child("talker", [sys.executable, "-c", "print('hello'); print('world')"], dict(os.environ), tmp_path,
              echo=False)
    c.proc.wait(timeout=10)
    assert c.tail() == "hello\nworld\n"


SIGNAL_NODES = Path(__file__).with_name("signal_nodes.py")


@pytest.mark.graph
def test_sigint_while_a_node_converts_messages_is_a_clean_stop(tmp_path, rclpy_context):
    """CI saw sim_node exit 1 on stop: with rclpy's own handlers SIGINT raised KeyboardInterrupt inside a
    message's __init__ called from rclpy's C take, which came out as RuntimeError "Unable to convert call
    argument '0'". With 3000-pose messages nearly every SIGINT lands there (8 of 8 crashed before the fix)."""
    import rclpy
    from geometry_msgs.msg import Pose, PoseArray
    from rclpy.serialization import serialize_message
    from signal_nodes import FLOOD_TOPIC

    node = rclpy.create_node("flooder", context=rclpy_context)
    pub = node.create_publisher(PoseArray, FLOOD_TOPIC, 10)
    raw = serialize_message(PoseArray(poses=[Pose() for _ in range(3000)]))  # published as is: cheap here
    try:
        for trial in range(3):
            c = Child(f"flooded_{trial}", [sys.executable, SIGNAL_NODES, "flooded"], dict(os.environ), tmp_path,
                      echo=False)
            deadline = time.monotonic() + 20
            while "receiving" not in c.log_path.read_text() and time.monotonic() < deadline:
                pub.publish(raw)
                time.sleep(0.005)
            assert "receiving" in c.log_path.read_text(), c.tail()
            for _ in range(40 + 20 * trial):  # keep it busy converting
                pub.publish(raw)
                time.sleep(0.005)
            c.proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + 10
            while c.poll() is None and time.monotonic() < deadline:
                pub.publish(raw)
                time.sleep(0.005)
            assert c.proc.wait(timeout=5) == 0, c.tail()
            log = c.tail(50)
            assert "destroyed after" in log and "Traceback" not in log, log
    finally:
        node.destroy_node()


@pytest.mark.graph
def test_second_signal_stops_a_node_stuck_in_a_callback(tmp_path, ros_domain):
    """The first SIGINT waits for the callback to finish; the supervisor's SIGTERM after it acts at once."""
    c = Child("stuck", [sys.executable, SIGNAL_NODES, "stuck"], dict(os.environ), tmp_path, echo=False)
    deadline = time.monotonic() + 20
    while "ready" not in c.log_path.read_text() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert "ready" in c.log_path.read_text(), c.tail()
    ended = stop_all([c], sigint_wait=1.0, sigterm_wait=3.0)
    assert ended == {"stuck": "SIGTERM"}
    assert c.proc.returncode == -signal.SIGTERM


def _start_and_wait_ready(tmp_path, *extra):
    bag = tmp_path / "bag"
    proc = start_run(bag, "--duration", 600, *extra)
    info = wait_for_json(tmp_path / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    for line in proc.stdout:        # the supervisor says when sim time has started
        if "starting sim time" in line:
            break
    return proc, bag, info


@pytest.mark.graph
def test_ctrl_c_stops_every_process_and_keeps_the_bag(tmp_path, ros_domain):   # ros_domain: loopback profile
    proc, bag, info = _start_and_wait_ready(tmp_path, "--barrels", 2)
    assert wait_for_sim_time(info["domain_id"], 1.0) is not None, "no sim time"    # the bag has content
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted by SIGINT" in err
    assert pids_alive(info["pids"].values()) == []
    with AnyReader([bag]) as reader:
        assert reader.message_count > 100
    assert "topics:" in out


@pytest.mark.graph
def test_crashed_node_stops_the_run(tmp_path):
    proc, bag, info = _start_and_wait_ready(tmp_path, "--barrels", 2)
    os.kill(info["pids"]["barrel_2"], signal.SIGKILL)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "barrel_2 exited with code -9" in err
    assert pids_alive(info["pids"].values()) == []


@pytest.mark.graph
@pytest.mark.parametrize("sig", [signal.SIGTERM])
def test_sigterm_to_supervisor_is_an_orderly_stop(tmp_path, sig):
    proc, bag, info = _start_and_wait_ready(tmp_path, "--barrels", 1)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted by SIGTERM" in err
    assert pids_alive(info["pids"].values()) == []
    assert (bag / "metadata.yaml").exists()


def test_session_cpu_counts_a_busy_child_and_its_own_child():
    """rsb run's CPU per process: a child's session, its helpers included (the lead's planner worker)."""
    import subprocess

    from rsbtools.procs import session_cpu_seconds
    busy = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.6: pass\ntime.sleep(30)"
    code = f"import subprocess, sys\nsubprocess.Popen([sys.executable, '-c', {busy!r}])\nexec({busy!r})"
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    try:
        deadline = time.monotonic() + 20
        cpu = 0.0
        while time.monotonic() < deadline and cpu < 1.1:
            time.sleep(0.2)
            cpu = session_cpu_seconds([proc.pid])[proc.pid]
        assert 1.1 <= cpu < 2.5, cpu          # 0.6 s each in the child and its child, and start-up
        assert session_cpu_seconds([proc.pid + 10**7]) == {proc.pid + 10**7: 0.0}
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
