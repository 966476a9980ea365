"""Degraded modes: the named safe behaviours a node switches to when an input falls silent (ROS-free).

A node declares its modes (which input, how serious, what it does meanwhile), detects silence with one
`SilenceDetector` per input and tells `DegradedModes` which modes are active at each check. The tracker knows since
when each mode is active, how often it was entered and how long it lasted in all, and returns the entry and exit
events so the node logs each once. Nodes publish `diagnostic_values()` on /diagnostics; the analyzer sums the
`degraded_<mode>_time_s` counters into the judged metrics (analysis/run_analysis.py).

Silence is "a few missed periods", never a fixed wait per step: an input is silent once `max_missed_periods` of
its periods passed without it, on the clock that still runs when it is gone. Inputs that carry sim-time stamps are
judged on the sim time of the node's own trigger (the joint states): a dead upstream node lets sim time run on in
lockstep (the simulator stops waiting for it after one timeout), so its silence shows in sim time. The sensors
themselves are judged on the wall clock: when the simulator is gone, sim time stops with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum

from centauro_payload_walk.errors import ConfigError


class Level(IntEnum):
    """Severity, numerically as diagnostic_msgs/DiagnosticStatus (OK 0, WARN 1, ERROR 2)."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class DegradedMode:
    name: str  # e.g. "no_estimate"; diagnostics keys are degraded_<name>_*
    input: str  # the silent input (contract key of its topic)
    level: Level
    behaviour: str  # what the node does while in this mode
    clock: str = "sim"  # the clock of its silence and times: "sim", or "wall" (since the node started)


@dataclass
class SilenceDetector:
    """Silent once `max_missed_periods` periods of `period_s` passed since the input was last heard.

    Counting starts when the input is first heard: before that the node is starting (it says what it waits for),
    not degraded.
    """

    period_s: float
    max_missed_periods: float
    last_heard_s: float | None = None

    def __post_init__(self) -> None:
        if not (self.period_s > 0.0 and math.isfinite(self.period_s)):
            raise ConfigError("period_s", f"must be finite and > 0, got {self.period_s}")
        if not (self.max_missed_periods > 0.0 and math.isfinite(self.max_missed_periods)):
            raise ConfigError("max_missed_periods", f"must be finite and > 0, got {self.max_missed_periods}")

    @property
    def timeout_s(self) -> float:
        return self.period_s * self.max_missed_periods

    def heard(self, now_s: float) -> None:
        self.last_heard_s = now_s

    def silent(self, now_s: float) -> bool:
        if self.last_heard_s is None:
            return False
        if now_s < self.last_heard_s:  # the clock went back: not silent, count again from now
            self.last_heard_s = now_s
            return False
        return now_s - self.last_heard_s > self.timeout_s + 1e-9

    def reset(self) -> None:
        self.last_heard_s = None


@dataclass(frozen=True)
class ModeEvent:
    mode: DegradedMode
    entered: bool  # False: left
    at_s: float
    lasted_s: float = 0.0  # for an exit: how long the mode was active


@dataclass
class _ModeState:
    since_s: float | None = None  # None: not active
    entries: int = 0
    total_s: float = 0.0
    last_update_s: float | None = None


@dataclass
class DegradedModes:
    """The active modes of one node; `set(name, active, now_s)` once per check, on that mode's clock."""

    modes: Sequence[DegradedMode]
    _state: dict[str, _ModeState] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [mode.name for mode in self.modes]
        if len(set(names)) != len(names):
            raise ConfigError("modes", f"names must be unique, got {names}")
        self._by_name = {mode.name: mode for mode in self.modes}
        self._state = {name: _ModeState() for name in names}

    def set(self, name: str, active: bool, now_s: float) -> ModeEvent | None:
        """Report whether mode `name` is active at `now_s`; returns the entry or exit event, if any."""
        mode, state = self._by_name[name], self._state[name]
        if state.since_s is not None and state.last_update_s is not None and now_s > state.last_update_s:
            state.total_s += now_s - state.last_update_s
        state.last_update_s = now_s
        if active and state.since_s is None:
            state.since_s = now_s
            state.entries += 1
            return ModeEvent(mode, True, now_s)
        if not active and state.since_s is not None:
            since, state.since_s = state.since_s, None
            return ModeEvent(mode, False, now_s, max(0.0, now_s - since))
        return None

    def is_active(self, name: str) -> bool:
        return self._state[name].since_s is not None

    def active(self) -> tuple[DegradedMode, ...]:
        return tuple(mode for mode in self.modes if self._state[mode.name].since_s is not None)

    def since_s(self, name: str) -> float | None:
        return self._state[name].since_s

    def entries(self, name: str) -> int:
        return self._state[name].entries

    def time_in_s(self, name: str) -> float:
        return self._state[name].total_s

    @property
    def level(self) -> Level:
        return max((mode.level for mode in self.active()), default=Level.OK)

    def message(self) -> str:
        """One line naming every active mode, its input and since when ('' if none)."""
        return "; ".join(
            f"{mode.name} since {self._state[mode.name].since_s:.2f} s {mode.clock} time ({mode.input} silent): "
            f"{mode.behaviour}"
            for mode in self.active()
        )

    def diagnostic_values(self) -> dict[str, object]:
        values: dict[str, object] = {"degraded_modes": ",".join(m.name for m in self.active()) or "none"}
        for mode in self.modes:
            state = self._state[mode.name]
            values[f"degraded_{mode.name}"] = state.since_s is not None
            values[f"degraded_{mode.name}_since_s"] = state.since_s if state.since_s is not None else -1.0
            values[f"degraded_{mode.name}_entries"] = state.entries
            values[f"degraded_{mode.name}_time_s"] = state.total_s
        return values
