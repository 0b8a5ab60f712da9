"""The fault suite across hosts (issue 11): sim, lead and every barrel on a network namespace of its own
(rsbtools.netbed), the lead and the barrels linked by an emulated radio with loss, delay and jitter, or cut.

Needs root, iproute2 and /dev/net/tun; skipped otherwise. Nothing here touches a real interface.
"""
from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rsb_common import topics
from rsb_msgs.msg import LeadState, SimEvent
from rsbtools import netbed, rosenv
from rsbtools.analysis import analyze

from conftest import REPO, RSB
from runhelpers import SCENARIO, bag_messages, report, wait_for_json

pytestmark = [pytest.mark.graph, pytest.mark.faults,
              pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None or not Path("/dev/net/tun").exists(),
                                 reason="needs root, iproute2 and /dev/net/tun for network namespaces")]

BARRELS = 5
REACTION_LIMIT = 0.6           # s: the barrel's heartbeat timeout and one control cycle (issue 11)
COMMAND_PERIOD = 5.0           # s, lead.yaml: the lead must stop the team within two of them
LOSSY = {"loss": 0.30, "delay": 0.200, "jitter": 0.100}     # issue 11: 30 % loss, 200 +- 100 ms


def _stamp(h) -> float:
    return h.stamp.sec + 1e-9 * h.stamp.nanosec


@pytest.fixture
def bed(tmp_path):
    with netbed.NetBed(BARRELS, tmp_path / "bed", tag=str(os.getpid() % 100000)) as b:
        yield b


def _start(bed, bag: Path, *extra):
    hosts = bed.hosts_file(range(1, BARRELS + 1))
    argv = bed.exec_argv("sim", [sys.executable, RSB, "run", SCENARIO, "--bag", bag, "--quiet", "--hosts", hosts,
                                 *map(str, extra)])
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


