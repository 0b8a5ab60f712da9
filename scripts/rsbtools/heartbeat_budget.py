"""Heartbeat and status rate budget (thesis 2.3.1): false link alarms per barrel-hour over a lossy, jittery radio.

The same silence model serves both directions of the radio. A barrel trips (latched) when no new heartbeat has arrived for `timeout` s. Over a link that loses a
packet with probability `loss` and delays it by `delay` + U(-jitter, +jitter) (netem's model, and the
test bed's, rsbtools/radio_link.py), heartbeats sent every 1/rate s arrive out of order; the barrel
accepts only counters newer than the newest it has (rsb_barrel/radio_guard.py), so a late one is
dropped. The lead judges a barrel's radio link lost when no authentic BarrelStatus (best effort, status_rate)
has arrived for link_timeout s; it drops a status older than the newest too. Monte Carlo over `hours` of
messages: the number of gaps longer than the timeout between accepted arrivals, per hour.

`python -m rsbtools.heartbeat_budget` prints both tables for the issue-11 link (30 %, 200 +- 100 ms).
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
    link = (args.loss, args.delay, args.jitter)
    print(f"false heartbeat trips per barrel-hour: loss {args.loss:.0%}, delay {args.delay * 1e3:.0f} +- "
          f"{args.jitter * 1e3:.0f} ms, timeout {args.timeout} s, {args.hours:g} h simulated per rate")
    for rate in (10, 15, 20, 25, 30, 40):
        print(f"  {rate:3d} Hz  {false_trips_per_hour(rate, args.timeout, *link, args.hours):8.3f}")
    hours = 50 * args.hours
    timeouts = (3.0, 4.0, 5.0)
    print(f"false link-loss alarms per barrel-hour (status_rate x link_timeout), {hours:g} h simulated per cell")
    print("  rate   " + "".join(f"{t:>9g} s" for t in timeouts))
    for rate in (2, 3, 4, 5):
        print(f"  {rate:3d} Hz " + "".join(f"{false_trips_per_hour(rate, t, *link, hours):11.4f}" for t in timeouts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
