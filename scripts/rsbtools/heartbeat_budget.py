"""Heartbeat rate budget (thesis 2.3.1): false watchdog trips per barrel-hour over a lossy, jittery radio.

A barrel trips (latched) when no new heartbeat has arrived for `timeout` s. Over a link that loses a
packet with probability `loss` and delays it by `delay` + U(-jitter, +jitter) (netem's model, and the
test bed's, rsbtools/radio_link.py), heartbeats sent every 1/rate s arrive out of order; the barrel
accepts only counters newer than the newest it has (rsb_barrel/radio_guard.py), so a late one is
dropped. Monte Carlo over `hours` of heartbeats: the number of gaps longer than the timeout between
accepted arrivals, per hour.

`python -m rsbtools.heartbeat_budget` prints the table for the issue-11 link (30 %, 200 +- 100 ms).
"""
from __future__ import annotations

import argparse

import numpy as np


def false_trips_per_hour(rate: float, timeout: float, loss: float, delay: float, jitter: float,
                         hours: float = 20.0, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    n = int(hours * 3600 * rate)
    sent = np.arange(n) / rate
    kept = rng.random(n) >= loss
    arrival = sent[kept] + delay + rng.uniform(-jitter, jitter, int(kept.sum()))
    accepted = arrival[arrival >= np.maximum.accumulate(arrival)]      # newer than every earlier counter heard
    return float(np.count_nonzero(np.diff(accepted) > timeout)) / hours


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="heartbeat_budget", description=__doc__.splitlines()[0])
    ap.add_argument("--loss", type=float, default=0.30)
    ap.add_argument("--delay", type=float, default=0.200)
    ap.add_argument("--jitter", type=float, default=0.100)
    ap.add_argument("--timeout", type=float, default=0.5, help="barrel.yaml heartbeat_timeout (s)")
    ap.add_argument("--hours", type=float, default=20.0)
    args = ap.parse_args(argv)
    print(f"false heartbeat trips per barrel-hour: loss {args.loss:.0%}, delay {args.delay * 1e3:.0f} +- "
          f"{args.jitter * 1e3:.0f} ms, timeout {args.timeout} s, {args.hours:g} h simulated per rate")
    for rate in (10, 15, 20, 25, 30, 40):
        print(f"  {rate:3d} Hz  {false_trips_per_hour(rate, args.timeout, args.loss, args.delay, args.jitter, args.hours):8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
