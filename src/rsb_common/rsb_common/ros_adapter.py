"""rclpy adapters shared by the nodes: QoS from the topic table, parameters, conversions, main loop.

The only module of rsb_common that imports rclpy.
"""
from __future__ import annotations

import signal

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .geometry import quaternion_from_yaw, yaw_from_quaternion
from .topics import QOS


def qos_profile(name: str, depth: int | None = None) -> QoSProfile:
    """QoSProfile for a QOS key of rsb_common.topics, optionally with another depth."""
    q = QOS[name]
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE if q["reliability"] == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if q["durability"] == "transient_local"
                    else DurabilityPolicy.VOLATILE),
        history=HistoryPolicy.KEEP_LAST,
        depth=depth or q["depth"],
    )


def declare_params(node, defaults: dict) -> dict:
    """Declare every parameter with its default (the default also fixes its type); return the values."""
    return {k: node.declare_parameter(k, v).value for k, v in defaults.items()}


def require_positive(params: dict, keys) -> None:
    """Every one of `keys` must be a finite number > 0, else ParameterInvalid naming it."""
    import math
    for k in keys:
        v = params[k]
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ParameterInvalid(f"{k} must be a finite number > 0, got {v!r}")


def scenario_from_params(params: dict):
    """The scenario named by the `scenario` parameter, cut to `barrel_count` barrels (0 = all)."""
    from .scenario import ScenarioError, load_scenario
    if not params["scenario"]:
        raise ParameterInvalid("scenario: a scenario YAML path is required")
    if params["barrel_count"] < 0:
        raise ParameterInvalid(f"barrel_count must be >= 0 (0 = all), got {params['barrel_count']}")
    try:
        scenario = load_scenario(params["scenario"])
        scenario = scenario.with_barrel_count(params["barrel_count"]) if params["barrel_count"] else scenario
    except ScenarioError as exc:
        raise ParameterInvalid(f"scenario: {exc}") from exc
    return scenario


def pose_to_msg(pose, msg):
    """Fill an rsb_msgs/PlanarPose from any (x, y, yaw) sequence."""
    msg.x, msg.y, msg.yaw = (float(v) for v in pose)
    return msg


def planar_to_pose(x: float, y: float, yaw: float):
    """geometry_msgs/Pose of a planar pose (z = 0, rotation about +z)."""
    from geometry_msgs.msg import Pose
    pose = Pose()
    pose.position.x, pose.position.y = float(x), float(y)
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_yaw(float(yaw))
    return pose


def pose_to_planar(pose) -> tuple[float, float, float]:
    """(x, y, yaw) of a geometry_msgs/Pose (the inverse of planar_to_pose)."""
    q = pose.orientation
    return float(pose.position.x), float(pose.position.y), yaw_from_quaternion(q.x, q.y, q.z, q.w)


PLANAR_AXES = (0, 1, 5)     # x, y and yaw in a ROS 6x6 (x, y, z, roll, pitch, yaw) row-major covariance


def planar_covariance(covariance36) -> list:
    """The 3x3 (x, y, yaw) block of a ROS 6x6 row-major covariance."""
    return [[float(covariance36[6 * r + k]) for k in PLANAR_AXES] for r in PLANAR_AXES]


def covariance36(planar, unestimated: float) -> list:
    """A ROS 6x6 row-major covariance from a 3x3 (x, y, yaw) one; z, roll and pitch get `unestimated` on the
    diagonal."""
    full = [0.0] * 36
    for r, rr in enumerate(PLANAR_AXES):
        for k, kk in enumerate(PLANAR_AXES):
            full[6 * rr + kk] = float(planar[r][k])
    for a in (2, 3, 4):
        full[7 * a] = float(unestimated)
    return full


class ParameterInvalid(Exception):
    """A node parameter is invalid: the node logs the reason and exits with status 2."""


class StopSignals:
    """While active, SIGINT and SIGTERM only record that a stop was asked for (read between callbacks).

    With rclpy's own handlers a signal raises KeyboardInterrupt wherever Python code runs. Landing in a
    message's __init__, which rclpy's take calls from C, it came out as "RuntimeError: Unable to convert call
    argument '0'" and the node died with exit 1; landing in a callback it cut the callback off halfway.
    Here a callback always finishes and the node is destroyed cleanly. A second signal acts at once with the
    default handling, so a node stuck in a callback can still be stopped. rclpy must be initialised with
    signal_handler_options=SignalHandlerOptions.NO. Main thread only.
    """

    def __init__(self):
        self.heard: list[int] = []
        self._previous = {}

    def _on_signal(self, signum, _frame):
        self.heard.append(signum)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def __enter__(self) -> "StopSignals":
        self._previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)


def spin_until_signalled(node, stop: StopSignals, period: float = 0.1, executor_class=None) -> None:
    """Spin `node` until `stop` has heard a signal or the node's context shuts down (on a SingleThreadedExecutor unless
    another executor class is given)."""
    from rclpy.executors import SingleThreadedExecutor

    executor = (executor_class or SingleThreadedExecutor)(context=node.context)
    executor.add_node(node)
    try:
        while not stop.heard and node.context.ok():
            executor.spin_once(timeout_sec=period)
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0)


FLUSH_TIMEOUT = 2.0   # s: the longest a stopping node waits for its reliable messages to be acknowledged


def flush_reliable(node, timeout: float = FLUSH_TIMEOUT) -> list[str]:
    """Wait until every reliable publisher's messages are acknowledged by its matched readers (at most `timeout` s in
    all): a message published just before a stop (an event, a last status) must not die with the process before a
    lost packet of it is repaired. Returns the topics still unacknowledged."""
    import time

    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    deadline, late = time.monotonic() + timeout, []
    for pub in list(node.publishers):
        if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            continue
        left = deadline - time.monotonic()
        if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            late.append(pub.topic_name)
    return late


