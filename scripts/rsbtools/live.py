"""Live view bridge: raw subscriptions to a run's topics, served on a Foxglove WebSocket (foxglove-sdk) with the bags' ros2msg schemas and CDR.

Run as `python -m rsbtools.live --scenario S [--barrels N] [--no-radio-model] [--port P]` (`rsb run --live`)
or `--bag BAG --scenario S` (`rsb play BAG --live`: the bag's topics). It binds 127.0.0.1 only and prints
`live view: ws://127.0.0.1:P`. A viewer never slows the graph: the bridge is niced, it reads a topic only while
some client watches it (as foxglove_bridge does), its readers are best effort and shallow (latched topics stay
reliable and transient local, so a late viewer gets the plan and the scene), and the SDK keeps a bounded
backlog per client (BACKLOG, the oldest dropped when a client falls behind; counted in /diagnostics,
"live_view", 1 Hz). The laser's map pose goes out as a foxglove.FrameTransforms on /tf: for a fixed laser map ->
laser; for a lead that drives (the scenario's lead block) map -> lead/base_link from the lead vehicle's true pose
(/sim/lead/ground_truth, the pose the simulator casts the scan from) and lead/base_link -> laser from its mount.
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
import threading
from pathlib import Path

import foxglove
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from foxglove.channels import FrameTransformsChannel
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Vector3
from foxglove.websocket import ServerListener
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from rsb_common import topics
from rsb_common.geometry import quaternion_from_yaw
from rsb_common.ros_adapter import StopSignals, pose_to_planar, qos_profile, spin_until_signalled
from rsb_common.scenario import load_scenario

from .bag import typestore
from .msgtypes import message_class

NODE_NAME = "rsb_live_view"
URL_FILE = "live_view.url"   # in the run's log folder: written once the server listens
DEFAULT_PORT = 8765          # Foxglove's default WebSocket port
BACKLOG = 1024               # messages the SDK buffers per client before it drops that client's oldest
TF_PERIOD = 1.0              # s wall: the laser's transform again, for viewers that joined since
DIAG_PERIOD = 1.0            # s wall
STOP_TIMEOUT = 2.0           # s wall the server's stop may wait for its clients
NICE = 10                    # the bridge's niceness: below every node of the graph
RESUBSCRIBE_PERIOD = 0.2     # s wall: how soon a client's subscription gets its ROS reader


class _BacklogCounter(logging.Handler):
    """Counts the SDK's "outbox for client ... full" notes (it drops that client's oldest messages then; the
    note is throttled, so this counts overflow episodes, not messages)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.count = 0

    def emit(self, record) -> None:
        if "outbox for client" in record.getMessage():
            self.count += 1


def ros2msg_schema(ts, type_name: str) -> foxglove.Schema:
    """The type's .msg text with its dependencies, as rosbags writes it into an MCAP bag's schema."""
    text, _ = ts.generate_msgdef(type_name, ros_version=2)
    return foxglove.Schema(name=type_name, encoding="ros2msg", data=text.encode())


def reader_qos(qos_key: str):
    """Latched topics as published (a late viewer gets the last one); every other topic best effort and shallow."""
    return qos_profile(qos_key) if topics.QOS[qos_key]["durability"] == "transient_local" else \
        qos_profile("sensor", depth=10)


