"""The bounded teardown at a node's exit (ros_adapter._teardown_guard): a hang ends the process with the node's own
exit code after the limit, the stacks and the reason on stderr; a teardown in time is left alone."""
from __future__ import annotations

import subprocess
import sys
import time

SCRIPT = """
import sys, time
from rsb_common.ros_adapter import _teardown_guard
cancel = _teardown_guard("probe", {code}, limit={limit})
time.sleep({work})          # the teardown's work (a hang, when longer than the limit)
cancel()
print("finished", flush=True)
sys.exit(5)
"""


def _run(code, limit, work):
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", SCRIPT.format(code=code, limit=limit, work=work)],
                       capture_output=True, text=True, timeout=60)
    return p, time.monotonic() - t0


def test_a_hung_teardown_ends_the_process_with_its_code_and_says_why():
    p, took = _run(0, 0.5, 30.0)
    assert p.returncode == 0 and "finished" not in p.stdout
    assert "[probe] teardown hung for 0.5 s" in p.stderr
    assert "most recent call first" in p.stderr                   # faulthandler: the stacks of the hung threads
    assert took < 20.0


def test_a_teardown_in_time_is_left_alone():
    p, _ = _run(0, 5.0, 0.1)
    assert p.returncode == 5 and "finished" in p.stdout and "hung" not in p.stderr