class Probe:
    """tests/multihost_probe.py in the simulator's namespace: when a barrel moves, and the sim time now."""

    def __init__(self, bed, domain_id: int, run_dir: Path, run):
        self.run = run
        env = rosenv.ros_env(run_dir, domain_id)
        profile = str(bed.profile("sim"))
        env.update(FASTRTPS_DEFAULT_PROFILES_FILE=profile, FASTDDS_DEFAULT_PROFILES_FILE=profile,
                   PYTHONPATH=os.pathsep.join([str(REPO / "tests"), str(REPO / "scripts")]))
        self.proc = subprocess.Popen(bed.exec_argv("sim", [sys.executable, REPO / "tests" / "multihost_probe.py",
                                                           domain_id, BARRELS]),
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        assert json.loads(self.proc.stdout.readline()).get("ready")

    def ask(self, req: str) -> dict:
        """The probe's answer; fails at once if the run ends first (select: no busy wait)."""
        self.proc.stdin.write(req + "\n")
        self.proc.stdin.flush()
        while not select.select([self.proc.stdout], [], [], 1.0)[0]:
            assert self.run.poll() is None, ("the run ended", self.run.communicate())
        return json.loads(self.proc.stdout.readline())

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def _root_links() -> list[str]:
    return sorted(link["ifname"] for link in json.loads(netbed.ip("-j", "link", "show").stdout))


def test_each_host_has_only_its_own_interfaces(tmp_path):
    root = _root_links()
    with netbed.NetBed(2, tmp_path / "bed", tag=f"i{os.getpid() % 100000}") as bed:
        assert _root_links() == root                # every device was made inside the bed's namespaces
        _check_hosts(bed)
    assert _root_links() == root
    assert not [ns for ns in netbed.ip("netns", "list").stdout.split() if ns.startswith(f"rsbi{os.getpid() % 100000}-")]


def _check_hosts(bed):
    for host in bed.hosts:
        expected = {"lo", "eth0"} | ({"radio0"} if host in bed.radio_hosts else set())
        assert set(bed.interfaces(host)) == expected, (host, bed.interfaces(host))
    xml = bed.profile("lead").read_text()
    assert "<type>SHM</type>" not in xml and f"<address>{bed.addr['lead']}</address>" in xml


def _wheel_zero_from(bag, barrel: int, after: float) -> tuple[float | None, float | None]:
    """(last time barrel drove after `after`, first time its wheel commands were 0 for good)."""
    last_drive, zero_from = None, None
    for _, _, m in bag_messages(bag, topics.barrel_topic(barrel, "wheel_cmd")):
        t = _stamp(m.header)
        if m.left or m.right:
            last_drive, zero_from = t, None
        elif zero_from is None:
            zero_from = t
    return (last_drive if last_drive is not None and last_drive > after else None), zero_from


def test_a_cut_radio_link_stops_that_barrel_and_the_lead_stops_the_team(tmp_path, bed):
    bag = tmp_path / "bag"
    proc = _start(bed, bag, "--duration", 600)
    info = wait_for_json(bag.parent / "bag.logs" / "run.json", proc)
    assert info, proc.communicate()
    cut = 2
    probe = Probe(bed, info["domain_id"], bag.parent / "bag.logs", proc)
    try:
        assert probe.ask(f"moving {cut}")["ok"], "barrel 2 never moved"
        t_cut = probe.ask("now")["t"]            # a lower bound of the sim time of the cut (it follows)
        bed.cut(f"barrel_{cut}")
        out, err = proc.communicate(timeout=300)
    finally:
        probe.close()
        if proc.poll() is None:
            proc.kill()
    stats = bed.stats()["links"][f"barrel_{cut}"]
    assert stats["lost"] > 0 and stats["loss"] == 1.0, stats
    assert proc.returncode == 1 and "deployment not completed: stopped" in err, (out[-2000:], err[-3000:])

    drove, t_zero = _wheel_zero_from(bag, cut, t_cut)
    assert drove is not None, "the barrel was not moving when its link was cut"
    reaction = t_zero - t_cut
    states = [(t * 1e-9, m) for _, t, m in bag_messages(bag, topics.LEAD_STATE)]
    stopped = next((t, m) for t, m in states if m.phase == LeadState.PHASE_STOPPED)
    lead_reaction = stopped[0] - t_cut
    assert f"barrel {cut}" in stopped[1].reason, stopped[1].reason
    truth = [(_stamp(m.header), np.array([(p.position.x, p.position.y) for p in m.poses]))
             for _, _, m in bag_messages(bag, topics.GROUND_TRUTH)]
    at_zero = next(xy for t, xy in truth if t >= t_zero)
    moved = float(np.hypot(*(truth[-1][1][cut - 1] - at_zero[cut - 1])))
    contacts = sum(1 for _, _, e in bag_messages(bag, topics.SIM_EVENTS) if e.kind == SimEvent.CONTACT)
    others = [_wheel_zero_from(bag, i, t_cut)[1] for i in range(1, BARRELS + 1) if i != cut]
    ok = (reaction <= REACTION_LIMIT and lead_reaction <= 2 * COMMAND_PERIOD and moved <= 0.02 and contacts == 0
          and all(t is not None for t in others))
    report("one barrel's radio link cut (multi-host)", "that barrel's wheels at 0 within 0.6 s; the lead stops the "
           f"team within 2 periods (took {lead_reaction:.1f} s: {stopped[1].reason})", reaction, moved, contacts, ok)
    assert reaction <= REACTION_LIMIT, reaction
    assert lead_reaction <= 2 * COMMAND_PERIOD, (lead_reaction, stopped[1].reason)
    assert moved <= 0.02 and contacts == 0, (moved, contacts)
    assert all(t is not None for t in others), others          # the team stopped too


def _deploy(bed, bag: Path) -> tuple[dict, float]:
    t0 = time.monotonic()
    proc = _start(bed, bag, "--duration", 900)
    out, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, (out[-2000:], err[-3000:])
    return analyze(bag)["figures"], time.monotonic() - t0


def test_the_closure_completes_over_a_lossy_radio(tmp_path, bed):
    clean, clean_wall = _deploy(bed, tmp_path / "clean")
    for i in range(1, BARRELS + 1):
        bed.impair(f"barrel_{i}", **LOSSY)
    before = bed.stats()["links"]
    lossy, lossy_wall = _deploy(bed, tmp_path / "lossy")
    stats = {h: {k: v - before[h][k] for k, v in s.items() if k in ("sent", "lost", "delivered")}
             for h, s in bed.stats()["links"].items()}       # the packets of the lossy run
    measured_loss = sum(s["lost"] for s in stats.values()) / max(1, sum(s["sent"] for s in stats.values()))
    ok = (lossy["max_final_error_m"] <= 0.10 and lossy["collisions"] == 0 and lossy["work_area_violations"] == 0)
    report("30 % loss, 200 ± 100 ms on every barrel link (multi-host)",
           f"completes, final error <= 10 cm, no violation; {lossy['completion_time_s']:.1f} s vs "
           f"{clean['completion_time_s']:.1f} s clean (loss measured {measured_loss * 100:.1f} %)",
           None, lossy["max_final_error_m"], lossy["collisions"], ok)
    print(f"MULTIHOST clean {clean['completion_time_s']:.1f} s ({clean_wall:.0f} s wall), lossy "
          f"{lossy['completion_time_s']:.1f} s ({lossy_wall:.0f} s wall), final error {clean['max_final_error_m']:.3f} / "
          f"{lossy['max_final_error_m']:.3f} m, radio {json.dumps(stats)}")
    assert 0.25 <= measured_loss <= 0.35, stats
    assert lossy["max_final_error_m"] <= 0.10, lossy
    assert lossy["collisions"] == 0 and lossy["work_area_violations"] == 0, lossy
