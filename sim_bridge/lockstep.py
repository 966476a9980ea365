"""The simulator's lockstep barrier: the step from tick k waits for every output due at tick k - L (ROS-free).

L = `command_latency_ticks` (config/shared.yaml). The simulator is the only participant that waits. It publishes the
sensors of tick k (stamp t_k) and holds the step from tick k until each awaited output stamped t_{k-L} is in: the
controller's command every tick, the estimator's and the planner's outputs at their 10 ms boundaries. With L = 0 the
loop is serial (the bridge steps, the controller computes, the bridge steps); with L = 1, as on the robot, the step
from tick k applies the command of tick k - 1, so the simulator steps tick k while the controller computes tick k's
command from the sensors just published (pipelined: the critical path per tick is the longer of the two, not their
sum). The nodes compute with the newest input by stamp and never hold a step for it, because whatever a tick needs
(the estimate of the planner step before, the reference `controller.reference.reference_stamp_s` chooses) was
already published before the sensors that trigger it: the data flow of sim_bridge/headless_runner.py, whatever the
CPU load. An output that answers tick k - L before the simulator started waiting for it (it was computed beside the
previous step) counts when the wait begins.

Liveness: an output that misses its wall-clock deadline is marked absent and no longer waited for until it
publishes again (any stamp), so a dead or stalled node costs one timeout, not one per tick. Without a command the
simulator steps on the wall clock (the last command held), so the graph never stalls below real time.

Start: tick 0 is held (and republished by the caller, so late subscribers get it) until every awaited output has
answered tick 0 itself or `startup_timeout_s` passed; those that never answered start absent and join when they
publish. The start can also wait for `start_readers`, nodes that must take the run from its first tick (the
recorder whose bag the scenario driver judges): the caller reports what of theirs is missing (`hold_start`,
`readers_missing`), within the same `startup_timeout_s`. Without it a recorder that came up after the first steps
left a bag that began 3.2 s late: 5351 of 6000 ZMP samples judged (docs/timing_history.md, eighteenth round).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Collection, Mapping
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
    # the newest stamps that came in: an answer to a tick the barrier awaits only after it arrived (latency > 0)
    recent_stamps_s: deque[float] = field(default_factory=lambda: deque(maxlen=4))


@dataclass
class LockstepBarrier:
    """Which outputs of the current tick are still missing; call `start_tick` after publishing each tick."""

    outputs: dict[str, AwaitedOutput]
    control_period_s: float
    timeout_s: float
    startup_timeout_s: float
    latency_ticks: int = 0  # the step from tick k awaits the outputs of tick k - latency_ticks (tick 0: of tick 0)
    start_readers: tuple[str, ...] = ()  # nodes tick 0 also waits for (hold_start)
    tick: int = 0
    _due: set[str] = field(default_factory=set)
    _start_missing: frozenset[str] = frozenset()  # tick 0: what of start_readers is not there yet
    _start_given_up: bool = False  # tick 0: startup_timeout_s passed with start readers missing
    _started_wall_s: float = 0.0
    _paced_from_wall_s: float = 0.0

    @classmethod
    def for_outputs(cls, periods_ticks: dict[str, int], control_period_s: float, timeout_s: float,
                    startup_timeout_s: float, latency_ticks: int = 0,
                    start_readers: Collection[str] = ()) -> LockstepBarrier:
        if latency_ticks < 0:
            raise ValueError(f"latency_ticks must be >= 0, got {latency_ticks}")
        outputs = {key: AwaitedOutput(key, period) for key, period in periods_ticks.items()}
        return cls(outputs, control_period_s, timeout_s, startup_timeout_s, latency_ticks, tuple(start_readers))

    @property
    def awaited_tick(self) -> int:
        """The tick whose outputs the step from the current tick waits for."""
        return max(self.tick - self.latency_ticks, 0)

    @property
    def awaited_stamp_s(self) -> float:
        return self.awaited_tick * self.control_period_s

    @property
    def waiting_for(self) -> frozenset[str]:
        return frozenset(self._due)

    @property
    def start_missing(self) -> frozenset[str]:
        """Tick 0: what of the start readers the start still waits for (empty after tick 0)."""
        return self._start_missing if self.tick == 0 else frozenset()

    def hold_start(self, missing: Collection[str]) -> None:
        """Tick 0: what of the start readers is still missing now, e.g. "bag_recorder on /sim/ground_truth/zmp"
        (`readers_missing`); the start is held until it is empty or startup_timeout_s passed."""
        if self.tick == 0 and not self._start_given_up:
            self._start_missing = frozenset(missing)

    def start_tick(self, tick: int, now_wall_s: float, step_began_wall_s: float | None = None) -> None:
        """Tick `tick` was published at `now_wall_s` by a step begun at `step_began_wall_s` (default: then): its due
        outputs of present participants are awaited. The wall-clock pace counts from the step's beginning: counted
        from its publishing, a step's own 1-3 ms pushed each commandless step to the next 5 ms poll (0.44x real time
        with the controller dead, measured in test_fault_injection)."""
        self.tick = tick
        if tick == 0:  # a start (or a reset): the start readers are missing until the caller says otherwise
            self._start_missing, self._start_given_up = frozenset(self.start_readers), False
        self._started_wall_s = now_wall_s
        self._paced_from_wall_s = now_wall_s if step_began_wall_s is None else step_began_wall_s
        awaited, awaited_s = self.awaited_tick, self.awaited_stamp_s
        self._due = {key for key, o in self.outputs.items() if o.present and awaited % o.period_ticks == 0
                     and not any(_same_stamp(stamp_s, awaited_s) for stamp_s in o.recent_stamps_s)}

    def arrived(self, key: str, stamp_s: float) -> None:
        """An output `key` stamped `stamp_s` came in (any stamp brings an absent participant back)."""
        output = self.outputs.get(key)
        if output is None:
            return
        output.recent_stamps_s.append(stamp_s)
        output.present = True
        if _same_stamp(stamp_s, self.awaited_stamp_s):
            self._due.discard(key)

    def ready(self, now_wall_s: float) -> bool:
        """Every awaited output is in (at tick 0 every start reader too); without a command, also a control period
        of wall time has passed."""
        if self._due or self.start_missing:
            return False
        command = self.outputs.get(COMMAND)
        if command is not None and not command.present:  # paced by the caller's timer at the control period:
            return now_wall_s - self._paced_from_wall_s >= _PACE_TOLERANCE * self.control_period_s  # timer jitter
        return True

    def expire(self, now_wall_s: float) -> list[str]:
        """After the deadline: the outputs still missing, now marked absent, and at tick 0 the start readers still
        missing, no longer waited for (empty if the deadline is ahead)."""
        deadline = self.startup_timeout_s if self.tick == 0 else self.timeout_s
        if not (self._due or self.start_missing) or now_wall_s - self._started_wall_s < deadline:
            return []
        missed = sorted(self._due)
        for key in missed:
            self.outputs[key].present = False
            self.outputs[key].misses += 1
        self._due.clear()
        if self.start_missing:
            missed += sorted(self._start_missing)
            self._start_missing, self._start_given_up = frozenset(), True
        return missed


def readers_missing(readers: Collection[str], subscribers: Mapping[str, Collection[str]]) -> list[str]:
    """Each of `readers` (node names) not subscribed yet to a topic of `subscribers` (topic -> the nodes subscribed
    to it), as "<node> on <topic>"."""
    return [f"{reader} on {name}" for name, nodes in sorted(subscribers.items()) for reader in readers
            if reader not in nodes]


def _same_stamp(stamp_s: float, other_s: float) -> bool:
    return abs(stamp_s - other_s) <= _SAME_STAMP_S
