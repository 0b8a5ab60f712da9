"""Two runs at the same time on different ROS_DOMAIN_IDs never see each other's topics or messages."""
from __future__ import annotations

import time

import pytest

from rsb_common import topics
from rsbtools import rosenv

from runhelpers import bag_messages, start_run, wait_for_json

pytestmark = pytest.mark.graph


def _topic_names(context, want, domain_timeout=20.0):
    """Topic names seen in a domain by a probe node once every topic in `want` has appeared (or the timeout)."""
    import rclpy
    node = rclpy.create_node("isolation_probe", context=context)
    deadline = time.monotonic() + domain_timeout
    names = set()
    while time.monotonic() < deadline:
        names = {n for n, _ in node.get_topic_names_and_types()}
        if want <= names:
            break
        time.sleep(0.1)             # polling the graph cache; discovery has no event in rclpy
    node.destroy_node()
    return names


def test_concurrent_runs_are_isolated(tmp_path, ros_domain):
    import rclpy

    bag_a, bag_b = tmp_path / "a", tmp_path / "b"
    run_a = start_run(bag_a, "--barrels", 1, "--duration", 6, "--storage", "sqlite3")
    run_b = start_run(bag_b, "--barrels", 2, "--duration", 6)
    try:
        info_a = wait_for_json(tmp_path / "a.logs" / "run.json", run_a)
        info_b = wait_for_json(tmp_path / "b.logs" / "run.json", run_b)
        assert info_a and info_b
        assert info_a["domain_id"] != info_b["domain_id"]
        seen = {}
        for key, info in (("a", info_a), ("b", info_b)):
            ctx = rclpy.Context()
            rclpy.init(context=ctx, domain_id=info["domain_id"])
            # every topic of the run itself: the probe has discovered that whole graph before judging what is absent
            seen[key] = _topic_names(ctx, want={t.name for t in topics.topic_table(info["barrel_ids"])})
            rclpy.try_shutdown(context=ctx)
    finally:
        out_a, err_a = run_a.communicate(timeout=300)
        out_b, err_b = run_b.communicate(timeout=300)
    assert run_a.returncode == 0, err_a
    assert run_b.returncode == 0, err_b
    # Domain A has barrel 1 only; barrel 2 exists only in domain B.
    assert topics.barrel_topic(1, "command") in seen["a"] and topics.barrel_topic(2, "command") not in seen["a"]
    assert topics.barrel_topic(2, "command") in seen["b"]
    # No message crossed over: each bag has one monotonic clock and one heartbeat sequence.
    for bag in (bag_a, bag_b):
        clocks = [m.clock.sec + m.clock.nanosec * 1e-9 for _, _, m in bag_messages(bag, topics.CLOCK)]
        # the start-up handshake repeats the end of the first control period (0.05 s) until every barrel answered
        # it (docs/simulator.md); after that one clock, every 10 ms
        repeated = [b for a, b in zip(clocks, clocks[1:], strict=False) if b == a]
        assert all(c == pytest.approx(0.05, abs=1e-9) for c in repeated), (bag, repeated[:5])
        steps = [b - a for a, b in zip(clocks, clocks[1:], strict=False) if b != a]
        assert steps and all(d == pytest.approx(0.01, abs=1e-6) for d in steps), bag
        # 100 Hz up to the 6-s duration (the sim may tick on while the supervisor stops it)
        assert abs(len({round(c, 6) for c in clocks if c <= 6.0 + 1e-6}) - 600) <= 1, (bag, clocks[:3])
        beats = [m.counter for _, _, m in bag_messages(bag, topics.HEARTBEAT)]
        assert beats == list(range(beats[0], beats[0] + len(beats))), bag
    assert any(bag_a.glob("*.db3")) and any(bag_b.glob("*.mcap"))


def _adjacent_leases():
    """Two leased domains d and d + 1 (the pair whose port blocks touch)."""
    for d in rosenv.DOMAIN_RANGE[:-1]:
        try:
            low = rosenv.DomainLease(d)
        except rosenv.EnvError:
            continue
        try:
            return low, rosenv.DomainLease(d + 1)
        except rosenv.EnvError:
            low.release()
    pytest.skip("no two adjacent free ROS_DOMAIN_IDs")


def test_adjacent_domains_do_not_discover_each_other(ros_domain):
    """Fast DDS announces to the initial peer's participant ports 7410 + 250 d + 2 p for p below
    maxInitialPeersRange; at p >= 120 those are domain d + 1's ports, and a participant there would answer
    (the DDS participant data carries no domain check). The profile keeps the range inside the domain."""
    import rclpy
    from std_msgs.msg import String

    low, high = _adjacent_leases()
    contexts, nodes = [], []
    try:
        def node_in(domain, name):
            ctx = rclpy.Context()
            rclpy.init(context=ctx, domain_id=domain)
            contexts.append(ctx)
            nodes.append(rclpy.create_node(name, context=ctx))
            return nodes[-1]

        node_in(low.domain_id, "low_talker").create_publisher(String, "/only_in_low", 1)
        node_in(high.domain_id, "high_talker").create_publisher(String, "/only_in_high", 1)
        probes = {d: node_in(d, f"probe_{d}") for d in (low.domain_id, high.domain_id)}
        # the probes' own announcements are what a neighbour domain would answer; once each probe has
        # discovered its own domain's talker (a round trip of the same announcements), it has heard any answer
        seen = {}
        for d, own in ((low.domain_id, "/only_in_low"), (high.domain_id, "/only_in_high")):
            seen[d] = _names_once(probes[d], own)
            assert own in seen[d], f"domain {d}: its own talker was never discovered"
        assert "/only_in_high" not in seen[low.domain_id], seen[low.domain_id]
        assert "/only_in_low" not in seen[high.domain_id], seen[high.domain_id]
    finally:
        for n in nodes:
            n.destroy_node()
        for ctx in contexts:
            rclpy.try_shutdown(context=ctx)
        low.release()
        high.release()


def _names_once(node, want, timeout=20.0):
    """Topic names seen by `node` once `want` has appeared, (its own discovery round trip)."""
    deadline = time.monotonic() + timeout
    names = set()
    while time.monotonic() < deadline and want not in names:
        names = {n for n, _ in node.get_topic_names_and_types()}
        time.sleep(0.1)             # polling the graph cache; discovery has no event in rclpy
    return names
