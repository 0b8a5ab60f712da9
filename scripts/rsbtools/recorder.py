"""Recorder node: raw (serialized) subscriptions to every topic of the run's table, written to rosbag2 with rosbags.

Run as `python -m rsbtools.recorder --bag DIR --scenario S [--barrels N] [--storage mcap|sqlite3]`
(scripts/rsb run starts it). Stamps are the receive time on the node's clock (sim time with
use_sim_time). The bag is closed cleanly on SIGINT or SIGTERM.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import StoragePlugin, Writer
from std_srvs.srv import Trigger

from rsb_common import topics
from rsb_common.ros_adapter import StopSignals, qos_profile, spin_until_signalled
from rsb_common.scenario import load_scenario

from .bag import rosbags_qos, typestore
from .msgtypes import message_class

NODE_NAME = "rsb_recorder"
READY_SERVICE = f"/{NODE_NAME}/ready"
RECORD_DEPTH = 1000   # deep queues: the writer must never be the reason a message is lost
DRAIN_IDLE = 0.2      # s: on stop, the queues count as drained once nothing has arrived for this long
DRAIN_LIMIT = 20.0    # s: the longest a stop drains (scripts/rsb run waits DRAIN_LIMIT + 10 s before SIGTERM)
FLUSH_PERIOD = 1.0    # s wall: the MCAP chunk in memory is closed and handed to the OS at least this often, so a
                      # recorder killed outright loses at most the last second (`rsb bag recover` reads the rest)


class Recorder(Node):
    def __init__(self, bag: Path, table, storage: str):
        super().__init__(NODE_NAME, parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.ts = typestore()
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.writer = Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=plugin)
        self.writer.open()
        self.counts = {}
        self.subs = []
        for spec in table:
            conn = self.writer.add_connection(spec.name, spec.type, typestore=self.ts,
                                              offered_qos_profiles=[rosbags_qos(topics.QOS[spec.qos])])
            self.counts[spec.name] = 0
            self.subs.append(self.create_subscription(message_class(spec.type), spec.name,
                                                      lambda raw, conn=conn: self._write(conn, raw),
                                                      qos_profile(spec.qos, depth=RECORD_DEPTH), raw=True))
        self.create_service(Trigger, READY_SERVICE, self._on_ready)
        if storage == "mcap":
            from rclpy.clock import Clock, ClockType
            self.create_timer(FLUSH_PERIOD, self._flush, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording {len(table)} topics to {bag} ({storage})")

    def _flush(self) -> None:
        """Close the pending MCAP chunk (rosbags closes one only at 1 MiB) and flush the file to the OS. rosbags has
        no public flush: this uses its McapWriter (pinned version; tests/test_faults.py checks the result)."""
        storage = self.writer.storage
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
            storage.bio.flush()

    def _on_ready(self, request, response):
        """Ready when every subscription has matched a publisher (discovery done, nothing will be missed)."""
        waiting = [s.topic_name for s in self.subs if s.get_publisher_count() < 1]
        response.success = not waiting
        response.message = "all topics matched" if not waiting else f"no publisher matched yet: {', '.join(waiting)}"
        return response

    def _write(self, conn, raw: bytes) -> None:
        self.writer.write(conn, self.get_clock().now().nanoseconds, bytes(raw))
        self.counts[conn.topic] += 1

    def drain(self) -> int:
        """Take and write what is still queued (a lock-step run can outpace the recorder by seconds; the run stops
        every publisher before the recorder, so the queues only empty). Returns the messages written."""
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        start = sum(self.counts.values())
        now = last_write = time.monotonic()
        deadline = now + DRAIN_LIMIT
        try:
            while now < deadline and now - last_write < DRAIN_IDLE:
                before = sum(self.counts.values())
                executor.spin_once(timeout_sec=DRAIN_IDLE / 4)
                now = time.monotonic()
                if sum(self.counts.values()) != before:
                    last_write = now
        finally:
            executor.remove_node(self)
            executor.shutdown(timeout_sec=0)
        return sum(self.counts.values()) - start

    def close(self) -> None:
        self.writer.close()
        total = sum(self.counts.values())
        # Printed, not logged: the ROS logger may be gone after a second signal.
        print(f"bag closed: {total} messages on {sum(1 for c in self.counts.values() if c)} topics", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rsbtools.recorder", description=__doc__.splitlines()[0])
    ap.add_argument("--bag", required=True, type=Path)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--barrels", type=int, default=0)
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--no-radio-model", action="store_true",
                    help="the lead sends straight to the barrels (rsb run --hosts): no /radio topics to record")
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    if args.barrels:
        scenario = scenario.with_barrel_count(args.barrels)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # StopSignals handles SIGINT/SIGTERM
    with StopSignals() as stop:
        rec = Recorder(args.bag, topics.topic_table(scenario.barrel_ids(), simulated_radio=not args.no_radio_model,
                                                    moving_lead=scenario.lead is not None), args.storage)
        try:
            # a signal never cuts a bag write off halfway; the EventsExecutor takes about half the CPU per message
            spin_until_signalled(rec, stop, executor_class=EventsExecutor)
            late = rec.drain()
            if late:
                print(f"drained {late} queued messages after the stop signal", flush=True)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass  # a second signal
        finally:
            rec.close()
            rec.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
