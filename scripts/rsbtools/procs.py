"""Child processes of a run: start each in its own session, stream its output with a name prefix, stop it by PID.

Stopping escalates SIGINT -> SIGTERM -> SIGKILL, each sent to the child's PID and waited for.
Every child also gets PR_SET_PDEATHSIG(SIGTERM), so it cannot outlive a supervisor that was
itself killed.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

PR_SET_PDEATHSIG = 1
_libc = ctypes.CDLL(None, use_errno=True)


def child_setup() -> None:   # runs in the child between fork and exec (also the test bed's radio)
    _libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    # A shell starts background jobs with SIGINT ignored, and an ignored signal survives exec: the
    # nodes would not hear stop_all's SIGINT when rsb itself runs under nohup or `&`.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Child:
    def __init__(self, name: str, argv: list[str], env: dict, log_dir: Path, echo=True):
        self.name, self.argv = name, [str(a) for a in argv]
        self.log_path = Path(log_dir) / f"{name}.log"
        self._log = open(self.log_path, "w", buffering=1)
        self.proc = subprocess.Popen(self.argv, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, preexec_fn=child_setup, text=True,
                                     # own session: a terminal Ctrl-C reaches only the supervisor
                                     start_new_session=True,
                                     errors="replace", bufsize=1)
        self.pid = self.proc.pid
        self.echo = echo
        self._pump = threading.Thread(target=self._stream, name=f"log-{name}", daemon=True)
        self._pump.start()

    def _stream(self) -> None:
        prefix = f"[{self.name}] "
        for line in self.proc.stdout:
            self._log.write(line)
            if self.echo:
                sys.stdout.write(prefix + line)
                sys.stdout.flush()
        self._log.close()

    def poll(self):
        return self.proc.poll()

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def signal(self, sig) -> None:
        if self.alive:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def tail(self, n=15) -> str:
        self._pump.join(timeout=1.0)
        try:
            return "".join(self.log_path.read_text(errors="replace").splitlines(True)[-n:])
        except OSError:
            return ""


_TICK = os.sysconf("SC_CLK_TCK")


def _stats():
    """(pid, fields after the command name) of every live process."""
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                stat = f.read()
        except OSError:             # ended meanwhile
            continue
        yield int(entry.name), stat[stat.rfind(")") + 2:].split()


def session_pids(session: int) -> list[int]:
    """The live processes of this session, zombies excluded."""
    return [pid for pid, rest in _stats() if int(rest[3]) == session and rest[0] != "Z"]


def session_cpu_seconds(sessions) -> dict:
    """CPU seconds (user + system, with reaped children's) of every live process in each of these sessions: a
    child started by Child leads its own session, so this counts its helpers (the planner's workers) too."""
    want = set(sessions)
    out = dict.fromkeys(want, 0.0)
    for _, rest in _stats():
        sid = int(rest[3])
        if sid in want:
            out[sid] += sum(int(v) for v in rest[11:15]) / _TICK
    return out


def stop_all(children, sigint_wait=5.0, sigterm_wait=3.0) -> dict:
    """Stop these children together: SIGINT, then SIGTERM, then SIGKILL, each by PID.

    Returns {name: how it ended} where how is 'exited', 'SIGINT', 'SIGTERM' or 'SIGKILL' (the
    signal that ended it) and the exit code in Child.proc.returncode.
    """
    ended = {c.name: "exited" for c in children if not c.alive}
    for sig, wait in ((signal.SIGINT, sigint_wait), (signal.SIGTERM, sigterm_wait), (signal.SIGKILL, 5.0)):
        live = [c for c in children if c.alive]
        if not live:
            break
        for c in live:
            c.signal(sig)
        deadline = time.monotonic() + wait
        for c in live:
            try:
                c.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                continue
            ended[c.name] = sig.name
    for c in children:
        c._pump.join(timeout=2.0)
    return ended
