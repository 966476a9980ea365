"""The simulator's lockstep barrier: tick k+1 is published once every output due at tick k has arrived (ROS-free).

The simulator is the only participant that waits. It publishes the sensors of tick k (stamp t_k) and holds the next
step until each awaited output stamped t_k is in: the controller's command every tick, the estimator's and the
planner's outputs at their 10 ms boundaries. The nodes compute with the newest input by stamp and never hold a step
for it, because whatever a tick needs (the estimate and the reference of the step before) was already published
before the sensors that trigger it: the data flow of sim_bridge/headless_runner.py, whatever the CPU load.

Liveness: an output that misses its wall-clock deadline is marked absent and no longer waited for until it
publishes again (any stamp), so a dead or stalled node costs one timeout, not one per tick. Without a command the
simulator steps on the wall clock (the last command held), so the graph never stalls below real time.

Start: tick 0 is held (and republished by the caller, so late subscribers get it) until every awaited output has
answered it or `startup_timeout_s` passed; those that never answered start absent and join when they publish.
"""

from __future__ import annotations

from dataclasses import dataclass, field

COMMAND = "joint_command"
_SAME_STAMP_S = 1e-6
_PACE_TOLERANCE = 0.9  # a poll a little early still steps: waiting for the next one would halve the pace


@dataclass
class AwaitedOutput:
    """One output the barrier waits for, due every `period_ticks` ticks (at ticks k with k % period_ticks == 0)."""

    key: str
    period_ticks: int
    present: bool = True  # False: missed a deadline and silent since: not waited for
    misses: int = 0  # deadlines it missed (each marked it absent)
    last_stamp_s: float | None = None


@dataclass
class LockstepBarrier:
    """Which outputs of the current tick are still missing; call `start_tick` after publishing each tick."""

    outputs: dict[str, AwaitedOutput]
    control_period_s: float
    timeout_s: float
    startup_timeout_s: float
    tick: int = 0
    _due: set[str] = field(default_factory=set)
    _started_wall_s: float = 0.0
    _paced_from_wall_s: float = 0.0

    @classmethod
    def for_outputs(cls, periods_ticks: dict[str, int], control_period_s: float, timeout_s: float,
                    startup_timeout_s: float) -> LockstepBarrier:
        outputs = {key: AwaitedOutput(key, period) for key, period in periods_ticks.items()}
        return cls(outputs, control_period_s, timeout_s, startup_timeout_s)

    @property
    def tick_time_s(self) -> float:
        return self.tick * self.control_period_s

    @property
    def waiting_for(self) -> frozenset[str]:
        return frozenset(self._due)

    def start_tick(self, tick: int, now_wall_s: float, step_began_wall_s: float | None = None) -> None:
        """Tick `tick` was published at `now_wall_s` by a step begun at `step_began_wall_s` (default: then): its due
        outputs of present participants are awaited. The wall-clock pace counts from the step's beginning: counted
        from its publishing, a step's own 1-3 ms pushed each commandless step to the next 5 ms poll (0.44x real time
        with the controller dead, measured in test_fault_injection)."""
        self.tick = tick
        self._started_wall_s = now_wall_s
        self._paced_from_wall_s = now_wall_s if step_began_wall_s is None else step_began_wall_s
        self._due = {key for key, o in self.outputs.items() if o.present and tick % o.period_ticks == 0}

    def arrived(self, key: str, stamp_s: float) -> None:
        """An output `key` stamped `stamp_s` came in (any stamp brings an absent participant back)."""
        output = self.outputs.get(key)
        if output is None:
            return
        output.last_stamp_s = stamp_s
        output.present = True
        if abs(stamp_s - self.tick_time_s) <= _SAME_STAMP_S:
            self._due.discard(key)

    def ready(self, now_wall_s: float) -> bool:
        """Every awaited output is in; without a command, also a control period of wall time has passed."""
        if self._due:
            return False
        command = self.outputs.get(COMMAND)
        if command is not None and not command.present:  # paced by the caller's timer at the control period:
            return now_wall_s - self._paced_from_wall_s >= _PACE_TOLERANCE * self.control_period_s  # timer jitter
        return True

    def expire(self, now_wall_s: float) -> list[str]:
        """After the deadline: the outputs still missing, now marked absent (empty if the deadline is ahead)."""
        deadline = self.startup_timeout_s if self.tick == 0 else self.timeout_s
        if not self._due or now_wall_s - self._started_wall_s < deadline:
            return []
        missed = sorted(self._due)
        for key in missed:
            self.outputs[key].present = False
            self.outputs[key].misses += 1
        self._due.clear()
        return missed
