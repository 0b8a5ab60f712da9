"""`rsb play`: republish a rosbag2 bag's serialized messages with their original timing (scaled by --rate)."""
from __future__ import annotations

import time
from pathlib import Path

from .bag import open_reader
from .msgtypes import message_class


def _qos_for(conn):
    from rsb_common.ros_adapter import qos_profile
    # The bag records the publisher's offered QoS; best effort topics stay best effort, latched ones latched.
    profiles = getattr(conn.ext, "offered_qos_profiles", None) or []
    best_effort = any(getattr(q, "reliability", None) is not None and q.reliability.name == "BEST_EFFORT"
                      for q in profiles)
    latched = any(getattr(q, "durability", None) is not None and q.durability.name == "TRANSIENT_LOCAL"
                  for q in profiles)
    if latched:      # as recorded: a transient-local reader (the live view's, an operator's) matches only this
        return qos_profile("latched")
    return qos_profile("sensor" if best_effort else "reliable", depth=100)


def play(bag: Path, rate: float = 1.0, topics_filter=None, log=print, context=None, delay: float = 0.5,
         wait_for=()) -> dict:
    """Publish every message of `bag` at (stamp - first) / rate after the start; return counts per topic."""
    from rclpy.duration import Duration
    from rclpy.node import Node

    if not rate > 0:
        raise ValueError(f"--rate must be > 0, got {rate}")
    counts = {}
    with open_reader(Path(bag)) as reader:
        conns = [c for c in reader.connections if topics_filter is None or c.topic in topics_filter]
        node = Node("rsb_player", context=context)
        pubs = {}
        for c in conns:
            if c.topic not in pubs:
                pubs[c.topic] = node.create_publisher(message_class(c.msgtype), c.topic, _qos_for(c))
                counts[c.topic] = 0
        # Wait until the named topics have a matched subscriber, then give the rest `delay` seconds.
        unknown = [t for t in wait_for if t not in pubs]
        if unknown:
            raise ValueError(f"--wait-for: not in the bag: {', '.join(unknown)}")
        deadline = time.monotonic() + 30.0
        while any(pubs[t].get_subscription_count() < 1 for t in wait_for):
            if time.monotonic() > deadline:
                raise ValueError(f"--wait-for: no subscriber matched within 30 s on {', '.join(wait_for)}")
            time.sleep(0.05)
        time.sleep(delay)
        log(f"[rsb play] {reader.message_count} messages on {len(pubs)} topics, "
            f"{reader.duration * 1e-9:.2f} s at rate {rate:g}")
        start_wall, first = time.monotonic(), None
        for conn, stamp, raw in reader.messages(connections=conns):
            if first is None:
                first = stamp
            delay = (stamp - first) * 1e-9 / rate - (time.monotonic() - start_wall)
            if delay > 0:
                time.sleep(delay)
            pubs[conn.topic].publish(bytes(raw))
            counts[conn.topic] += 1
        for pub in pubs.values():       # reliable topics: until every subscriber has acknowledged
            pub.wait_for_all_acked(Duration(seconds=5))
        time.sleep(0.2)                 # best-effort topics: let the last samples leave the process
        node.destroy_node()
    return counts


def view_topic(bag: Path) -> str | None:
    """The topic whose match tells that the live view is up: /clock, which it always reads for its sim time (every
    other topic only while a viewer watches it); None when the bag has no clock."""
    with open_reader(bag) as reader:
        return "/clock" if any(c.topic == "/clock" for c in reader.connections) else None


def start_live_view(bag: Path, scenario: str | None, port: int, env: dict, log_dir: Path, timeout: float = 30.0):
    """The live view bridge (rsbtools.live) serving the bag's topics; returns its Child once it listens."""
    from .live import NODE_NAME, URL_FILE, command
    from .procs import Child
    from .runner import RunError, live_port
    try:
        port = live_port(port)
    except RunError as exc:
        raise ValueError(str(exc)) from None
    if scenario is None:
        from .bag import recorded_scenario
        scenario = recorded_scenario(bag)
        if not scenario:
            raise ValueError(f"--live: {bag}.logs/run.json names no scenario; give --scenario")
    log_dir.mkdir(parents=True, exist_ok=True)
    url_file = log_dir / URL_FILE
    url_file.unlink(missing_ok=True)
    child = Child(NODE_NAME, command(scenario, port, url_file, bag=bag), env, log_dir)
    deadline = time.monotonic() + timeout
    while not url_file.exists():
        if not child.alive or time.monotonic() > deadline:
            from .procs import stop_all
            stop_all([child])
            raise ValueError(f"--live: the live view did not start:\n{child.tail()}")
        time.sleep(0.05)
    print(f"[rsb play] live view: {url_file.read_text().strip()}", flush=True)
    return child


def main_play(args) -> int:
    import sys

    import rclpy

    from . import rosenv

    bag = Path(args.bag)
    if not bag.exists():
        print(f"rsb play: error: {bag}: no such bag", file=sys.stderr)
        return 1
    # An explicit domain is joined as is (that is where the listeners are); otherwise lease a free one.
    lease = rosenv.DomainLease() if args.domain_id is None else None
    domain = lease.domain_id if lease else args.domain_id
    log_dir = Path(args.log_dir or (bag.parent / f"{bag.name}.play-logs"))
    env = rosenv.enter(log_dir, domain)
    print(f"[rsb play] publishing on ROS_DOMAIN_ID={domain}", flush=True)
    view = None
    rclpy.init()
    try:
        wait_for = list(args.wait_for)
        if getattr(args, "live", False):
            view = start_live_view(bag, args.scenario, args.port, env, log_dir)
            wait_for += [t for t in (view_topic(bag),) if t]
        counts = play(bag, args.rate, delay=args.delay, wait_for=wait_for)
    except KeyboardInterrupt:
        return 130
    except ValueError as exc:
        print(f"rsb play: error: {exc}", file=sys.stderr)
        return 1
    finally:
        rclpy.try_shutdown()
        if view is not None:
            from .procs import stop_all
            stop_all([view])
        if lease:
            lease.release()
    print(f"[rsb play] done: {sum(counts.values())} messages")
    return 0
