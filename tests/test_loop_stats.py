"""The control loop's timing figures (fmon/agent/loop_stats.py)."""

from __future__ import annotations

import time

import pytest

from fmon.agent.loop_stats import PeriodStats


def test_periods_are_start_to_start_and_late_is_after_the_schedule() -> None:
    stats = PeriodStats()
    # scheduled every 0.1 s; the third start is 40 ms late, the fourth back on time
    for now, scheduled in [(0.0, 0.0), (0.1, 0.1), (0.24, 0.2), (0.3, 0.3), (0.4, 0.4)]:
        stats.tick(now, scheduled)
    assert stats.periods == pytest.approx([0.1, 0.14, 0.06, 0.1])
    assert stats.late == pytest.approx([0.0, 0.04, 0.0, 0.0])
    summary = stats.summary(0.1)
    assert summary["steps"] == 4
    assert summary["max_ms"] == pytest.approx(140.0)
    assert summary["p50_ms"] == pytest.approx(100.0)
    worst = summary["worst"]
    assert [ms for _, ms in worst] == [140.0, 100.0, 100.0, 60.0]
    assert all(abs(t - time.time()) < 60.0 for t, _ in worst)  # unix times of the ends


def test_no_periods_yet() -> None:
    stats = PeriodStats()
    stats.tick(5.0, 5.0)
    assert stats.summary(0.1) == {"nominal_ms": 100.0, "steps": 0}
