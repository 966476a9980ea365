"""Loop-time statistics every node reports on /diagnostics (ROS-free)."""

from __future__ import annotations

import time
from collections import deque

import numpy as np


class LoopStats:
    """Rolling window of loop durations plus counters of deadline misses and rejected inputs."""

    def __init__(self, period_s: float, window: int = 2000) -> None:
        if period_s <= 0.0:
            raise ValueError(f"period_s must be positive, got {period_s}")
        self.period_s = period_s
        self._durations_s: deque[float] = deque(maxlen=window)
        self.iterations = 0
        self.deadline_misses = 0
        self.rejected_inputs = 0

    def record(self, duration_s: float) -> None:
        self._durations_s.append(duration_s)
        self.iterations += 1
        if duration_s > self.period_s:
            self.deadline_misses += 1

    def reject(self) -> None:
        self.rejected_inputs += 1

    def summary(self) -> dict[str, float]:
        """p50/p99/max loop time in ms over the window, and the counters."""
        if self._durations_s:
            durations_ms = 1e3 * np.fromiter(self._durations_s, dtype=float)
            p50, p99 = np.percentile(durations_ms, [50, 99])
            worst = float(durations_ms.max())
        else:
            p50 = p99 = worst = 0.0
        return {
            "loop_time_p50_ms": float(p50),
            "loop_time_p99_ms": float(p99),
            "loop_time_max_ms": worst,
            "period_ms": 1e3 * self.period_s,
            "iterations": float(self.iterations),
            "deadline_misses": float(self.deadline_misses),
            "rejected_inputs": float(self.rejected_inputs),
        }


class LoopPhases:
    """Where one loop iteration's time goes, phase by phase: wall time and the thread's CPU time of each.

    `begin()` at the start of an iteration, `mark(name)` at the end of each phase (the time since the previous mark
    or `begin`; a phase not marked in an iteration counts 0), `end()` once the iteration is over. A phase whose wall
    time exceeds its CPU time waited (for a core, or in a blocking call); one whose CPU time is large computes too
    long. An iteration's times are summed in Python floats and go into the window's array in one assignment at
    `end`; the summary is one percentile call over all phases (it runs in the loop's thread, between iterations)."""

    def __init__(self, names: tuple[str, ...], window: int = 2000) -> None:
        self.names = names
        self._row = {name: i for i, name in enumerate(names)}
        self._window_wall = np.zeros((len(names) + 1, window))  # rows: the phases, then the whole iteration
        self._window_cpu = np.zeros_like(self._window_wall)
        self._count = 0
        self._wall = [0.0] * (len(names) + 1)  # this iteration's
        self._cpu = [0.0] * (len(names) + 1)
        self._began = (0.0, 0.0)
        self._last = (0.0, 0.0)
        self._open = False

    def begin(self) -> None:
        self._wall = [0.0] * len(self._wall)
        self._cpu = [0.0] * len(self._cpu)
        self._began = self._last = (time.perf_counter(), time.thread_time())
        self._open = True

    def mark(self, name: str) -> None:
        """End of phase `name` (outside begin .. end, e.g. on a path that is not the loop's: ignored)."""
        if not self._open:
            return
        now = (time.perf_counter(), time.thread_time())
        row = self._row[name]
        self._wall[row] += now[0] - self._last[0]
        self._cpu[row] += now[1] - self._last[1]
        self._last = now

    def end(self) -> None:
        if not self._open:
            return
        self._wall[-1] = self._last[0] - self._began[0]
        self._cpu[-1] = self._last[1] - self._began[1]
        column = self._count % self._window_wall.shape[1]
        self._window_wall[:, column] = self._wall
        self._window_cpu[:, column] = self._cpu
        self._count += 1
        self._open = False

    def summary(self) -> dict[str, float]:
        """p50 / p99 of each phase's (and the whole iteration's, "total") wall and CPU time [ms] over the window:
        phase_<name>_p50_ms, phase_<name>_p99_ms, phase_<name>_cpu_p50_ms, phase_<name>_cpu_p99_ms (0 before the
        first iteration)."""
        n = min(self._count, self._window_wall.shape[1])
        values: dict[str, float] = {}
        for suffix, times in (("", self._window_wall), ("_cpu", self._window_cpu)):
            p50, p99 = np.percentile(times[:, :n], [50, 99], axis=1) if n else np.zeros((2, len(times)))
            for i, name in enumerate((*self.names, "total")):
                values[f"phase_{name}{suffix}_p50_ms"] = 1e3 * float(p50[i])
                values[f"phase_{name}{suffix}_p99_ms"] = 1e3 * float(p99[i])
        return values
