"""cr_sim.realtime.CommandTiming: the realtime simulator's figures of its wheel commands."""
from cr_sim.realtime import CommandTiming, Samples
import numpy as np
import pytest


def test_samples_keep_the_last_ones_in_a_ring():
    s = Samples(4)
    assert len(s) == 0 and s.values().size == 0
    for v in range(1, 7):
        s.append(v)
    assert len(s) == 4 and s.count == 6
    assert sorted(s.values().tolist()) == [3, 4, 5, 6]


def test_summary_gives_latency_period_jitter_and_apply_time_in_ms():
    t = CommandTiming(keep=1000)
    assert t.summary() == {}
    now = 0
    for k in range(500):
        now += 200_000_000 + (1_000_000 if k % 100 == 0 else 0)    # one late in a hundred
        t.command(now, now - 5_000_000, 300_000)
    s = t.summary()
    assert s['latency_p50_ms'] == pytest.approx(5.0)
    assert s['period_mean_ms'] == pytest.approx(200.0, abs=0.02)
    assert s['period_jitter_p99_ms'] == pytest.approx(
        np.percentile([1.0 if k % 100 == 0 else 0.0 for k in range(1, 500)], 99), abs=1e-6)
    assert s['apply_p50_ms'] == s['apply_p99_ms'] == pytest.approx(0.3)
    assert s['commands'] == 500 and s['commands_of_no_frame'] == 0
    # the periods farthest from 200 ms (the first of equals), when they ended: sim s,
    # period, since the trial's start (0 here), latency
    late = [200_000_000 * (k + 1) + 1_000_000 * (k // 100 + 1) for k in (300, 200, 100)]
    assert s['worst_periods'] == str([[round(t / 1e9, 3), 201.0, round(t / 1e6, 1), 5.0]
                                      for t in late])
    t.new_trial()                 # the pause before the next trial is not a period
    t.command(now + 10_000_000_000, now + 10_000_000_000 - 5_000_000)
    assert t.summary()['period_mean_ms'] == pytest.approx(200.0, abs=0.02)
