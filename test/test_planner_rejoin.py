"""PlannerRejoin (ROS-free): the planner node's join / re-plan state machine driven through the input sequences the
node graph produces (restarts, pauses, stalls, late, early, stale and out-of-order estimates), deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.config import JOIN_WAIT_FOR_ESTIMATE_S
from centauro_payload_walk.planner.rejoin import (
    KEPT_PER_INPUT,
    LivenessConfig,
    PlannerRejoin,
    Replan,
    Stamped,
    StepDecision,
    StepInputs,
)
from centauro_payload_walk.resources import parameter_defaults

PLANNER = parameter_defaults("com_planner")
ESTIMATE_MISSED = float(PLANNER["estimate_missed_periods"])
CONTROLLER_MISSED = float(PLANNER["controller_missed_periods"])
HELD_REPLAN = float(PLANNER["held_replan_periods"])


def _pose(x_m: float, y_m: float = 0.0) -> np.ndarray:
    return np.array([x_m, y_m, 0.8, 0.0, 0.0, 0.0, 1.0])


class NodeLike:
    """Drives the machine as com_planner_node does: a step runs at once, or, held for its estimate, when an
    estimate of its window comes or at the next period's step (the node's InputWait, without its wall clock)."""

    def __init__(self) -> None:
        self.machine = PlannerRejoin(LivenessConfig(ESTIMATE_MISSED, CONTROLLER_MISSED, HELD_REPLAN))
        self.ran: dict[float, StepInputs | None] = {}  # step stamp -> its inputs (None: it did not run)
        self._held: tuple[float, tuple[float, float]] | None = None
        self._absent = False  # the estimate missed a wait: steps do not wait for it until it publishes again

    def joint_state(self, stamp_s: float, reactive: bool = True) -> StepDecision:
        decision = self.machine.joint_state(stamp_s, reactive)
        if decision.step:
            self._release(late=True)
            if decision.wait_for_estimate is None or self._absent:
                self._run(stamp_s)
            else:
                self._held = (stamp_s, decision.wait_for_estimate)
        return decision

    def estimate(self, stamp_s: float, x_m: float = 0.0, pelvis_first: bool = True) -> None:
        """What the estimator publishes for its step at `stamp_s`: the pelvis (odometry) and the offset."""
        if pelvis_first:
            self.machine.heard_pelvis(Stamped(stamp_s, _pose(x_m)))
        self.machine.heard_estimate(Stamped(stamp_s, np.array([0.08, 0.0])))
        self._absent = False
        if self._held is not None and self._held[1][0] <= stamp_s < self._held[1][1]:
            self._release()
        if not pelvis_first:
            self.machine.heard_pelvis(Stamped(stamp_s, _pose(x_m)))

    def tick(self, stamp_s: float, reactive: bool = True, controller: bool = True, estimator: bool = True,
             x_m: float = 0.0) -> StepDecision:
        """One lockstep tick as the graph orders it: the joint state, then this tick's estimate and command."""
        decision = self.joint_state(stamp_s, reactive)
        if estimator:
            self.estimate(stamp_s, x_m)
        if controller:
            self.machine.heard_command(stamp_s)
        return decision

    def walk(self, from_s: float, to_s: float, **kwargs: bool) -> list[StepDecision]:
        """Ticks every 5 ms in [from_s, to_s); the steps' decisions."""
        decisions = [self.tick(0.005 * k, **kwargs) for k in range(round(from_s / 0.005), round(to_s / 0.005))]  # type: ignore[arg-type]
        return [decision for decision in decisions if decision.step]

    def _release(self, late: bool = False) -> None:
        if self._held is not None:
            stamp_s, self._held = self._held[0], None
            self._absent = self._absent or late
            self._run(stamp_s)

    def _run(self, stamp_s: float) -> None:
        self.ran[round(stamp_s, 6)] = self.machine.step_inputs(stamp_s)

    def inputs(self, stamp_s: float) -> StepInputs | None:
        return self.ran[round(stamp_s, 6)]


