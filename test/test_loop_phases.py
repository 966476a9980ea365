"""LoopPhases: a loop's time phase by phase, wall and thread CPU (ROS-free, tier 1)."""

from __future__ import annotations

import time

import pytest

from centauro_payload_walk.loop_stats import LoopPhases


def _spin(seconds: float) -> None:
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_each_phase_gets_its_own_time_and_waiting_is_wall_not_cpu() -> None:
    phases = LoopPhases(("compute", "wait"))
    for _ in range(5):
        phases.begin()
        _spin(0.004)
        phases.mark("compute")
        time.sleep(0.004)
        phases.mark("wait")
        phases.end()
    values = phases.summary()
    assert values["phase_compute_cpu_p50_ms"] == pytest.approx(4.0, abs=1.5)
    assert values["phase_compute_p50_ms"] >= values["phase_compute_cpu_p50_ms"] - 0.1
    assert values["phase_wait_p50_ms"] >= 3.5  # slept: wall time ...
    assert values["phase_wait_cpu_p50_ms"] < 1.0  # ... and next to no CPU
    assert values["phase_total_p50_ms"] == pytest.approx(values["phase_compute_p50_ms"] + values["phase_wait_p50_ms"],
                                                         rel=0.2)


def test_marks_outside_an_iteration_are_ignored() -> None:
    phases = LoopPhases(("a",))
    phases.mark("a")  # before any begin: e.g. the tick-0 publish of a reset, not a loop step
    assert phases.summary()["phase_a_p99_ms"] == 0.0
    phases.begin()
    phases.mark("a")
    phases.end()
    phases.mark("a")  # after end
    assert phases.summary()["phase_a_p99_ms"] > 0.0
    phases.begin()  # an iteration without the mark: that phase counts 0 there
    phases.end()
    assert phases.summary()["phase_a_p50_ms"] > 0.0 and phases._window_wall[0, 1] == 0.0
    assert set(phases.summary()) == {f"phase_{n}{s}_{p}_ms" for n in ("a", "total") for s in ("", "_cpu")
                                     for p in ("p50", "p99")}
