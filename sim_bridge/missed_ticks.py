"""Real time: why a step ran without its command, from the simulator's side (ROS-free).

A real-time step at tick k applies the command stamped t_{k-L}; when that command is not in, the step holds the
last one and the tick counts as missed. Per miss this tells whether the command came afterwards (and how late,
wall clock, against the step that needed it) or never (the controller skipped that tick: its joint-state queue
is one deep in real time, so a controller running late answers the newest tick only), and how late each step's
timer callback began against the wall-clock grid of the control period (the simulator's own lateness: the command
had that much less time). The three causes a miss can have: the simulator late, the loop's round trip (compute +
transport + run-queue wait, which bench_graph splits per node) too slow for its window, a tick never answered.
"""

from __future__ import annotations

import math

from centauro_payload_walk.loop_stats import LoopStats

_STAMP_DIGITS = 6
_KEPT = 64  # misses whose command may still come (older ones count as never answered)


class MissedTicks:
    """Call `step` at each real-time step's beginning and `arrived` for each command that comes in."""

    def __init__(self, control_period_s: float) -> None:
        self.control_period_s = control_period_s
        self.timer_lateness = LoopStats(control_period_s)  # step start after its slot on the wall-clock grid
        self.command_lateness = LoopStats(control_period_s)  # a missed command's arrival after the step needing it
        self.skipped_periods = 0  # grid slots the timer never fired in (the simulator fell behind the wall clock)
        self.arrived_late = 0
        self._grid_start_s: float | None = None
        self._last_slot = -1
        self._missed: dict[float, float] = {}  # stamp of a missed command -> wall time of the step that needed it

    def step(self, now_wall_s: float, due_stamp_s: float, missed: bool) -> None:
        if self._grid_start_s is None:
            self._grid_start_s = now_wall_s
        elapsed = (now_wall_s - self._grid_start_s) / self.control_period_s
        slot = math.floor(elapsed + 1e-9)
        self.skipped_periods += max(0, slot - self._last_slot - 1)
        self._last_slot = max(slot, self._last_slot)
        self.timer_lateness.record((elapsed - slot) * self.control_period_s)
        if missed:
            self._missed[round(due_stamp_s, _STAMP_DIGITS)] = now_wall_s
            while len(self._missed) > _KEPT:
                del self._missed[next(iter(self._missed))]

    def arrived(self, now_wall_s: float, stamp_s: float) -> None:
        needed_at = self._missed.pop(round(stamp_s, _STAMP_DIGITS), None)
        if needed_at is not None:
            self.arrived_late += 1
            self.command_lateness.record(now_wall_s - needed_at)

    def summary(self, missed_ticks: int) -> dict[str, float]:
        """For /diagnostics: the misses split by cause, the timer's and the late commands' lateness [ms]."""
        timer, late = self.timer_lateness.summary(), self.command_lateness.summary()
        return {
            "missed_ticks_command_late": float(self.arrived_late),
            "missed_ticks_command_never": float(max(0, missed_ticks - self.arrived_late)),
            "late_command_p50_ms": late["loop_time_p50_ms"],
            "late_command_p99_ms": late["loop_time_p99_ms"],
            "timer_lateness_p50_ms": timer["loop_time_p50_ms"],
            "timer_lateness_p99_ms": timer["loop_time_p99_ms"],
            "timer_skipped_periods": float(self.skipped_periods),
        }