TEARDOWN_LIMIT = 2.0  # s: the longest destroy_node and rclpy.try_shutdown may take at exit (they take 0.04-0.4 s)
TEARDOWN_KILL_AFTER = 1.0   # s past the limit: the kernel ends a teardown hung with the interpreter lock held
TEARDOWN_HUNG_RC = -14      # the return code of a node so ended (killed by its own SIGALRM), after its flush


NATIVE_STACKS_ENV = "RSB_TEARDOWN_NATIVE_STACKS"   # "1": a hung teardown also gets gdb's C stacks (rsb run sets it)
NATIVE_STACKS_LIMIT = 4.0   # s: the longest gdb may hold a hung process stopped


def _native_stacks_later(limit: float):
    """A watcher that, `limit` s from now, has gdb write this process's C stacks (every thread) to its stderr: where
    in rcl or Fast DDS a teardown hangs, which faulthandler's Python stacks do not show. None without gdb. The
    process is stopped while gdb reads it; its own SIGALRM ends it after gdb detaches."""
    import os
    import shutil
    import subprocess
    import sys
    gdb = shutil.which("gdb")
    if gdb is None:
        return None
    # at most NATIVE_STACKS_LIMIT: a supervisor's SIGKILL (rsb run: 8 s after its SIGINT) must not find it stopped
    script = (f'sleep {limit + 0.1:.3f}; exec timeout -s KILL {NATIVE_STACKS_LIMIT:g} {gdb} -p {os.getpid()} -batch -nx '
              f'-ex "thread apply all bt" </dev/null')
    return subprocess.Popen(["sh", "-c", script], stdout=sys.stderr, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _teardown_guard(name: str, code: int, limit: float = TEARDOWN_LIMIT):
    """Bound the DDS teardown at exit. destroy_node has hung now and then after the flush, inside rclpy's
    Node.destroy_when_not_in_use (rcl_node_fini), with the interpreter lock held, until the supervisor's signals made a
    finished run fail. After `limit` s, faulthandler (a C thread, which needs no interpreter lock) writes every
    thread's stack to stderr, the diagnosis. Then, if the interpreter is free, the process ends with `code`; if not,
    SIGALRM at its default action ends it TEARDOWN_KILL_AFTER later (TEARDOWN_HUNG_RC), which needs no lock either.
    Everything was flushed before. Returns a cancel() callable."""
    import faulthandler
    import os
    import signal
    import sys
    import threading

    def hung():
        print(f"[{name}] teardown hung for {limit:g} s in destroy_node or rclpy shutdown (stacks above); exiting "
              f"without it", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(code)
    faulthandler.dump_traceback_later(limit, exit=False, file=sys.stderr)
    native = _native_stacks_later(limit) if os.environ.get(NATIVE_STACKS_ENV) == "1" else None
    timer = threading.Timer(limit + 0.2, hung)
    timer.daemon = True
    timer.start()
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:                                   # signals are set from the main thread only
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.setitimer(signal.ITIMER_REAL, limit + TEARDOWN_KILL_AFTER)

    def cancel():
        if main_thread:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
        if native is not None:
            native.kill()
            native.wait()
        timer.cancel()
        faulthandler.cancel_dump_traceback_later()
    return cancel


def run_node(make_node, args=None, name: str = "rsb") -> int:
    """Standard main(): init, build the node, spin until SIGINT/SIGTERM, destroy it and shut down cleanly."""
    import sys

    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    # No rclpy signal handlers: spin_until_signalled turns the signals into a flag read between callbacks.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        with StopSignals() as stop:
            node = make_node()
            spin_until_signalled(node, stop)
    except (ParameterInvalid, InvalidParameterTypeException, InvalidParameterValueException) as exc:
        logger = node.get_logger() if node is not None else rclpy.logging.get_logger(name)
        logger.fatal(f"invalid parameter: {exc}")
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # a second signal while a callback was running
    finally:
        # Each shutdown step is timed on stderr (the run's log): a supervisor that escalates to SIGTERM after its
        # grace period then shows which step a node was still in.
        import time
        t0 = time.monotonic()
        print(f"[{name}] stopping", file=sys.stderr, flush=True)
        if node is not None:
            try:
                late = flush_reliable(node)
                if late:
                    print(f"[{name}] unacknowledged at exit after {FLUSH_TIMEOUT:g} s: {', '.join(late)}",
                          file=sys.stderr, flush=True)
            except Exception as exc:  # noqa: BLE001 - best effort at exit
                print(f"[{name}] flush at exit failed: {exc}", file=sys.stderr, flush=True)
            print(f"[{name}] flushed in {time.monotonic() - t0:.2f} s; destroying the node", file=sys.stderr, flush=True)
        cancel_guard = _teardown_guard(name, code)
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - best effort at exit
                pass
        t1 = time.monotonic()
        print(f"[{name}] node destroyed; shutting rclpy down", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        cancel_guard()
        print(f"[{name}] stopped: flushed and destroyed in {t1 - t0:.2f} s, rclpy shut down in {time.monotonic() - t1:.2f} s",
              file=sys.stderr, flush=True)
    sys.stdout.flush()
    return code


def log_at(logger, level: str, text: str) -> None:
    """Log at a level named by a string. rclpy refuses one call site with changing severities, so each level
    has its own call."""
    if level == "error":
        logger.error(text)
    elif level == "warn":
        logger.warning(text)
    elif level == "debug":
        logger.debug(text)
    else:
        logger.info(text)