def test_one_step_per_period_with_the_estimate_of_the_previous_step() -> None:
    node = NodeLike()
    steps = node.walk(0.0, 0.1)
    assert [round(d.stamp_s, 3) for d in steps] == [round(0.01 * k, 3) for k in range(10)]
    assert all(d.replan is None and d.wait_for_estimate is None for d in steps)
    inputs = node.inputs(0.09)
    assert inputs is not None and inputs.replan is None and inputs.pelvis_source == "estimator"
    assert inputs.com_offset.stamp_s == pytest.approx(0.085) and inputs.pelvis.stamp_s == pytest.approx(0.085)  # type: ignore[union-attr]
    assert node.inputs(0.0).pelvis is None  # type: ignore[union-attr]  # the run's start: the standing pose


def test_a_late_estimate_holds_the_step_and_one_that_overtook_its_joint_state_is_not_used() -> None:
    node = NodeLike()
    node.tick(0.0)
    assert node.joint_state(0.01).wait_for_estimate is None  # the estimate of 0.00 s is there
    decision = node.joint_state(0.02)  # the estimate of 0.01 s is late
    assert decision.wait_for_estimate == pytest.approx((0.01 - 1e-6, 0.02 - 1e-6))
    node.estimate(0.02)  # the current step's own estimate overtook the previous one's: not this step's
    assert 0.02 not in node.ran
    node.estimate(0.01)
    inputs = node.inputs(0.02)
    assert inputs.com_offset.stamp_s == pytest.approx(0.01) and inputs.pelvis.stamp_s == pytest.approx(0.01)  # type: ignore[union-attr]


def test_a_restarted_planner_waits_for_the_estimated_pelvis_then_joins_on_it() -> None:
    node = NodeLike()
    node.machine.heard_model_pelvis(Stamped(11.99, _pose(0.7)))
    assert not node.joint_state(12.0).step  # joining: no pelvis of the graph's frame yet
    node.estimate(12.0, x_m=0.5)  # the estimate arrives after the joint state
    joined = node.joint_state(12.005)  # the period did not step yet: its next joint state does
    assert joined.step and joined.replan is Replan.JOINED and joined.wait_for_estimate is None
    inputs = node.inputs(12.005)
    assert inputs.replan is Replan.JOINED and inputs.pelvis_source == "estimator" and inputs.pelvis.value[0] == 0.5  # type: ignore[union-attr]
    assert node.machine.joined_from_controller == 0 and node.machine.replans_from_measured_stance == 0
    assert node.tick(12.01).replan is None and node.inputs(12.01).replan is None  # type: ignore[union-attr]


def test_an_estimate_that_arrived_before_the_joint_state_lets_a_restarted_planner_join_at_once() -> None:
    node = NodeLike()
    node.estimate(11.99, x_m=0.5)
    joined = node.joint_state(12.0)
    assert joined.step and joined.replan is Replan.JOINED
    assert node.inputs(12.0).pelvis.stamp_s == pytest.approx(11.99)  # type: ignore[union-attr]


def test_a_joining_planner_whose_first_estimate_is_older_than_every_pelvis_it_has_joins_on_the_newest_pelvis() -> None:
    """DDS delivers each topic in its own order: a restarted planner heard the offset of 12.00 s but the odometry
    only from 12.01 s on when the joint state of 12.02 s came. Its join used to take the odometry of the offset's
    step, found none, and started from the standing pose of the run's start, the robot 0.5 m ahead of it."""
    node = NodeLike()
    node.machine.heard_estimate(Stamped(12.0, np.array([0.08, 0.0])))
    node.machine.heard_pelvis(Stamped(12.01, _pose(0.55)))
    joined = node.joint_state(12.02)
    inputs = node.inputs(12.02)
    assert joined.replan is Replan.JOINED and inputs is not None and inputs.pelvis.value[0] == 0.55  # type: ignore[union-attr]
    assert inputs.com_offset.stamp_s == pytest.approx(12.0)  # type: ignore[union-attr]
    node.estimate(12.02, x_m=0.551)
    assert node.tick(12.03).replan is None and node.inputs(12.03).pelvis.stamp_s == pytest.approx(12.02)  # type: ignore[union-attr]


