"""A minimal Foxglove WebSocket client for the live-view tests (the protocol's serverInfo, advertise, subscribe and
binary message data), on the `websockets` package."""
from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
from urllib.parse import urlparse

import websockets

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01          # server binary opcode: subscription id (u32), log time (u64 ns), payload


async def handshake(ws, wanted, timeout: float = 30.0) -> tuple[dict, dict]:
    """Read serverInfo, then advertisements until every wanted topic is advertised: (server info, topic -> channel)."""
    info, channels = None, {}

    async def read():
        nonlocal info
        while info is None or not set(wanted) <= set(channels):
            msg = await ws.recv()
            if isinstance(msg, bytes):
                continue
            doc = json.loads(msg)
            if doc["op"] == "serverInfo":
                info = doc
            elif doc["op"] == "advertise":
                channels.update({c["topic"]: c for c in doc["channels"]})
    await asyncio.wait_for(read(), timeout)
    return info, channels


async def subscribe(ws, channels: dict, wanted) -> dict:
    """Subscribe to the wanted topics; returns subscription id -> topic."""
    subs = {k + 1: t for k, t in enumerate(wanted)}
    await ws.send(json.dumps({"op": "subscribe",
                              "subscriptions": [{"id": k, "channelId": channels[t]["id"]} for k, t in subs.items()]}))
    return subs


def parse_message_data(frame: bytes) -> tuple[int, int, bytes]:
    """(subscription id, log time ns, payload) of a MessageData frame."""
    if frame[0] != MESSAGE_DATA:
        raise ValueError(f"not a MessageData frame: opcode {frame[0]}")
    sub, stamp = struct.unpack_from("<IQ", frame, 1)
    return sub, stamp, frame[13:]


async def collect(url: str, wanted, enough, timeout: float = 60.0) -> tuple[dict, dict, dict]:
    """Connect, subscribe to the wanted topics and collect payloads until enough(received) is true:
    (server info, topic -> advertised channel, topic -> [(log time, payload)])."""
    received = {t: [] for t in wanted}
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        info, channels = await handshake(ws, wanted)
        subs = await subscribe(ws, channels, wanted)

        async def read():
            while not enough(received):
                frame = await ws.recv()
                if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                    sub, stamp, payload = parse_message_data(frame)
                    received[subs[sub]].append((stamp, payload))
        await asyncio.wait_for(read(), timeout)
    return info, channels, received


class StalledClient(threading.Thread):
    """A viewer that subscribes to every advertised topic and then never reads: a 4 kB receive buffer and a
    one-frame queue, so the server's outbox for it fills. `subscribed` is set once it has subscribed."""

    def __init__(self, url: str, wanted):
        super().__init__(daemon=True)
        self.url, self.wanted = url, list(wanted)
        self.subscribed = threading.Event()
        self.error = None
        self._stop = None
        self._loop = None

    def run(self) -> None:
        try:
            asyncio.run(self._main())
        except Exception as exc:        # reported to the test through .error
            self.error = exc

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        u = urlparse(self.url)
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect((u.hostname, u.port))
        async with websockets.connect(self.url, sock=sock, subprotocols=SUBPROTOCOLS, max_size=None, max_queue=1,
                                      ping_interval=None) as ws:
            _, channels = await handshake(ws, self.wanted)
            await subscribe(ws, channels, sorted(channels))
            self.subscribed.set()
            await self._stop.wait()          # never read again

    def close(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self.join(timeout=10)
