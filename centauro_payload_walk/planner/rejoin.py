"""When the planner node steps its core and from which inputs: joining a running graph, re-planning from the
measured stance after a gap, the degraded modes of its inputs (ROS-free, deterministic).

The node hands every input to `PlannerRejoin` as it arrives (DDS orders nothing across topics, and after a pause
the queued messages of several topics come in any interleaving) and asks at each joint state what to do
(`joint_state` -> `StepDecision`), then, when the step runs (at once, or when the estimate it waits for arrived),
which inputs it uses (`step_inputs` -> `StepInputs`). The decisions, in the order they are taken:

- time went back (a simulator reset): everything restarts, the step is a first step;
- one step per 10 ms period of the joint-state stamps, the first at or after each boundary;
- the first step of a planner joining a running graph (its first joint state later than JOINING_AFTER_S) waits
  for the estimator's pelvis (the graph's frame), or after JOIN_WAIT_FOR_ESTIMATE_S takes the controller's model
  pelvis and rests until an estimate comes (a joining estimator waits for this planner's reference);
- a gap between two of its own steps longer than `held_replan_periods`: this planner was away (paused, starved)
  and the controller held the robot (it holds after its reference_timeout_s, 0.1 s): its inputs count as silent
  from its return, not from before, and it re-plans from the measured stance;
- the controller heard again after its silence, or after a gap in its command stamps longer than
  `held_replan_periods` (the simulator held its last command meanwhile): the robot stood while the plan went on,
  re-plan. Before, both gaps had to exceed the controller's silence (0.5 s): shorter ones (0.2-0.5 s of sim time,
  a 2 s pause on a loaded machine) left the plan that far ahead of the held robot, and the controller chased it
  (graph, planner back after 0.27 s: the swing foot's target 16 cm ahead, the true pelvis at 0.50 m/s);
- a step uses the estimator's step of the previous period; if that has not arrived, it waits for it (the node's
  InputWait).

A re-plan (a join, a return) starts the core from the step's measured joints and a pelvis pose of the same
moment: the newest estimated pelvis before the joint state, no older than the estimate's silence limit
(`estimate_missed_periods`); for a join without an estimate, the controller's model pelvis, as fresh. Without one
the step does not run (`step_inputs` returns None; the controller holds the robot meanwhile) and the re-plan is
made at the first step that has one. Before, a re-plan took the odometry of the step's estimate: a planner back
from its pause re-planned from a pelvis 0.83 s old (recorded graph run), and when none was kept (the estimate
older than every odometry: DDS delivers each topic in its own order) from none, i.e. from the standing pose of the
run's start, as far behind the robot as it had walked: headless, such a re-plan fell 2.9-3.8 s later at each of
3 gait phases tried (docs/faults_history.md).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import numpy as np

from centauro_payload_walk.degraded_modes import SilenceDetector
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.config import JOIN_WAIT_FOR_ESTIMATE_S, JOINING_AFTER_S, REFERENCE_PERIOD_S

_STAMP_EPS = 1e-6  # periods; a stamp exactly on a 10 ms boundary starts the new period
SAME_STAMP_S = 1e-6
# Inputs kept per topic, ordered by stamp: after a pause ten queued messages of each topic arrive interleaved, and
# the estimate a step needs must still be there when the newer ones came first
KEPT_PER_INPUT = 16


class Replan(Enum):
    """Why the core starts over from the measured stance at this step."""

    TIME_WENT_BACK = "time went back"  # a new run: from its start pose
    JOINED = "joined a running graph"
    AWAY = "this planner was away"
    CONTROLLER_BACK = "the controller is back"

    @property
    def needs_pose(self) -> bool:
        """Mid-walk: only a pelvis pose of the step's moment puts the stance where the robot is."""
        return self is not Replan.TIME_WENT_BACK


@dataclass(frozen=True)
class Stamped:
    """An input value with its header stamp [s, sim time]."""

    stamp_s: float
    value: np.ndarray  # an offset (2,) or a pose (7,): x, y, z, quaternion x, y, z, w


