"""controller.reference.reference_stamp_s: which planner step a controller tick tracks, per command latency."""

from __future__ import annotations

import pytest

from centauro_payload_walk.controller.reference import MAX_COMMAND_LATENCY_TICKS, reference_stamp_s

DT, PLANNER_S = 0.005, 0.01


def _stamp_tick(tick: int, latency: int) -> int:
    stamp = reference_stamp_s(tick * DT, DT, PLANNER_S, latency) / DT
    assert stamp == pytest.approx(round(stamp), abs=1e-9)
    return round(stamp)


def test_without_latency_a_tick_tracks_the_last_planner_step_at_least_one_tick_before() -> None:
    assert [_stamp_tick(k, 0) for k in range(1, 7)] == [0, 0, 2, 2, 4, 4]


def test_with_latency_the_step_the_applying_tick_would_track_whole_planner_periods_older() -> None:
    assert [_stamp_tick(k, 1) for k in range(2, 8)] == [0, 0, 2, 2, 4, 4]  # L = 0's choice at k + 1, 10 ms older
    assert [_stamp_tick(k, 2) for k in range(2, 8)] == [0, 2, 2, 4, 4, 6]  # ... at k + 2, 10 ms older
    for latency in range(MAX_COMMAND_LATENCY_TICKS + 1):
        for tick in range(10, 30):
            stamp = _stamp_tick(tick, latency)
            assert stamp <= tick - 1  # published before the sensors of the tick (lockstep never holds for it)
            # the same phase as without latency, relative to the tick whose step the command drives
            assert (tick + latency - stamp) % 2 == (tick + latency - _stamp_tick(tick + latency, 0)) % 2
