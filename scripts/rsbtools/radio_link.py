"""The test bed's radio: a userspace link emulator between TUN devices in our own network namespaces.

netem's model, per link and direction: a packet is lost with probability `loss`, else delivered
after `delay` + U(-jitter, +jitter) seconds (netem's default uniform jitter, so packets may be
reordered, as netem reorders them). A cut link (loss 1) delivers nothing. Why not `tc netem`:
these machines' kernel is built without sch_netem (CONFIG_NET_SCH_NETEM is not set in
/proc/config.gz), and without prio, so `tc qdisc add ... netem` fails with "Specified qdisc kind
is unknown". Moving the radio into userspace also keeps the barrels' wired links (sim <-> barrel,
over the bridge) clean, as the design needs.

Process: `python -m rsbtools.radio_link --seed S --tun HOST=NETNS:ADDR ... --hub HOST`. Every
packet read from a device is forwarded to the device of the host that owns its IPv4 destination;
the link is named by the host at the far end from the hub (the lead). Control is one JSON object
per line on stdin: {"set": HOST, "loss": p, "delay": s, "jitter": s} changes a link (both
directions), {"stats": true} prints the counters as one JSON line on stdout. "ready" is printed
once every device is open.
"""
from __future__ import annotations

import argparse
import ctypes
import fcntl
import heapq
import json
import os
import random
import select
import struct
import sys
import time

TUNSETIFF = 0x400454CA
IFF_TUN, IFF_NO_PI = 0x0001, 0x1000
CLONE_NEWNET = 0x40000000
DEVICE = "radio0"


def open_tun(netns: str, name: str = DEVICE) -> int:
    """Attach to the persistent TUN device `name` of network namespace `netns` (created by `ip tuntap`)."""
    libc = ctypes.CDLL(None, use_errno=True)
    own = os.open("/proc/self/ns/net", os.O_RDONLY)
    target = os.open(f"/run/netns/{netns}", os.O_RDONLY)
    try:
        if libc.setns(target, CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), f"setns into {netns}")
        try:
            fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
            fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
        finally:
            if libc.setns(own, CLONE_NEWNET) != 0:
                raise OSError(ctypes.get_errno(), "setns back")
    finally:
        os.close(own)
        os.close(target)
    return fd


class Link:
    """One radio link's impairment (both directions) and its counters."""

    def __init__(self):
        self.loss, self.delay, self.jitter = 0.0, 0.0, 0.0
        self.counts = {"sent": 0, "lost": 0, "delivered": 0}

    def set(self, loss=0.0, delay=0.0, jitter=0.0) -> None:
        if not (0.0 <= loss <= 1.0 and 0.0 <= jitter <= delay):
            raise ValueError(f"need 0 <= loss <= 1 and 0 <= jitter <= delay, got loss {loss}, delay {delay}, "
                             f"jitter {jitter}")
        self.loss, self.delay, self.jitter = float(loss), float(delay), float(jitter)

    def latency(self, rng: random.Random) -> float | None:
        """Seconds until delivery, or None: lost."""
        self.counts["sent"] += 1
        if self.loss > 0.0 and rng.random() < self.loss:
            self.counts["lost"] += 1
            return None
        return max(0.0, self.delay + (rng.uniform(-self.jitter, self.jitter) if self.jitter else 0.0))


class Radio:
    def __init__(self, devices: dict, hub: str, seed: int):
        self.fd = {h: d["fd"] for h, d in devices.items()}
        self.host_of = {d["addr"]: h for h, d in devices.items()}
        self.hub = hub
        self.links = {h: Link() for h in devices if h != hub}
        self.rng = random.Random(seed)
        self.queue: list = []            # (due, n, destination host, link, packet)
        self.n = 0
        self.unroutable = 0
        self.overrun = 0

    def receive(self, src: str, now: float) -> None:
        while True:
            try:
                pkt = os.read(self.fd[src], 65535)
            except BlockingIOError:
                return
            if len(pkt) < 20 or pkt[0] >> 4 != 4:
                self.unroutable += 1
                continue
            dst = self.host_of.get(".".join(str(b) for b in pkt[16:20]))
            if dst is None or dst == src or self.hub not in (src, dst):
                self.unroutable += 1
                continue
            link = self.links[dst if src == self.hub else src]
            lag = link.latency(self.rng)
            if lag is not None:
                self.n += 1
                heapq.heappush(self.queue, (now + lag, self.n, dst, link, pkt))

    def deliver(self, now: float) -> None:
        while self.queue and self.queue[0][0] <= now:
            _, _, dst, link, pkt = heapq.heappop(self.queue)
            try:
                os.write(self.fd[dst], pkt)
                link.counts["delivered"] += 1
            except (BlockingIOError, OSError):
                self.overrun += 1

    def control(self, line: str) -> None:
        try:
            cmd = json.loads(line)
            if "set" in cmd:
                self.links[cmd["set"]].set(cmd.get("loss", 0.0), cmd.get("delay", 0.0), cmd.get("jitter", 0.0))
                print(json.dumps({"ok": cmd["set"]}), flush=True)
            if cmd.get("stats"):
                print(json.dumps({"links": {h: {**lk.counts, "loss": lk.loss, "delay": lk.delay, "jitter": lk.jitter}
                                            for h, lk in self.links.items()},
                                  "unroutable": self.unroutable, "overrun": self.overrun}), flush=True)
        except (ValueError, KeyError, TypeError) as exc:
            print(json.dumps({"error": f"{type(exc).__name__}: {exc} in {line.strip()!r}"}), flush=True)

    def serve(self) -> None:
        fds = {fd: h for h, fd in self.fd.items()}
        stdin = sys.stdin.fileno()
        while True:
            now = time.monotonic()
            timeout = max(0.0, self.queue[0][0] - now) if self.queue else 1.0
            ready, _, _ = select.select([stdin, *fds], [], [], timeout)
            now = time.monotonic()
            for fd in ready:
                if fd == stdin:
                    line = sys.stdin.readline()
                    if not line:
                        return          # the bed closed our stdin: stop
                    self.control(line)
                else:
                    self.receive(fds[fd], now)
            self.deliver(time.monotonic())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="radio_link", description=__doc__.splitlines()[0])
    ap.add_argument("--tun", action="append", required=True, metavar="HOST=NETNS:ADDR")
    ap.add_argument("--hub", required=True, help="the host every radio link leads to (the lead)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    devices = {}
    for spec in args.tun:
        host, _, rest = spec.partition("=")
        netns, _, addr = rest.partition(":")
        if not (host and netns and addr):
            ap.error(f"--tun {spec!r}: expected HOST=NETNS:ADDR")
        devices[host] = {"fd": open_tun(netns), "addr": addr}
    if args.hub not in devices:
        ap.error(f"--hub {args.hub!r} is not one of the --tun hosts")
    radio = Radio(devices, args.hub, args.seed)
    print("ready", flush=True)
    radio.serve()
    return 0


if __name__ == "__main__":
    sys.exit(main())