class _Interest(ServerListener):
    """Counts the clients subscribed to each topic (the SDK calls it from its own threads; the node polls it)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.clients = {}

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.clients[channel.topic] = self.clients.get(channel.topic, 0) + 1

    def on_unsubscribe(self, client, channel) -> None:
        with self.lock:
            self.clients[channel.topic] = max(0, self.clients.get(channel.topic, 0) - 1)

    def wanted(self) -> set:
        with self.lock:
            return {t for t, n in self.clients.items() if n > 0}


def _transform(parent: str, child: str, pose) -> FrameTransform:
    qx, qy, qz, qw = quaternion_from_yaw(pose[2])
    return FrameTransform(parent_frame_id=parent, child_frame_id=child,
                          translation=Vector3(x=float(pose[0]), y=float(pose[1]), z=0.0),
                          rotation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def lead_frames(vehicle_pose, mount) -> list:
    """(parent, child, planar pose): map -> lead/base_link (the vehicle's pose), lead/base_link -> laser (its mount)."""
    return [(topics.MAP_FRAME, topics.LEAD_FRAME, tuple(vehicle_pose)),
            (topics.LEAD_FRAME, topics.LASER_FRAME, tuple(mount))]


def _transforms(frames) -> FrameTransforms:
    return FrameTransforms(transforms=[_transform(*f) for f in frames])


class LiveView(Node):
    def __init__(self, table: list[tuple[str, str, str]], laser_pose, port: int, lead=None):
        """lead: the scenario's LeadSpec (a laser that rides on the lead), or None (it stands at laser_pose)."""
        super().__init__(NODE_NAME, parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.backlog = _BacklogCounter()
        logging.getLogger("foxglove").addHandler(self.backlog)
        logging.getLogger("foxglove").setLevel(logging.INFO)
        self.table = {name: (type_name, qos_key) for name, type_name, qos_key in table}
        self.interest = _Interest()
        self.server = foxglove.start_server(name="rsb", host="127.0.0.1", port=port, message_backlog_size=BACKLOG,
                                            server_listener=self.interest)
        self.port = self.server.port
        ts = typestore()
        self.received = dict.fromkeys(self.table, 0)
        self.channels = {name: foxglove.Channel(name, schema=ros2msg_schema(ts, type_name), message_encoding="cdr")
                         for name, (type_name, _) in self.table.items()}
        self.subs = {}                 # topic -> raw subscription, only while a client is subscribed to it
        self.tf = FrameTransformsChannel("/tf")
        if lead is None:
            self.laser_tf = FrameTransforms(transforms=[_transform(topics.MAP_FRAME, topics.LASER_FRAME, laser_pose)])
        else:                           # where the lead starts, until the simulator's first pose of it
            self.mount = tuple(lead.laser_mount)
            self.laser_tf = _transforms(lead_frames(lead.start_pose, self.mount))
            self.lead_sub = self.create_subscription(Odometry, topics.SIM_LEAD_TRUTH, self._on_lead,
                                                     reader_qos("reliable"))
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos_profile("reliable"))
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(TF_PERIOD, self._log_tf, clock=wall)
        self.create_timer(DIAG_PERIOD, self._diagnostics, clock=wall)
        self.create_timer(RESUBSCRIBE_PERIOD, self._resubscribe, clock=wall)
        self._log_tf()

    def _resubscribe(self) -> None:
        """On the executor, every RESUBSCRIBE_PERIOD: a raw reader for each topic some client watches, none for the others (as foxglove_bridge
        does: an unwatched topic costs nothing)."""
        wanted = self.interest.wanted() & set(self.table)
        for name in set(self.subs) - wanted:
            self.destroy_subscription(self.subs.pop(name))
        for name in wanted - set(self.subs):
            type_name, qos_key = self.table[name]
            self.subs[name] = self.create_subscription(message_class(type_name), name,
                                                       lambda raw, name=name: self._take(name, raw),
                                                       reader_qos(qos_key), raw=True)

    def _take(self, name: str, raw: bytes) -> None:
        """Hand the message to the SDK, which never blocks: it queues it per client and drops a slow one's oldest."""
        self.received[name] += 1
        self.channels[name].log(bytes(raw), log_time=self.get_clock().now().nanoseconds)

    def _on_lead(self, msg: Odometry) -> None:
        self.laser_tf = _transforms(lead_frames(pose_to_planar(msg.pose.pose), self.mount))
        self._log_tf()

    def _log_tf(self) -> None:
        self.tf.log(self.laser_tf, log_time=self.get_clock().now().nanoseconds)

    def _diagnostics(self) -> None:
        st = DiagnosticStatus(name="live_view", hardware_id="live_view",
                              level=DiagnosticStatus.OK if not self.backlog.count else DiagnosticStatus.WARN,
                              message=f"ws://127.0.0.1:{self.port}")
        st.values = [KeyValue(key="forwarded", value=str(sum(self.received.values()))),
                     KeyValue(key="topics_watched", value=str(len(self.subs))),
                     KeyValue(key="client_backlog_full", value=str(self.backlog.count))]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def close(self) -> None:
        """Stop sending and the server. The SDK's stop waits for every client to take its close frame, which a viewer
        that never reads never does: it gets STOP_TIMEOUT, then the process ends without it (nothing is lost: the
        bridge holds no data of its own)."""
        stopping = threading.Thread(target=self.server.stop, name="live-view-stop", daemon=True)
        stopping.start()
        stopping.join(timeout=STOP_TIMEOUT)
        if stopping.is_alive():
            print(f"live view: a client did not take the server's close within {STOP_TIMEOUT:g} s; stopping without it",
                  flush=True)
        logging.getLogger("foxglove").removeHandler(self.backlog)


def command(scenario, port: int, url_file: Path, *, barrels: int | None = None, bag: Path | None = None,
            no_radio_model: bool = False) -> list:
    """The bridge's argv, for rsb run (the run's topics) and rsb play (the bag's)."""
    from . import paths
    return [paths.VENV_PYTHON, "-m", "rsbtools.live", "--scenario", scenario, "--port", port, "--url-file", url_file,
            *(["--barrels", barrels] if barrels else []), *(["--bag", bag] if bag is not None else []),
            *(["--no-radio-model"] if no_radio_model else [])]


def topics_of_bag(bag: Path) -> list[tuple[str, str, str]]:
    """(topic, type, QOS key) of every topic in a bag: latched where its publisher offered transient local."""
    from .bag import open_reader
    with open_reader(bag) as reader:
        out = {}
        for c in reader.connections:
            offered = getattr(c.ext, "offered_qos_profiles", None) or []
            latched = any(getattr(q, "durability", None) is not None and q.durability.name == "TRANSIENT_LOCAL"
                          for q in offered)
            out[c.topic] = (c.topic, c.msgtype, "latched" if latched else "reliable")
    return [out[t] for t in sorted(out)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rsbtools.live", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True, help="the run's scenario (its topics, the laser's pose)")
    ap.add_argument("--barrels", type=int, default=0)
    ap.add_argument("--no-radio-model", action="store_true", help="the lead sends straight to the barrels")
    ap.add_argument("--bag", type=Path, default=None, help="serve this bag's topics (rsb play --live)")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"WebSocket port (default {DEFAULT_PORT}; 0: any free)")
    ap.add_argument("--url-file", type=Path, default=None, help="write the URL here once the server listens")
    args = ap.parse_args(argv)
    os.nice(NICE)       # a viewer yields the CPU to the graph it shows (the lead dropped scans beside it at nice 0)
    scenario = load_scenario(args.scenario)
    if args.barrels:
        scenario = scenario.with_barrel_count(args.barrels)
    if args.bag is not None:
        table = topics_of_bag(args.bag)
    else:
        table = [(t.name, t.type, t.qos) for t in topics.topic_table(scenario.barrel_ids(),
                                                                   simulated_radio=not args.no_radio_model,
                                                                   moving_lead=scenario.lead is not None)]
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    with StopSignals() as stop:
        try:
            view = LiveView(table, scenario.laser.pose, args.port, scenario.lead)
        except RuntimeError as exc:          # the SDK's bind error (port in use)
            print(f"live view: cannot serve on 127.0.0.1:{args.port}: {exc}", file=sys.stderr, flush=True)
            rclpy.try_shutdown()
            return 1
        url = f"ws://127.0.0.1:{view.port}"
        print(f"live view: {url} ({len(table)} topics)", flush=True)
        if args.url_file is not None:
            tmp = args.url_file.with_name(args.url_file.name + ".tmp")
            tmp.write_text(url + "\n")
            tmp.replace(args.url_file)
        try:
            spin_until_signalled(view, stop, executor_class=EventsExecutor)
        finally:
            view.close()
            view.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