def test_a_planner_joining_with_a_joining_estimator_starts_from_the_controllers_model_and_rests() -> None:
    node = NodeLike()
    node.machine.heard_pelvis(Stamped(11.0, _pose(0.5)))  # from before the estimator died: not of this moment
    for k in range(100):  # 1 s of joint states without any estimate; the controller's model at 100 Hz
        node.machine.heard_model_pelvis(Stamped(12.0 + 0.01 * k, _pose(0.7, -0.05)))
        assert not node.tick(12.01 + 0.01 * k, estimator=False).step
    joined = node.tick(12.01 + JOIN_WAIT_FOR_ESTIMATE_S, estimator=False)
    assert joined.step and joined.replan is Replan.JOINED and "controller's model pelvis" in joined.message
    inputs = node.inputs(joined.stamp_s)
    assert inputs.pelvis_source == "controller" and inputs.pelvis.value[:2].tolist() == [0.7, -0.05]  # type: ignore[union-attr]
    assert node.machine.joined_from_controller == 1
    later = [node.tick(joined.stamp_s + 0.01 * k, estimator=False) for k in range(1, 12)]
    missed = int(ESTIMATE_MISSED)
    assert not later[missed - 2].no_estimate and later[missed].no_estimate and later[missed].come_to_rest
    assert node.inputs(later[-1].stamp_s).pelvis.stamp_s == 11.0  # type: ignore[union-attr]  # model: the join only


def test_an_estimator_that_stalls_and_returns_brings_the_robot_to_rest_in_reactive_mode_only() -> None:
    node = NodeLike()
    node.walk(0.0, 5.0)
    steps = node.walk(5.0, 5.5, estimator=False)
    silent = [d for d in steps if d.no_estimate]
    assert silent[0].stamp_s == pytest.approx(4.995 + 0.01 * ESTIMATE_MISSED, abs=0.0051)
    assert all(d.come_to_rest for d in silent) and all(d.replan is None for d in steps)
    assert all(d.wait_for_estimate is not None for d in steps[1:])  # each asks for it (the node's wait gives up)
    nominal = node.joint_state(5.5, reactive=False)
    assert nominal.no_estimate and not nominal.come_to_rest  # nominal mode does not need the estimate
    node.estimate(5.5)
    back = node.walk(5.505, 5.6)
    assert not any(d.no_estimate or d.come_to_rest or d.replan for d in back)  # the plan went on: no re-plan
    assert node.machine.replans_from_measured_stance == 0


def test_a_controller_silent_for_its_missed_periods_rests_the_planner_and_its_return_replans_once() -> None:
    node = NodeLike()
    node.walk(0.0, 4.0)
    gone = node.walk(4.0, 5.0, controller=False)
    silent = [d for d in gone if d.no_controller]
    assert silent[0].stamp_s == pytest.approx(3.995 + 0.01 * CONTROLLER_MISSED, abs=0.0051)
    assert all(d.come_to_rest for d in silent) and all(d.replan is None for d in gone)
    back = node.walk(5.0, 5.1)
    assert [d.replan for d in back[:2]] == [None, Replan.CONTROLLER_BACK]  # heard after the step at 5.00 s
    assert all(d.replan is None for d in back[2:]) and not back[1].no_controller
    inputs = node.inputs(5.01)
    assert inputs.replan is Replan.CONTROLLER_BACK and inputs.pelvis.stamp_s == pytest.approx(5.005)  # type: ignore[union-attr]
    assert node.machine.replans_from_measured_stance == 1 and node.machine.replans_waiting_for_pose == 0


