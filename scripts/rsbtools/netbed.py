"""The multi-host test bed: one network namespace per host (sim, lead, each barrel), a wired LAN and a lossy radio.

Topology, all of it inside namespaces this module creates (nothing touches the root namespace's interfaces):
- a bridge namespace holds br0; each host has a veth `eth0` on it with a private address in 10.213.78.0/24
  (the wired LAN: clean, used between the simulator and every other host, as a barrel's plant and laser are
  simulated);
- the lead and each barrel also have a TUN device `radio0`, and a /32 route through it to the other end of
  their radio link (lead <-> barrel k), so that traffic crosses rsbtools.radio_link, which impairs it the way
  netem would (loss, delay, jitter, a cut) per link;
- IPv6 is off in every namespace (no autoconfiguration traffic), and each host's Fast DDS profile (written
  by `dds_profile`) has only UDPv4 on its own address: no shared memory, no data sharing, no multicast.

`NetBed(barrels, work_dir).create()` builds it; `hosts_file()` is what `rsb run --hosts` reads; `impair`,
`cut`, `restore` and `stats` drive the radio; `destroy()` removes every namespace. Needs root and iproute2.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from . import paths
from .procs import child_setup

SUBNET = "10.213.78"              # private test addresses; host k of the bed is SUBNET.(10 + k)
WRITER_HEARTBEAT_MS = 100         # reliable writers announce every 100 ms: a lost sample is repaired within ~0.1 s


class BedError(RuntimeError):
    """The bed could not be built; the message names the command that failed."""


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run(["ip", *args], capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise BedError(f"ip {' '.join(args)}: {proc.stderr.strip()}")
    return proc


def dds_profile(own: str, peers: list[str]) -> str:
    """Fast DDS profile of one host: UDPv4 on its own address only, discovery by unicast to every host of the bed."""
    peer_xml = "\n".join(f"            <locator><udpv4><address>{a}</address></udpv4></locator>" for a in peers)
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- Written by rsbtools.netbed for one host of the multi-host test bed: UDPv4 on {own} only (no shared memory:
     the namespaces share /dev/shm, which would bypass the radio), data sharing off for the same reason,
     unicast discovery to the bed's hosts, reliable writers' heartbeat every {WRITER_HEARTBEAT_MS} ms. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rsb_udp_bed</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>{own}</address></interfaceWhiteList>
        <maxInitialPeersRange>20</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rsb_bed_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>rsb_udp_bed</transport_id></userTransports>
        <defaultUnicastLocatorList><locator><udpv4><address>{own}</address></udpv4></locator></defaultUnicastLocatorList>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>{own}</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
{peer_xml}
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="rsb_bed_writer" is_default_profile="true">
      <qos><data_sharing><kind>OFF</kind></data_sharing></qos>
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>{WRITER_HEARTBEAT_MS * 1000000}</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="rsb_bed_reader" is_default_profile="true">
      <qos><data_sharing><kind>OFF</kind></data_sharing></qos>
    </data_reader>
  </profiles>
</dds>
"""


