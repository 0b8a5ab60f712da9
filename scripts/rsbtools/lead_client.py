"""`rsb lead ACTION --domain-id D`: the operator's interface to a running lead_node.

deploy / retrieve / advance (--shifts K: a moving zone) send an rsb_msgs/Deploy goal to /lead/deploy and
show its feedback (one progress bar per barrel and the phase); Ctrl-C cancels the goal (a controlled stop:
run-enable off). The result's field figures are printed; the exit status is 0 only when the deployment
succeeded. stop / resume call the std_srvs/Trigger services, which act at once.
"""
from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

GOAL_TIMEOUT = 10.0       # s wall for the server to appear and to answer the goal request


def _fmt_m(v: float) -> str:
    return "-" if math.isnan(v) else f"{v * 100:.1f} cm"


class ProgressDisplay:
    """tqdm bars, one per barrel (share of its planned motion) and a status line with the phase; plain lines
    when the output is not a terminal."""

    def __init__(self, stream=sys.stdout):
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.bars = {}
        self.status = None
        self.last_line = None

    def update(self, fb, phase_name) -> None:
        phase = phase_name(fb.phase)
        head = f"{phase}" + (f" ({fb.reason})" if fb.reason else "") + f", {fb.elapsed:.1f} s" + (
            f", makespan {fb.makespan:.0f} s" if fb.makespan > 0 else "")
        if not self.tty:
            line = head + "; " + ", ".join(f"{b.barrel_id}: {b.progress * 100:.0f} %" + (
                "" if math.isnan(b.deviation) else f" dev {_fmt_m(b.deviation)}") for b in fb.barrels)
            if line != self.last_line:
                print(line, file=self.stream, flush=True)
                self.last_line = line
            return
        from tqdm import tqdm
        if self.status is None:
            self.status = tqdm(total=0, bar_format="{desc}", position=0, file=self.stream)
        self.status.set_description_str(head)
        for k, b in enumerate(fb.barrels):
            bar = self.bars.get(b.barrel_id)
            if bar is None:
                bar = self.bars[b.barrel_id] = tqdm(total=100, position=k + 1, desc=f"barrel {b.barrel_id}",
                                                    bar_format="{desc} |{bar}| {n:.0f} %{postfix}",
                                                    file=self.stream)
            bar.n = round(b.progress * 100)
            bar.set_postfix_str("" if math.isnan(b.deviation) else f"deviation {_fmt_m(b.deviation)}", refresh=False)
            bar.refresh()

    def close(self) -> None:
        for bar in [self.status, *self.bars.values()]:
            if bar is not None:
                bar.close()


def format_result(res, phase_name) -> str:
    rows = [f"result:          {phase_name(res.phase)}" + (f" ({res.reason})" if res.reason else ""),
            f"duration:        {res.duration:.1f} s (makespan {res.makespan:.0f} s)",
            f"max deviation:   {_fmt_m(res.max_deviation)}",
            f"max final error: {_fmt_m(res.max_final_error)}"]
    rows += [f"  barrel {i}: final error {_fmt_m(e)}" for i, e in zip(res.barrel_ids, res.final_errors, strict=True)]
    return "\n".join(rows)


def _spin_until(node, fut, timeout=None, stop=None) -> bool:
    """Spin until `fut` is done, `timeout` s have passed, or (with a StopSignals) a signal was heard."""
    import time

    import rclpy
    end = None if timeout is None else time.monotonic() + timeout
    while not fut.done() and not (stop is not None and stop.heard):
        if end is not None and time.monotonic() > end:
            break
        rclpy.spin_once(node, timeout_sec=0.1)
    return fut.done()


def run_goal(node, kind: int, display, out=sys.stdout, err=sys.stderr, shifts: int = 0) -> int:
    """Send a Deploy goal, show its feedback until the result; Ctrl-C cancels it. Returns the exit status."""
    from rclpy.action import ActionClient

    from rsb_common import topics
    from rsb_lead.lead_interfaces import phase_name
    from rsb_msgs.action import Deploy

    client = ActionClient(node, Deploy, topics.LEAD_DEPLOY_ACTION)
    if not client.wait_for_server(timeout_sec=GOAL_TIMEOUT):
        print(f"rsb lead: error: no lead ({topics.LEAD_DEPLOY_ACTION} not available)", file=err)
        return 1
    sent = client.send_goal_async(Deploy.Goal(kind=kind, shifts=shifts), feedback_callback=lambda m: display.update(m.feedback,
                                                                                                      phase_name))
    if not _spin_until(node, sent, GOAL_TIMEOUT):
        print(f"rsb lead: error: the lead did not answer the goal within {GOAL_TIMEOUT:.0f} s", file=err)
        return 1
    handle = sent.result()
    if not handle.accepted:
        print("rsb lead: error: goal rejected (a deployment is in progress, or the goal is malformed)", file=err)
        return 1
    result = handle.get_result_async()
    from rsb_common.ros_adapter import StopSignals
    # Ctrl-C only sets a flag, read between callbacks: raised inside rclpy's C take it would come out as a
    # RuntimeError instead of a KeyboardInterrupt, and the goal would go on without a cancel.
    with StopSignals() as stop:
        _spin_until(node, result, stop=stop)
    if stop.heard:
        display.close()
        print("rsb lead: cancelling the goal (controlled stop: run-enable off)", file=err)
        cancel = handle.cancel_goal_async()
        _spin_until(node, cancel, GOAL_TIMEOUT)
        _spin_until(node, result, 30.0)
    display.close()
    if not result.done():
        print("rsb lead: error: no result from the lead", file=err)
        return 1
    res = result.result().result
    print(format_result(res, phase_name), file=out)
    return 0 if res.success else 1


def call_trigger(node, service: str, out=sys.stdout, err=sys.stderr) -> int:
    from std_srvs.srv import Trigger

    client = node.create_client(Trigger, service)
    if not client.wait_for_service(timeout_sec=GOAL_TIMEOUT):
        print(f"rsb lead: error: no lead ({service} not available)", file=err)
        return 1
    fut = client.call_async(Trigger.Request())
    if not _spin_until(node, fut, GOAL_TIMEOUT) or fut.result() is None:
        print(f"rsb lead: error: no answer within {GOAL_TIMEOUT:.0f} s", file=err)
        return 1
    res = fut.result()
    print(f"{service}: {res.message}", file=out)
    return 0 if res.success else 1


def main_lead(args) -> int:
    from . import rosenv
    rosenv.enter(Path(tempfile.mkdtemp(prefix="rsb-lead-")), args.domain_id)    # loopback profile, this domain
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rsb_common import topics
    from rsb_msgs.action import Deploy

    rclpy.init(domain_id=args.domain_id, signal_handler_options=SignalHandlerOptions.NO)   # Ctrl-C: cancel the goal
    node = rclpy.create_node("rsb_operator")
    try:
        if args.action in ("deploy", "retrieve", "advance"):
            kind = {"deploy": Deploy.Goal.KIND_DEPLOY, "retrieve": Deploy.Goal.KIND_RETRIEVE,
                    "advance": Deploy.Goal.KIND_ADVANCE}[args.action]
            return run_goal(node, kind, ProgressDisplay(), shifts=args.shifts if args.action == "advance" else 0)
        return call_trigger(node, topics.LEAD_STOP_SERVICE if args.action == "stop" else topics.LEAD_RESUME_SERVICE)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