def test_a_planner_away_longer_than_the_controllers_silence_replans_once_a_pelvis_of_its_return_came() -> None:
    node = NodeLike()
    node.walk(0.0, 9.0)
    # paused 0.6 s of sim time: the graph went on; the queued messages come after its first joint state
    returned = node.joint_state(9.6)
    assert returned.step and returned.replan is Replan.AWAY and "no step for 0.61 s" in returned.message
    assert not returned.no_controller and not returned.no_estimate  # they were not silent: this planner was away
    assert node.machine.steps_missed_away == 1 and node.machine.replans_from_measured_stance == 1
    # the newest pelvis it has is from before its pause: neither a re-plan from it nor a step
    assert node.inputs(9.6) is None and node.machine.replans_waiting_for_pose == 1
    for stamp in (9.56, 9.58, 9.6):  # the estimator's queued messages arrive
        node.estimate(stamp, x_m=0.4)
    replanned = node.joint_state(9.61)
    assert replanned.replan is Replan.AWAY and replanned.wait_for_estimate is None
    inputs = node.inputs(9.61)
    assert inputs.replan is Replan.AWAY and inputs.pelvis.stamp_s == pytest.approx(9.6)  # type: ignore[union-attr]
    assert node.tick(9.62).replan is None and node.machine.replans_from_measured_stance == 1


@pytest.mark.parametrize("away_s", [0.05, 0.25])
def test_a_planner_away_longer_than_the_controllers_hold_replans_and_its_queued_commands_do_not_again(
        away_s: float) -> None:
    """Paused for less than the controller's silence (0.5 s) but longer than the controller holds on a stale
    reference (0.1 s): the plan ran on while the robot stood, so it re-plans (graph: 0.27 s away without one, the
    swing foot's target 16 cm ahead of the held foot). Its queue kept only the newest commands: that gap in their
    stamps is this planner's own, not the controller's, and re-plans nothing more."""
    node = NodeLike()
    node.walk(0.0, 9.0)
    back_s = 9.0 + away_s
    for stamp in (back_s - 0.01, back_s - 0.005):  # queued messages from just before its return
        node.estimate(stamp, x_m=0.4)
        node.machine.heard_command(stamp)
    returned = node.joint_state(back_s)
    held = away_s > 0.01 * HELD_REPLAN
    assert returned.replan is (Replan.AWAY if held else None) and not returned.no_controller
    assert node.machine.steps_missed_away == int(held)
    node.machine.heard_command(back_s)
    later = node.walk(back_s + 0.005, back_s + 0.2)
    assert all(d.replan is None for d in later) and node.machine.replans_from_measured_stance == int(held)


@pytest.mark.parametrize("gap_s", [0.05, 0.3])
def test_a_gap_in_the_controllers_commands_longer_than_its_hold_replans_without_its_silence(gap_s: float) -> None:
    """The controller paused or starved for less than its silence: the simulator held its last command meanwhile
    while the plan ran on, so the planner re-plans once it hears it again (no no_controller mode on the way)."""
    node = NodeLike()
    node.walk(0.0, 4.0)
    gone = node.walk(4.0, 4.0 + gap_s, controller=False)
    assert not any(d.no_controller or d.replan for d in gone)
    back = node.walk(4.0 + gap_s, 4.2 + gap_s)
    replans = [d.replan for d in back if d.replan is not None]
    assert replans == ([Replan.CONTROLLER_BACK] if gap_s > 0.01 * HELD_REPLAN else [])
    assert node.machine.replans_from_measured_stance == len(replans)


def test_a_controller_back_while_the_estimator_is_silent_replans_once_an_estimate_of_the_moment_comes() -> None:
    node = NodeLike()
    node.walk(0.0, 4.0)
    node.walk(4.0, 4.6, controller=False, estimator=False)  # both gone; the planner rests
    node.tick(4.6, estimator=False)
    back = node.tick(4.61, estimator=False)
    assert back.replan is Replan.CONTROLLER_BACK and back.no_estimate
    assert node.inputs(4.61) is None  # the newest pelvis is 0.6 s old: no re-plan from it
    waiting = node.walk(4.62, 4.7, estimator=False)
    assert [(d.replan, node.inputs(d.stamp_s)) for d in waiting] == [(Replan.CONTROLLER_BACK, None)] * 8
    node.estimate(4.7, x_m=0.3)
    replanned = node.joint_state(4.71)
    inputs = node.inputs(4.71)
    assert replanned.replan is Replan.CONTROLLER_BACK and inputs is not None
    assert inputs.replan is Replan.CONTROLLER_BACK and inputs.pelvis.value[0] == 0.3  # type: ignore[union-attr]
    assert node.machine.replans_from_measured_stance == 1 and node.machine.replans_waiting_for_pose == 9
    node.estimate(4.71)
    assert node.tick(4.72).replan is None and node.inputs(4.72).replan is None  # type: ignore[union-attr]


