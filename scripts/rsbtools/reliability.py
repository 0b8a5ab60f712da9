"""`rsb reliability`: run the fault suite (pytest -m faults) and print one table of what each fault did.

Each fault test prints a RELIABILITY line (tests/runhelpers.report): the fault, the expected reaction, the
measured reaction time, the largest distance a barrel moved after the fault, the contacts, and the verdict.
"""
from __future__ import annotations

import json
import subprocess
import sys
from datetime import date

from . import paths

MARK = "RELIABILITY "


def rows_from(output: str) -> list:
    """The RELIABILITY rows in a pytest -s output."""
    return [json.loads(line[line.index(MARK) + len(MARK):]) for line in output.splitlines() if MARK in line]


def table(rows: list) -> str:
    def fmt(v, unit, scale=1.0, digits=2):
        return "-" if v is None else f"{v * scale:.{digits}f} {unit}"
    head = ("fault", "expected reaction", "reaction", "moved after", "contacts", "verdict")
    body = [(r["fault"], r["expected"], fmt(r.get("reaction_s"), "s"), fmt(r.get("moved_m"), "cm", 100.0, 1),
             str(r.get("collisions", "-")), "pass" if r["ok"] else "FAIL") for r in rows]
    widths = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
    lines = ["| " + " | ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)) + " |",
             "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    lines += ["| " + " | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) + " |" for row in body]
    return "\n".join(lines)


def main_reliability(args) -> int:
    cmd = [sys.executable, "-m", "pytest", "-m", "faults", "-s", "-q", "-p", "no:cacheprovider", *args.pytest_args]
    proc = subprocess.run(cmd, cwd=paths.REPO, capture_output=True, text=True)
    rows = rows_from(proc.stdout)
    tail = [ln for ln in proc.stdout.splitlines() if " passed" in ln or " failed" in ln or "error" in ln.lower()]
    if not rows:
        print(proc.stdout[-3000:], proc.stderr[-3000:], sep="\n", file=sys.stderr)
        print("rsb reliability: error: no fault test reported a figure", file=sys.stderr)
        return 1
    print(f"fault suite, {date.today().isoformat()} ({tail[-1].strip('= ') if tail else 'pytest'}):")
    print(table(rows))
    ok = proc.returncode == 0 and all(r["ok"] for r in rows)
    if not ok:
        print(proc.stdout[-4000:], file=sys.stderr)
    return 0 if ok else 1
