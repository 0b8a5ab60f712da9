"""The barrel's command-latency log: percentiles over the newest samples, bounded memory, bad samples ignored."""
import math

import numpy as np
import pytest

from rsb_barrel.command_latency import LatencyLog


def test_percentiles_match_numpy_on_the_newest_samples():
    log = LatencyLog(capacity=1000)
    rng = np.random.default_rng(3)
    x = rng.exponential(0.01, 2500)
    for v in x:
        log.add("k", float(v))
    s = log.summary("k")
    newest = x[-1000:] * 1e3
    assert s["count"] == 2500
    assert s["p50_ms"] == pytest.approx(np.percentile(newest, 50))
    assert s["p99_ms"] == pytest.approx(np.percentile(newest, 99))
    assert s["max_ms"] == pytest.approx(newest.max())


def test_kinds_are_separate_and_an_empty_kind_has_no_figures():
    log = LatencyLog(capacity=4)
    log.add("a", 0.002)
    log.add("b", 0.004)
    log.add("a", float("nan"))          # ignored
    assert log.summary("a")["count"] == 1 and log.summary("a")["p50_ms"] == pytest.approx(2.0)
    assert log.summary("b")["max_ms"] == pytest.approx(4.0)
    empty = log.summary("c")
    assert empty["count"] == 0 and math.isnan(empty["p99_ms"])
    assert log.kinds() == ["a", "b"]


def test_capacity_must_be_positive():
    with pytest.raises(ValueError, match="capacity"):
        LatencyLog(capacity=0)
