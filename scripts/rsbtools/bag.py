"""rosbag2 files with rosbags: the typestore with our rsb_msgs types, bag summaries (`rsb info`)."""
from __future__ import annotations

import struct
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import ReaderError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from . import paths

STORAGES = ("mcap", "sqlite3")


def msg_dir() -> Path:
    """Our .msg definitions: the installed copy in the venv if built, else the source tree."""
    installed = paths.VENV / "share" / "rsb_msgs" / "msg"
    return installed if installed.is_dir() else paths.MSG_PACKAGE / "msg"


def recorded_scenario(bag: Path) -> str | None:
    """The scenario path the run of this bag recorded in its run.json (None without one)."""
    import json
    run_json = Path(str(bag) + ".logs") / "run.json"
    return json.loads(run_json.read_text()).get("scenario") if run_json.exists() else None


def rsb_types() -> dict:
    """rosbags type definitions of every rsb_msgs message, parsed from its .msg file."""
    types = {}
    for f in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"rsb_msgs/msg/{f.stem}"))
    return types


def typestore():
    """ROS 2 Jazzy typestore plus rsb_msgs."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(rsb_types())
    return ts


def rosbags_qos(q: dict) -> Qos:
    """rosbags Qos record of a QOS entry of rsb_common.topics (for the bag's offered_qos_profiles)."""
    default = QosTime(sec=0, nsec=0)    # rmw: 0 means the policy's default (infinite)
    return Qos(
        history=QosHistory.KEEP_LAST, depth=q["depth"],
        reliability=QosReliability.RELIABLE if q["reliability"] == "reliable" else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if q["durability"] == "transient_local" else QosDurability.VOLATILE,
        deadline=default, lifespan=default, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=default, avoid_ros_namespace_conventions=False,
    )


@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    first_ns: int | None
    last_ns: int | None

    @property
    def rate_hz(self) -> float | None:
        if self.count < 2 or self.first_ns is None or self.last_ns == self.first_ns:
            return None
        return (self.count - 1) / ((self.last_ns - self.first_ns) * 1e-9)


def summarize(bag: Path) -> dict:
    """Topics, types, counts, first/last stamps and duration of a bag (reads every record's header only)."""
    bag = Path(bag)
    with open_reader(bag) as reader:
        topics = {c.topic: TopicInfo(c.topic, c.msgtype, 0, None, None) for c in reader.connections}
        for conn, stamp, _ in reader.messages():
            t = topics[conn.topic]
            t.count += 1
            t.first_ns = stamp if t.first_ns is None else min(t.first_ns, stamp)
            t.last_ns = stamp if t.last_ns is None else max(t.last_ns, stamp)
        storage = "mcap" if any(bag.glob("*.mcap")) else "sqlite3"
        return {"path": str(bag), "storage": storage, "messages": reader.message_count,
                "start_ns": reader.start_time, "end_ns": reader.end_time,
                "duration_s": reader.duration * 1e-9 if reader.message_count else 0.0,
                "topics": sorted(topics.values(), key=lambda t: t.name)}


def format_summary(s: dict) -> str:
    lines = [f"bag:       {s['path']}", f"storage:   {s['storage']}",
             f"duration:  {s['duration_s']:.3f} s", f"messages:  {s['messages']}",
             f"topics:    {len(s['topics'])}", ""]
    width = max([len(t.name) for t in s["topics"]] + [5])
    twidth = max([len(t.type) for t in s["topics"]] + [4])
    lines.append(f"{'topic':<{width}}  {'type':<{twidth}}  {'count':>7}  {'rate Hz':>8}")
    for t in s["topics"]:
        rate = f"{t.rate_hz:8.2f}" if t.rate_hz is not None else "       -"
        lines.append(f"{t.name:<{width}}  {t.type:<{twidth}}  {t.count:>7}  {rate}")
    return "\n".join(lines)


# What rosbags raises on a damaged file (found by tests/test_fuzz.py): its own errors, and on a corrupt length or
# string field a huge allocation, an index overflow, a short unpack or a bad UTF-8 name. No metadata.yaml: the
# recorder never closed the bag.
DAMAGE = (AnyReaderError, ReaderError, FileNotFoundError, MemoryError, OverflowError, struct.error, UnicodeDecodeError)


class _Reader:
    """An open AnyReader whose messages() turns damage met while reading into DamagedBag."""

    def __init__(self, reader, bag: Path):
        self._reader, self._bag = reader, bag

    def __getattr__(self, name):
        return getattr(self._reader, name)

    def messages(self, *args, **kwargs):
        try:
            yield from self._reader.messages(*args, **kwargs)
        except DAMAGE as exc:
            raise open_error(self._bag, exc) from None


@contextmanager
def open_reader(bag: Path):
    """rosbags' AnyReader of the bag, open; a bag it cannot open or read to its end (cut short, corrupt) raises
    DamagedBag in one line."""
    try:
        reader = AnyReader([Path(bag)], default_typestore=typestore())
        reader.open()
    except DAMAGE as exc:
        raise open_error(Path(bag), exc) from None
    try:
        yield _Reader(reader, Path(bag))
    finally:
        reader.close()


class DamagedBag(ValueError):
    """A bag that cannot be opened (a crash or a full disk cut it short): the message says what and what to do."""


def open_error(bag: Path, exc: Exception) -> DamagedBag:
    """The one-line error for a bag rosbags cannot open."""
    hint = (f"; `rsb bag recover {bag} OUT` rewrites its readable records into a new bag"
            if any(Path(bag).glob("*.mcap")) else "")
    what = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return DamagedBag(f"{bag}: the bag cannot be read ({what}){hint}")


def recover(src: Path, dst: Path) -> dict:
    """Rewrite every complete record of an MCAP bag cut short into a new bag at dst, as `mcap recover` does: the
    schemas, channels (with their QoS) and messages, in file order, up to the first incomplete record. Returns
    {'messages', 'topics', 'stopped'}: stopped names where and why the reading ended (None: the whole file)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos

    src, dst = Path(src), Path(dst)
    files = sorted(src.glob("*.mcap"))
    if not files:
        raise DamagedBag(f"{src}: no .mcap file to recover (only MCAP bags can be recovered)")
    if dst.exists():
        raise DamagedBag(f"{dst}: already exists (recover writes a new bag)")
    ts = typestore()
    writer = Writer(dst, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    count, stopped = 0, None
    try:
        for f in files:
            schemas, channels, conns = {}, {}, {}
            with f.open("rb") as fh:
                try:
                    for rec in StreamReader(fh).records:
                        if isinstance(rec, Schema):
                            schemas[rec.id] = rec
                        elif isinstance(rec, Channel):
                            channels[rec.id] = rec
                        elif isinstance(rec, Message):
                            conn = conns.get(rec.channel_id)
                            if conn is None:
                                ch = channels[rec.channel_id]
                                qos = parse_qos(ch.metadata.get("offered_qos_profiles", "")) \
                                    if ch.metadata.get("offered_qos_profiles") else []
                                conn = conns[rec.channel_id] = writer.add_connection(
                                    ch.topic, schemas[ch.schema_id].name, typestore=ts, offered_qos_profiles=qos)
                            writer.write(conn, rec.log_time, rec.data)
                            count += 1
                except (McapError, EOFError, ValueError, KeyError) as exc:
                    stopped = f"{f.name} at byte {fh.tell()}: {type(exc).__name__}: {exc}"
    finally:
        writer.close()
    return {"messages": count, "topics": len({c.topic for c in writer.connections}), "stopped": stopped}