def test_a_held_step_released_after_the_next_decision_keeps_its_own_replan() -> None:
    """The node asks for the next step's decision before it releases the one still held for its estimate."""
    node = NodeLike()
    node.walk(0.0, 4.0)
    node.walk(4.0, 4.6, controller=False)
    node.joint_state(4.6)
    node.machine.heard_command(4.6)
    held = node.joint_state(4.61)  # its estimate (4.60 s) is late
    assert held.replan is Replan.CONTROLLER_BACK and held.wait_for_estimate is not None
    node.machine.heard_command(4.61)
    following = node.joint_state(4.62)  # releases the held step after this decision
    assert following.replan is None
    inputs = node.inputs(4.61)
    assert inputs.replan is Replan.CONTROLLER_BACK and inputs.pelvis.stamp_s == pytest.approx(4.595)  # type: ignore[union-attr]
    node.estimate(4.61)
    assert node.inputs(4.62).replan is None  # type: ignore[union-attr]


def test_time_going_back_restarts_everything() -> None:
    node = NodeLike()
    node.walk(0.0, 3.0)
    node.joint_state(3.0)  # a step that waits for its estimate
    reset = node.joint_state(0.0)
    assert reset.step and reset.replan is Replan.TIME_WENT_BACK and "time went back" in reset.message
    assert reset.wait_for_estimate is None  # a first step: nothing to wait for
    inputs = node.inputs(0.0)
    assert inputs.replan is Replan.TIME_WENT_BACK and inputs.com_offset is None and inputs.pelvis is None  # type: ignore[union-attr]
    assert not node.tick(0.005).step and node.tick(0.01).replan is None


def test_the_estimate_a_step_needs_is_found_whatever_order_the_queued_messages_arrive_in() -> None:
    """After a pause ten queued messages per topic arrive interleaved in any order; the newest ones may come
    first. The pelvis of the estimate's step must still be there."""
    node = NodeLike()
    node.walk(0.0, 2.0)
    stamps = [2.0 + 0.01 * k for k in range(10)]
    for stamp in reversed(stamps):  # odometry newest first
        node.machine.heard_pelvis(Stamped(stamp, _pose(stamp)))
    node.machine.heard_estimate(Stamped(stamps[0], np.zeros(2)))
    node.joint_state(stamps[0] + 0.01)
    inputs = node.inputs(stamps[0] + 0.01)
    assert inputs.pelvis.stamp_s == pytest.approx(stamps[0]) and inputs.pelvis.value[0] == pytest.approx(stamps[0])  # type: ignore[union-attr]
    for stamp in stamps[: KEPT_PER_INPUT + 1]:  # old ones arriving after the buffer is full of newer ones
        node.machine.heard_pelvis(Stamped(stamp - 1.0, _pose(0.0)))
    node.machine.heard_estimate(Stamped(stamps[1], np.zeros(2)))
    node.joint_state(stamps[0] + 0.02)
    assert node.inputs(stamps[0] + 0.02).pelvis.stamp_s == pytest.approx(stamps[1])  # type: ignore[union-attr]


@pytest.mark.parametrize("value", [np.array([math.nan, 0.0]), np.zeros(3)])
def test_a_malformed_input_is_refused_and_changes_nothing(value: np.ndarray) -> None:
    node = NodeLike()
    node.walk(0.0, 0.1)
    with pytest.raises(InputError):
        node.machine.heard_estimate(Stamped(0.1, value))
    with pytest.raises(InputError):
        node.machine.heard_pelvis(Stamped(0.1, np.concatenate([value, np.zeros(5)])))
    with pytest.raises(InputError):
        node.machine.heard_command(math.inf)
    with pytest.raises(InputError):
        node.machine.joint_state(math.nan, True)
    node.joint_state(0.1)
    inputs = node.inputs(0.1)
    assert inputs.com_offset.stamp_s == pytest.approx(0.095) and inputs.pelvis.stamp_s == pytest.approx(0.095)  # type: ignore[union-attr]

