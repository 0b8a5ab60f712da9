"""No DDS packet leaves loopback: a whole run inside a network namespace of our own whose only other
interface is a veth to a second namespace of ours; that interface's counters must not move.

Needs root and iproute2 (`ip netns`); skipped otherwise. Nothing here touches a real interface.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from rsbtools import rosenv

from conftest import REPO, RSB

SUBNET = ("10.213.77.1", "10.213.77.2")

pytestmark = [pytest.mark.graph,
              pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None,
                                 reason="needs root and iproute2 to create network namespaces")]


def ip(*args, check=True):
    return subprocess.run(["ip", *args], check=check, capture_output=True, text=True)


@pytest.fixture
def netns_pair():
    a, b = f"rsbtest-a-{os.getpid()}", f"rsbtest-b-{os.getpid()}"
    try:
        for ns in (a, b):
            ip("netns", "add", ns)
            # No IPv6: link-local autoconfiguration would put router solicitations on the wire.
            for key in ("all", "default", "lo"):
                subprocess.run(["ip", "netns", "exec", ns, "sysctl", "-q", "-w",
                                f"net.ipv6.conf.{key}.disable_ipv6=1"], check=True)
        ip("link", "add", "veth-rsb", "netns", a, "type", "veth", "peer", "name", "veth-rsb", "netns", b)
        for ns, addr in zip((a, b), SUBNET, strict=False):
            ip("-n", ns, "addr", "add", f"{addr}/30", "dev", "veth-rsb")
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", "veth-rsb", "up")
        yield a, b
    finally:
        for ns in (a, b):
            ip("netns", "del", ns, check=False)


def veth_bytes(ns):
    stats = json.loads(ip("-n", ns, "-j", "-s", "link", "show", "dev", "veth-rsb").stdout)[0]["stats64"]
    return stats["rx"]["bytes"], stats["tx"]["bytes"]


def test_run_sends_nothing_off_loopback(tmp_path, netns_pair):
    a, b = netns_pair
    # The abstract-socket domain lease is per network namespace; hold the domain here too so a
    # concurrent run outside cannot share it over shared memory.
    with rosenv.DomainLease() as lease:
        before = veth_bytes(a)
        proc = subprocess.run(["ip", "netns", "exec", a, sys.executable, str(RSB), "run",
                               str(REPO / "scenarios" / "default.yaml"), "--bag", str(tmp_path / "bag"),
                               "--barrels", "2", "--duration", "3", "--quiet", "--idle", "--domain-id", str(lease.domain_id)],
                              capture_output=True, text=True, timeout=300, cwd=REPO)
        after = veth_bytes(a)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "messages:" in proc.stdout
    assert after == before, f"veth counters moved during the run: {before} -> {after}"

    # Control: the counters do register traffic that really leaves through the veth.
    probe = ("import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); "
             f"s.sendto(b'x' * 200, ('{SUBNET[1]}', 9))")
    subprocess.run(["ip", "netns", "exec", a, sys.executable, "-c", probe], check=True)
    assert veth_bytes(a)[1] > after[1]
