"""PlannerRejoin (ROS-free): the planner node's join / re-plan state machine driven through the input sequences the
node graph produces (restarts, pauses, stalls, late, early, stale and jumping estimates), deterministic."""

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
)

ESTIMATE_MISSED = 15.0
CONTROLLER_MISSED = 50.0  # config/com_planner.yaml


def _machine() -> PlannerRejoin:
    return PlannerRejoin(LivenessConfig(ESTIMATE_MISSED, CONTROLLER_MISSED))


def _pose(x_m: float, y_m: float = 0.0) -> np.ndarray:
    return np.array([x_m, y_m, 0.8, 0.0, 0.0, 0.0, 1.0])


def _estimator(machine: PlannerRejoin, stamp_s: float, x_m: float = 0.0) -> None:
    """What the estimator publishes for its step at `stamp_s`: the offset and the pelvis (odometry)."""
    machine.heard_estimate(Stamped(stamp_s, np.array([0.08, 0.0])))
    machine.heard_pelvis(Stamped(stamp_s, _pose(x_m)))


def _tick(machine: PlannerRejoin, stamp_s: float, reactive: bool = True, controller: bool = True,
          estimator: bool = True, x_m: float = 0.0) -> StepDecision:
    """One lockstep tick as the graph orders it: the joint state, then this step's estimate and command."""
    decision = machine.joint_state(stamp_s, reactive)
    if estimator:
        _estimator(machine, stamp_s, x_m)
    if controller:
        machine.heard_command(stamp_s)
    return decision


def _walk(machine: PlannerRejoin, from_s: float, to_s: float, **kwargs: object) -> list[StepDecision]:
    return [_tick(machine, 0.005 * k, **kwargs) for k in range(round(from_s / 0.005), round(to_s / 0.005))]  # type: ignore[arg-type]


def test_one_step_per_period_with_the_estimate_of_the_previous_step() -> None:
    machine = _machine()
    decisions = _walk(machine, 0.0, 0.1)
    steps = [d for d in decisions if d.step]
    assert [round(d.stamp_s, 3) for d in steps] == [round(0.01 * k, 3) for k in range(10)]
    assert all(d.replan is None and d.wait_for_estimate is None for d in steps)
    inputs = machine.step_inputs(0.09)
    assert inputs.com_offset is not None and inputs.com_offset.stamp_s == pytest.approx(0.085)
    assert inputs.pelvis is not None and inputs.pelvis.stamp_s == pytest.approx(0.085)
    assert inputs.pelvis_source == "estimator"


def test_a_late_estimate_holds_the_step_and_one_that_overtook_its_joint_state_is_not_used() -> None:
    machine = _machine()
    _tick(machine, 0.0)
    decision = machine.joint_state(0.01, True)  # the estimate of 0.00 s is there
    assert decision.step and decision.wait_for_estimate is None
    decision = machine.joint_state(0.02, True)  # the estimate of 0.01 s is late
    assert decision.wait_for_estimate == pytest.approx((0.01 - 1e-6, 0.02 - 1e-6))
    _estimator(machine, 0.02)  # the current step's own estimate overtook the previous one's: not this step's
    assert machine.step_inputs(0.02).com_offset.stamp_s == pytest.approx(0.0)  # type: ignore[union-attr]
    _estimator(machine, 0.01)
    inputs = machine.step_inputs(0.02)
    assert inputs.com_offset.stamp_s == pytest.approx(0.01) and inputs.pelvis.stamp_s == pytest.approx(0.01)  # type: ignore[union-attr]


def test_a_restarted_planner_waits_for_the_estimated_pelvis_then_joins_on_it() -> None:
    machine = _machine()
    machine.heard_model_pelvis(Stamped(11.99, _pose(0.7)))
    first = machine.joint_state(12.0, True)
    assert not first.step  # joining: no pelvis of the graph's frame yet
    _estimator(machine, 12.0, x_m=0.5)  # the estimate arrives after the joint state
    joined = machine.joint_state(12.005, True)  # the period did not step yet: its next joint state does
    assert joined.step and joined.replan is Replan.JOINED and joined.wait_for_estimate is None
    inputs = machine.step_inputs(12.005)
    assert inputs.pelvis_source == "estimator" and inputs.pelvis.value[0] == 0.5  # type: ignore[union-attr]
    assert machine.joined_from_controller == 0 and machine.replans_from_measured_stance == 0
    assert _tick(machine, 12.02).replan is None  # only the first step joins


def test_an_estimate_that_arrived_before_the_joint_state_lets_a_restarted_planner_join_at_once() -> None:
    machine = _machine()
    _estimator(machine, 11.99, x_m=0.5)
    joined = machine.joint_state(12.0, True)
    assert joined.step and joined.replan is Replan.JOINED
    assert machine.step_inputs(12.0).pelvis.stamp_s == pytest.approx(11.99)  # type: ignore[union-attr]


def test_a_planner_joining_with_a_joining_estimator_starts_from_the_controllers_model_and_rests() -> None:
    machine = _machine()
    machine.heard_model_pelvis(Stamped(12.0, _pose(0.7, -0.05)))
    for k in range(100):  # 1 s of joint states without any estimate
        assert not _tick(machine, 12.01 + 0.01 * k, estimator=False).step
    joined = _tick(machine, 12.01 + JOIN_WAIT_FOR_ESTIMATE_S, estimator=False)
    assert joined.step and joined.replan is Replan.JOINED and "controller's model pelvis" in joined.message
    inputs = machine.step_inputs(joined.stamp_s)
    assert inputs.pelvis_source == "controller" and inputs.pelvis.value[:2].tolist() == [0.7, -0.05]  # type: ignore[union-attr]
    assert machine.joined_from_controller == 1
    later = [_tick(machine, joined.stamp_s + 0.01 * k, estimator=False) for k in range(1, 17)]
    assert not later[13].no_estimate and later[15].no_estimate and later[15].come_to_rest  # silent after 15 periods
    assert machine.step_inputs(later[-1].stamp_s).pelvis is None  # the model pelvis was for the join only


