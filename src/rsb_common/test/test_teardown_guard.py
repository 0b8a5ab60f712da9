"""The bounded teardown at a node's exit (ros_adapter._teardown_guard): a hang ends the process with the node's own
exit code after the limit, the stacks and the reason on stderr; a hang that holds the interpreter lock (as rclpy's
destroy_when_not_in_use did) is ended by the kernel; a teardown in time is left alone."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import pytest

SCRIPT = """
import ctypes, sys, time
from rsb_common.ros_adapter import _teardown_guard
cancel = _teardown_guard("probe", {code}, limit={limit})
if {hold_gil}:              # a C call that keeps the interpreter lock (ctypes.PyDLL does not release it)
    ctypes.PyDLL(None).sleep({work})
else:
    time.sleep({work})      # the teardown's work (a hang, when longer than the limit)
cancel()
print("finished", flush=True)
sys.exit(5)
"""


def _run(code, limit, work, hold_gil=False, env=None):
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", SCRIPT.format(code=code, limit=limit, work=work, hold_gil=hold_gil)],
                       env=env,
                       capture_output=True, text=True, timeout=60)
    return p, time.monotonic() - t0


def test_a_hung_teardown_ends_the_process_with_its_code_and_says_why():
    p, took = _run(0, 0.5, 30.0)
    assert p.returncode == 0 and "finished" not in p.stdout
    assert "[probe] teardown hung for 0.5 s" in p.stderr
    assert "most recent call first" in p.stderr                   # faulthandler: the stacks of the hung threads
    assert took < 20.0


def test_a_hang_holding_the_interpreter_lock_is_ended_by_the_kernel_with_the_stacks_written():
    from rsb_common.ros_adapter import TEARDOWN_HUNG_RC, TEARDOWN_KILL_AFTER
    p, took = _run(0, 0.5, 30, hold_gil=True)
    assert p.returncode == TEARDOWN_HUNG_RC and "finished" not in p.stdout, (p.returncode, p.stderr)
    assert "most recent call first" in p.stderr and "hung for" not in p.stderr    # the Python timer never ran
    assert took < 0.5 + TEARDOWN_KILL_AFTER + 10.0


@pytest.mark.skipif(shutil.which("gdb") is None, reason="needs gdb")
def test_with_native_stacks_asked_for_gdb_writes_the_c_stacks_of_the_hang():
    from rsb_common.ros_adapter import NATIVE_STACKS_ENV, TEARDOWN_HUNG_RC
    p, _ = _run(0, 0.5, 30, hold_gil=True, env={**os.environ, NATIVE_STACKS_ENV: "1"})
    assert p.returncode == TEARDOWN_HUNG_RC, p.stderr
    assert "sleep" in p.stderr and "#1 " in p.stderr, p.stderr[-3000:]      # the C frames: libc's sleep, called


def test_a_teardown_in_time_is_left_alone():
    for hold_gil in (False, True):
        p, _ = _run(0, 5.0, 1, hold_gil)
        assert p.returncode == 5 and "finished" in p.stdout and "hung" not in p.stderr