class NetBed:
    """Namespaces `rsb<tag>-<host>` for sim, lead and barrel_1..barrel_N, plus `rsb<tag>-br` for the LAN's bridge."""

    def __init__(self, barrels: int, work_dir: Path, tag: str | None = None, seed: int = 0):
        self.tag = tag or str(os.getpid())
        self.work = Path(work_dir)
        self.seed = seed
        self.hosts = ["sim", "lead", *(f"barrel_{i}" for i in range(1, barrels + 1))]
        self.addr = {h: f"{SUBNET}.{10 + k}" for k, h in enumerate(self.hosts)}
        self.radio_hosts = self.hosts[1:]
        self.bridge = self.ns("br")
        self.radio = None
        self.created: list[str] = []

    def ns(self, host: str) -> str:
        return f"rsb{self.tag}-{host.replace('barrel_', 'b')}"

    # -- building and removing ------------------------------------------------------------------
    def create(self) -> NetBed:
        try:
            for host in ["br", *self.hosts]:
                name = self.ns(host)
                ip("netns", "add", name)
                self.created.append(name)
                for key in ("all", "default", "lo"):
                    subprocess.run(["ip", "netns", "exec", name, "sysctl", "-q", "-w",
                                    f"net.ipv6.conf.{key}.disable_ipv6=1"], check=True, capture_output=True)
                ip("-n", name, "link", "set", "lo", "up")
            ip("-n", self.bridge, "link", "add", "br0", "type", "bridge")
            ip("-n", self.bridge, "link", "set", "br0", "up")
            for k, host in enumerate(self.hosts):
                name = self.ns(host)
                ip("link", "add", "eth0", "netns", name, "type", "veth", "peer", "name", f"p{k}", "netns", self.bridge)
                ip("-n", self.bridge, "link", "set", f"p{k}", "master", "br0", "up")
                ip("-n", name, "addr", "add", f"{self.addr[host]}/24", "dev", "eth0")
                ip("-n", name, "link", "set", "eth0", "up")
            lead = self.ns("lead")
            for host in self.radio_hosts:
                ip("-n", self.ns(host), "tuntap", "add", "dev", "radio0", "mode", "tun")
                ip("-n", self.ns(host), "link", "set", "radio0", "up")
            for host in self.radio_hosts[1:]:
                ip("-n", lead, "route", "add", f"{self.addr[host]}/32", "dev", "radio0", "src", self.addr["lead"])
                ip("-n", self.ns(host), "route", "add", f"{self.addr['lead']}/32", "dev", "radio0",
                   "src", self.addr[host])
            self.work.mkdir(parents=True, exist_ok=True)
            for host in self.hosts:
                self.profile(host).write_text(dds_profile(self.addr[host], list(self.addr.values())))
            self._start_radio()
        except BaseException:
            self.destroy()
            raise
        return self

    def _start_radio(self) -> None:
        argv = [sys.executable, "-m", "rsbtools.radio_link", "--hub", "lead", "--seed", str(self.seed)]
        for host in self.radio_hosts:
            argv += ["--tun", f"{host}={self.ns(host)}:{self.addr[host]}"]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(paths.REPO / "scripts"), os.environ.get("PYTHONPATH", "")]))
        self.radio = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True, env=env, preexec_fn=child_setup)     # dies with the bed's owner
        line = self.radio.stdout.readline()
        if line.strip() != "ready":
            err = self.radio.stderr.read() if self.radio.poll() is not None else ""
            raise BedError(f"radio_link did not start: {line.strip()!r} {err.strip()[-500:]}")

    def destroy(self) -> None:
        if self.radio is not None:
            try:
                self.radio.stdin.close()
            except OSError:
                pass
            try:
                self.radio.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.radio.kill()
                self.radio.wait()
            self.radio = None
        for name in reversed(self.created):
            ip("netns", "del", name, check=False)
        self.created.clear()

    def __enter__(self):
        return self.create()

    def __exit__(self, *exc):
        self.destroy()

    # -- what a run needs -----------------------------------------------------------------------
    def profile(self, host: str) -> Path:
        return self.work / f"dds-{host}.xml"

    def node_host(self, node: str) -> str:
        """The host a node of `rsb run` runs on: the recorder with the simulator (it records the LAN)."""
        return {"rsb_recorder": "sim", "sim_node": "sim", "lead_node": "lead"}.get(node, node)

    def hosts_file(self, barrel_ids) -> Path:
        """The JSON file `rsb run --hosts` reads: node name -> its namespace and Fast DDS profile."""
        doc = {node: {"netns": self.ns(self.node_host(node)), "dds_profile": str(self.profile(self.node_host(node)))}
               for node in ["rsb_recorder", "sim_node", "lead_node", *(f"barrel_{i}" for i in barrel_ids)]}
        path = self.work / "hosts.json"
        path.write_text(json.dumps(doc, indent=1))
        return path

    def exec_argv(self, host: str, argv: list) -> list[str]:
        """argv run in host's namespace with its Fast DDS profile (`ip netns exec` execs: same PID, signals reach it)."""
        return ["ip", "netns", "exec", self.ns(host), "env", f"RSB_DDS_PROFILE={self.profile(host)}",
                *map(str, argv)]

    def interfaces(self, host: str) -> list[str]:
        return [link["ifname"] for link in json.loads(ip("-n", self.ns(host), "-j", "link", "show").stdout)]

    # -- the radio ------------------------------------------------------------------------------
    def _control(self, doc: dict) -> dict:
        self.radio.stdin.write(json.dumps(doc) + "\n")
        self.radio.stdin.flush()
        answer = json.loads(self.radio.stdout.readline())
        if "error" in answer:
            raise BedError(f"radio_link: {answer['error']}")
        return answer

    def impair(self, host: str, loss: float = 0.0, delay: float = 0.0, jitter: float = 0.0) -> None:
        """netem's `loss {loss*100}% delay {delay}s {jitter}s` on host's radio link, both directions."""
        self._control({"set": host, "loss": loss, "delay": delay, "jitter": jitter})

    def cut(self, host: str) -> None:
        self.impair(host, loss=1.0)

    def restore(self, host: str) -> None:
        self.impair(host)

    def stats(self) -> dict:
        return self._control({"stats": True})
