"""sim_bridge/missed_ticks.py: a real-time miss split by cause, the timer's lateness (ROS-free)."""

from __future__ import annotations

import pytest

from sim_bridge.missed_ticks import MissedTicks

DT = 0.005


def test_a_miss_is_late_or_never_answered_and_the_timer_lateness_is_against_the_grid() -> None:
    misses = MissedTicks(DT)
    misses.step(10.0, 0.0, missed=False)
    misses.step(10.0 + DT + 0.001, DT, missed=True)  # 1 ms late; the command of the tick before is not in
    misses.arrived(10.0 + DT + 0.004, DT)  # ... it comes 3 ms after the step that needed it
    misses.step(10.0 + 2 * DT, 2 * DT, missed=True)  # on time; its command never comes
    misses.step(10.0 + 4 * DT + 0.0005, 4 * DT, missed=False)  # the slot at 3 DT was skipped
    misses.arrived(10.0 + 4 * DT + 0.001, 5 * DT)  # not a missed one: no effect
    summary = misses.summary(missed_ticks=2)
    assert summary["missed_ticks_command_late"] == 1 and summary["missed_ticks_command_never"] == 1
    assert summary["late_command_p50_ms"] == pytest.approx(3.0)
    assert summary["timer_skipped_periods"] == 1
    assert misses.timer_lateness.summary()["loop_time_max_ms"] == pytest.approx(1.0)
    assert misses.timer_lateness.iterations == 4