@dataclass(frozen=True)
class LivenessConfig:
    """Silence of the inputs, in missed 10 ms periods of sim time (the node's parameters)."""

    estimate_missed_periods: float
    controller_missed_periods: float
    held_replan_periods: float  # a gap this long in its own steps or the controller's commands: re-plan


@dataclass(frozen=True)
class StepDecision:
    """What the node does with one joint state."""

    stamp_s: float
    step: bool  # False: no step (not a new period, or joining and waiting for a pelvis)
    replan: Replan | None = None  # the core starts over at this step (reset before stepping)
    wait_for_estimate: tuple[float, float] | None = None  # hold the step until an estimate stamped in [a, b)
    no_estimate: bool = False
    no_controller: bool = False
    come_to_rest: bool = False
    message: str = ""  # to log ('' = nothing)


@dataclass(frozen=True)
class StepInputs:
    """The inputs of one core step; None = no new value (the core keeps its last)."""

    stamp_s: float
    com_offset: Stamped | None
    pelvis: Stamped | None
    pelvis_source: str  # "estimator", "controller" (a join without estimate) or "" (none)
    replan: Replan | None  # the core starts over at this step, from these inputs (reset it before stepping)


class PlannerRejoin:
    """The planner node's join / re-plan state machine. Not thread-safe: one caller feeds it."""

    def __init__(self, liveness: LivenessConfig) -> None:
        self._estimate_watch = SilenceDetector(REFERENCE_PERIOD_S, liveness.estimate_missed_periods)
        self._controller_watch = SilenceDetector(REFERENCE_PERIOD_S, liveness.controller_missed_periods)
        self._held_replan_s = REFERENCE_PERIOD_S * liveness.held_replan_periods
        self._offsets: deque[Stamped] = deque(maxlen=KEPT_PER_INPUT)
        self._pelvis_poses: deque[Stamped] = deque(maxlen=KEPT_PER_INPUT)
        self._model_poses: deque[Stamped] = deque(maxlen=KEPT_PER_INPUT)
        self.replans_from_measured_stance = 0
        self.steps_missed_away = 0  # gaps in this planner's own steps longer than the controller's silence
        self.joined_from_controller = 0  # joins on the controller's model pelvis (no estimate came)
        self.replans_waiting_for_pose = 0  # steps not run: their re-plan had no pelvis of their moment
        self._restart()

    def _restart(self) -> None:
        self._last_stamp_s = -math.inf
        self._last_period: int | None = None
        self._last_step_s: float | None = None  # None: no step since the start or the last time going back
        self._last_step_period: int | None = None
        self._joining_since_s: float | None = None
        self._controller_silent = False
        self._last_command_s: float | None = None  # newest command stamp heard
        self._command_gap = False  # a gap in the command stamps longer than held_replan_periods: re-plan
        self._decided: dict[float, Replan | None] = {}  # steps decided, not run yet (a held one, the current)
        self._deferred: Replan | None = None  # a re-plan whose step had no pelvis of its moment: the next one
        self._start_pelvis: Stamped | None = None  # the controller's model pelvis a join starts from

    def set_liveness(self, liveness: LivenessConfig) -> None:
        self._estimate_watch.max_missed_periods = liveness.estimate_missed_periods
        self._controller_watch.max_missed_periods = liveness.controller_missed_periods
        self._held_replan_s = REFERENCE_PERIOD_S * liveness.held_replan_periods

    # -- inputs -----------------------------------------------------------------------------------------------------

    def heard_estimate(self, offset: Stamped) -> None:
        """/com_estimator/com_offset (x, y)."""
        _checked(offset, 2, "com offset")
        _insert(self._offsets, offset)
        self._estimate_watch.heard(offset.stamp_s)

    def heard_pelvis(self, pose: Stamped) -> None:
        """/com_estimator/base_odom: the graph's frame."""
        _insert(self._pelvis_poses, _checked(pose, 7, "pelvis pose"))

    def heard_model_pelvis(self, pose: Stamped) -> None:
        """/whole_body_controller/model_odom: the same frame, for a join while the estimator joins too."""
        _insert(self._model_poses, _checked(pose, 7, "model pelvis pose"))

    def heard_command(self, stamp_s: float) -> None:
        """/whole_body_controller/joint_command (liveness only)."""
        if not math.isfinite(stamp_s):
            raise InputError(f"command stamp must be finite, got {stamp_s}")
        self._controller_watch.heard(stamp_s)
        last = self._last_command_s
        if last is not None and stamp_s > last + self._held_replan_s + SAME_STAMP_S:
            self._command_gap = True  # the simulator held the last command meanwhile
        if last is None or stamp_s > last:
            self._last_command_s = stamp_s

    @property
    def controller_timeout_s(self) -> float:
        return self._controller_watch.timeout_s

    @property
    def controller_last_heard_s(self) -> float | None:
        return self._controller_watch.last_heard_s

    # -- decisions --------------------------------------------------------------------------------------------------

    def joint_state(self, stamp_s: float, reactive: bool) -> StepDecision:
        """A joint state stamped `stamp_s` arrived: step or not, re-plan or not, wait for an estimate or not."""
        if not math.isfinite(stamp_s):
            raise InputError(f"joint state stamp must be finite, got {stamp_s}")
        message = ""
        time_went_back = stamp_s < self._last_stamp_s
        if time_went_back:
            message = f"time went back to {stamp_s:.3f} s: planner restarts from the measured joints"
            self._restart()
            for kept in (self._offsets, self._pelvis_poses, self._model_poses):
                kept.clear()
            self._estimate_watch.reset()
            self._controller_watch.reset()
        self._last_stamp_s = stamp_s
        period = math.floor(stamp_s / REFERENCE_PERIOD_S + _STAMP_EPS)
        if self._last_period is not None and period <= self._last_period:
            return StepDecision(stamp_s, step=False, replan=Replan.TIME_WENT_BACK if time_went_back else None,
                                message=message)
        replan = Replan.TIME_WENT_BACK if time_went_back else None
        if self._last_step_s is None and stamp_s > JOINING_AFTER_S:
            if self._fresh_pose(self._pelvis_poses, stamp_s) is None:
                # joining a running graph: the first step waits for the estimated pelvis (the graph's frame), or
                # for a while, then takes the controller's (a joining estimator waits for this planner's reference)
                if self._joining_since_s is None:
                    self._joining_since_s = stamp_s
                model = self._fresh_pose(self._model_poses, stamp_s)
                waited_s = stamp_s - self._joining_since_s
                if model is None or waited_s < JOIN_WAIT_FOR_ESTIMATE_S:
                    return StepDecision(stamp_s, step=False, replan=replan, message=message)
                self._start_pelvis = model
                self.joined_from_controller += 1
                message = (f"no estimated pelvis for {waited_s:.2f} s: starting from the controller's model pelvis; "
                           "resting until an estimate comes")
                self._estimate_watch.heard(stamp_s)  # silent from now on: no_estimate, at rest until it joins
            replan = Replan.JOINED
        self._last_period = period
        if self._last_step_s is not None and stamp_s - self._last_step_s > self._held_replan_s + SAME_STAMP_S:
            # this planner was away (paused, starved of CPU): what it did not hear meanwhile is no silence of its
            # inputs (their messages are still queued), so they count as silent from now on. Its plan ran on while
            # the controller held the robot: it starts over from the measured stance (docs/faults_history.md)
            message = (f"no step for {stamp_s - self._last_step_s:.2f} s: inputs counted from now, re-planning from "
                       "the measured stance")
            self.steps_missed_away += 1
            replan = Replan.AWAY
            for watch in (self._estimate_watch, self._controller_watch):
                if watch.last_heard_s is not None:
                    watch.heard(stamp_s)
            # its queue kept only the newest commands: their gap to the last one before is its own, not the robot's
            self._last_command_s, self._command_gap = None, False
        no_estimate = self._estimate_watch.silent(stamp_s)
        no_controller = self._controller_watch.silent(stamp_s)
        if (self._controller_silent or self._command_gap) and not no_controller and replan is None:
            replan = Replan.CONTROLLER_BACK  # the robot stood still while the plan went on
        self._command_gap = False
        self._controller_silent = no_controller
        if replan in (Replan.AWAY, Replan.CONTROLLER_BACK):
            self.replans_from_measured_stance += 1
        if replan is None:
            replan = self._deferred  # made at the first step with a pelvis of its moment
        self._deferred = None
        previous_period, self._last_step_period = self._last_step_period, period
        self._last_step_s = stamp_s
        estimate = _newest_before(self._offsets, stamp_s)  # a newer one belongs to a later step
        wait = None
        if previous_period is not None:  # the estimator's step of the previous period: stamped in it or later
            needed_s = previous_period * REFERENCE_PERIOD_S - SAME_STAMP_S
            if estimate is None or estimate.stamp_s < needed_s:
                wait = (needed_s, stamp_s - SAME_STAMP_S)
        self._decided[stamp_s] = replan
        return StepDecision(stamp_s, step=True, replan=replan, wait_for_estimate=wait, no_estimate=no_estimate,
                            no_controller=no_controller, come_to_rest=no_controller or (no_estimate and reactive),
                            message=message)

    def step_inputs(self, stamp_s: float) -> StepInputs | None:
        """The inputs of the step at `stamp_s`, when it runs: the newest estimate before it, and the pelvis of that
        estimate's step. A re-plan's pelvis is the newest one of its moment instead (the estimator's; for a join
        without one, the controller's model pelvis); None: there is none, the step does not run (the re-plan
        waits for the next one)."""
        estimate = _newest_before(self._offsets, stamp_s)
        replan = self._decided.pop(stamp_s, None)
        self._decided = {stamp: decided for stamp, decided in self._decided.items() if stamp > stamp_s}
        source = "estimator"
        if replan is not None and replan.needs_pose:
            pelvis = self._fresh_pose(self._pelvis_poses, stamp_s)
            if pelvis is None and self._start_pelvis is not None:
                pelvis, source = self._start_pelvis, "controller"
            if pelvis is None:
                self.replans_waiting_for_pose += 1
                self._deferred = replan
                return None
        else:
            pelvis_before_s = stamp_s if estimate is None else min(stamp_s, estimate.stamp_s + 2.0 * SAME_STAMP_S)
            pelvis = _newest_before(self._pelvis_poses, pelvis_before_s)
        self._start_pelvis = None
        return StepInputs(stamp_s, estimate, pelvis, source if pelvis is not None else "", replan)

    def _fresh_pose(self, kept: deque[Stamped], stamp_s: float) -> Stamped | None:
        """The newest pose before `stamp_s`, if it is no older than the estimate's silence limit."""
        pose = _newest_before(kept, stamp_s)
        if pose is None or stamp_s - pose.stamp_s > self._estimate_watch.timeout_s + SAME_STAMP_S:
            return None
        return pose


def _checked(sample: Stamped, size: int, what: str) -> Stamped:
    value = np.asarray(sample.value, dtype=float)
    if value.shape != (size,) or not np.all(np.isfinite(value)) or not math.isfinite(sample.stamp_s):
        raise InputError(f"{what} must be a finite ({size},) value with a finite stamp, got {value.shape}")
    return sample


def _insert(kept: deque[Stamped], sample: Stamped) -> None:
    """Keep the newest KEPT_PER_INPUT by stamp (arrival order is not stamp order)."""
    if len(kept) == kept.maxlen and sample.stamp_s <= kept[0].stamp_s:
        return
    items = sorted([*kept, sample], key=lambda entry: entry.stamp_s)
    kept.clear()
    kept.extend(items[-(kept.maxlen or len(items)):])


def _newest_before(kept: deque[Stamped], before_s: float) -> Stamped | None:
    """The newest entry stamped before `before_s`."""
    earlier = [entry for entry in kept if entry.stamp_s < before_s - SAME_STAMP_S]
    return max(earlier, key=lambda entry: entry.stamp_s) if earlier else None
