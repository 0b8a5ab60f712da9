"""A bag cut short (a crash, a full disk): `rsb info`, `analyze` and `play` say what is wrong in one line, and `rsb bag
recover` rewrites every readable record into a valid bag."""
from __future__ import annotations

import shutil

from rsbtools.bag import open_reader, typestore

from conftest import rsb

N_MESSAGES = 3000
PAYLOAD = 1500          # bytes per message: about 4.5 MB, several of the writer's 1 MiB chunks


def _write_bag(path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = typestore()
    String = ts.types["std_msgs/msg/String"]
    with Writer(path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        for k in range(N_MESSAGES):
            w.write(conn, 1_000_000 * (k + 1), ts.serialize_cdr(String(data=f"{k:06d}" + "x" * PAYLOAD),
                                                                  "std_msgs/msg/String"))


def _messages(bag):
    with open_reader(bag) as reader:
        return [(stamp, bytes(raw)) for _, stamp, raw in reader.messages()]


def test_truncated_bag_gets_a_one_line_error_and_recovers(tmp_path):
    whole, cut, out = tmp_path / "whole", tmp_path / "cut", tmp_path / "recovered"
    _write_bag(whole)
    shutil.copytree(whole, cut)
    mcap = next(cut.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])                       # cut to half its size
    for cmd in (("info", cut), ("analyze", cut), ("play", cut)):
        proc = rsb(*cmd)
        assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "cannot be read" in lines[0] and "rsb bag recover" in lines[0], lines
    proc = rsb("bag", "recover", cut, out)
    assert proc.returncode == 0, proc.stderr
    got = _messages(out)
    # every complete chunk of the first half is back, in order, byte for byte; the cut one is not
    assert N_MESSAGES // 4 < len(got) < N_MESSAGES // 2
    assert got == _messages(whole)[: len(got)]
    assert f"{len(got)} messages on 1 topics" in proc.stdout and "reading stopped at" in proc.stdout
    info = rsb("info", out)
    assert info.returncode == 0 and f"{len(got)}" in info.stdout
    again = rsb("bag", "recover", cut, out)
    assert again.returncode == 1 and "already exists" in again.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    nothing = rsb("bag", "recover", empty, tmp_path / "x")
    assert nothing.returncode == 1 and "no .mcap file" in nothing.stderr and not (tmp_path / "x").exists()
