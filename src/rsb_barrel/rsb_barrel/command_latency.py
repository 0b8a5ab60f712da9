"""Lead-to-barrel command latency (thesis 2.3: the lead's commands must reach the barrel within its control period): a bounded log and its percentiles."""
from __future__ import annotations

import numpy as np


class LatencyLog:
    """The newest `capacity` latencies (s) of each kind in ring buffers; summary() gives count, median, p99 and max."""

    def __init__(self, capacity: int = 4096):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._buf: dict[str, np.ndarray] = {}
        self._n: dict[str, int] = {}

    def add(self, kind: str, latency_s: float) -> None:
        """Log one latency of this kind (s); a non-finite one is ignored."""
        if not np.isfinite(latency_s):
            return
        buf = self._buf.get(kind)
        if buf is None:
            buf = self._buf[kind] = np.empty(self.capacity)
            self._n[kind] = 0
        buf[self._n[kind] % self.capacity] = latency_s
        self._n[kind] += 1

    def summary(self, kind: str) -> dict:
        """{count (all time), p50_ms, p99_ms, max_ms} over the newest `capacity` samples; NaNs when there are none."""
        n = self._n.get(kind, 0)
        if n == 0:
            return {"count": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
        x = self._buf[kind][:min(n, self.capacity)] * 1e3
        p50, p99 = np.percentile(x, [50, 99])
        return {"count": n, "p50_ms": float(p50), "p99_ms": float(p99), "max_ms": float(x.max())}

    def kinds(self) -> list[str]:
        return sorted(self._buf)