def test_an_estimator_that_stalls_and_returns_brings_the_robot_to_rest_in_reactive_mode_only() -> None:
    machine = _machine()
    _walk(machine, 0.0, 5.0)
    stalled = _walk(machine, 5.0, 5.5, estimator=False)
    steps = [d for d in stalled if d.step]
    silent = [d for d in steps if d.no_estimate]
    assert silent and silent[0].stamp_s == pytest.approx(5.0 - 0.005 + 0.01 * (ESTIMATE_MISSED + 1), abs=0.006)
    assert all(d.come_to_rest for d in silent)
    assert all(d.wait_for_estimate is not None for d in steps[1:])  # each asks for it (the node's wait gives up)
    nominal = machine.joint_state(5.5, reactive=False)
    assert nominal.no_estimate and not nominal.come_to_rest  # nominal mode does not need the estimate
    _estimator(machine, 5.5)
    back = [d for d in _walk(machine, 5.505, 5.6) if d.step]
    assert not any(d.no_estimate or d.come_to_rest for d in back)
    assert all(d.replan is None for d in back)  # the plan never stopped: no re-plan
    assert machine.replans_from_measured_stance == 0


def test_a_controller_silent_for_its_missed_periods_rests_the_planner_and_its_return_replans_once() -> None:
    machine = _machine()
    _walk(machine, 0.0, 4.0)
    gone = [d for d in _walk(machine, 4.0, 5.0, controller=False) if d.step]
    silent = [d for d in gone if d.no_controller]
    assert silent[0].stamp_s == pytest.approx(4.0 - 0.005 + 0.01 * CONTROLLER_MISSED + 0.01, abs=0.006)
    assert all(d.come_to_rest for d in silent) and all(d.replan is None for d in gone)
    back = [d for d in _walk(machine, 5.0, 5.1) if d.step]
    assert [d.replan for d in back[:2]] == [None, Replan.CONTROLLER_BACK]  # heard after the step at 5.00 s
    assert all(d.replan is None for d in back[2:]) and not back[1].no_controller
    assert machine.replans_from_measured_stance == 1


def test_a_planner_away_longer_than_the_controllers_silence_counts_its_inputs_from_its_return() -> None:
    machine = _machine()
    _walk(machine, 0.0, 9.0)
    # paused 0.6 s of sim time: the graph went on; the queued messages come after its first joint state
    returned = machine.joint_state(9.6, True)
    assert returned.step and returned.replan is Replan.AWAY and "no step for 0.61 s" in returned.message
    assert not returned.no_controller and not returned.no_estimate  # they were not silent: this planner was away
    assert machine.steps_missed_away == 1 and machine.replans_from_measured_stance == 1


def test_time_going_back_restarts_everything() -> None:
    machine = _machine()
    _walk(machine, 0.0, 3.0)
    machine.joint_state(3.0, True)  # a step that would wait for its estimate
    reset = machine.joint_state(0.0, True)
    assert reset.step and reset.replan is Replan.TIME_WENT_BACK and "time went back" in reset.message
    assert reset.wait_for_estimate is None  # a first step: nothing to wait for
    inputs = machine.step_inputs(0.0)
    assert inputs.com_offset is None and inputs.pelvis is None  # nothing from the run that is gone
    assert not _tick(machine, 0.005).step and _tick(machine, 0.01).replan is None


def test_the_estimate_a_step_needs_is_found_whatever_order_the_queued_messages_arrive_in() -> None:
    """After a pause ten queued messages per topic arrive interleaved in any order; the newest ones may come
    first. The pelvis of the estimate's step must still be there."""
    machine = _machine()
    _walk(machine, 0.0, 2.0)
    stamps = [2.0 + 0.01 * k for k in range(10)]
    for stamp in reversed(stamps):  # odometry newest first
        machine.heard_pelvis(Stamped(stamp, _pose(stamp)))
    machine.heard_estimate(Stamped(stamps[0], np.zeros(2)))
    inputs = machine.step_inputs(stamps[0] + 0.01)
    assert inputs.pelvis.stamp_s == pytest.approx(stamps[0]) and inputs.pelvis.value[0] == pytest.approx(stamps[0])  # type: ignore[union-attr]
    for stamp in stamps[: KEPT_PER_INPUT + 1]:  # an old one arriving after the buffer is full of newer ones
        machine.heard_pelvis(Stamped(stamp - 1.0, _pose(0.0)))
    assert machine.step_inputs(stamps[0] + 0.01).pelvis.stamp_s == pytest.approx(stamps[0])  # type: ignore[union-attr]


@pytest.mark.parametrize("value", [np.array([math.nan, 0.0]), np.zeros(3)])
def test_a_malformed_input_is_refused_and_changes_nothing(value: np.ndarray) -> None:
    machine = _machine()
    _walk(machine, 0.0, 0.1)
    before = machine.step_inputs(0.1)
    with pytest.raises(InputError):
        machine.heard_estimate(Stamped(0.1, value))
    with pytest.raises(InputError):
        machine.heard_pelvis(Stamped(0.1, np.concatenate([value, np.zeros(5)])))
    with pytest.raises(InputError):
        machine.heard_command(math.inf)
    after = machine.step_inputs(0.1)
    assert after.com_offset is before.com_offset and after.pelvis is before.pelvis
