"""The simulator's lockstep barrier (sim_bridge/lockstep.py), ROS-free: what a tick waits for, absence, pacing."""

from __future__ import annotations

from sim_bridge.lockstep import COMMAND, LockstepBarrier, readers_missing

PERIOD_S = 0.005


def _barrier() -> LockstepBarrier:
    barrier = LockstepBarrier.for_outputs({COMMAND: 1, "est": 2, "plan": 2}, PERIOD_S, timeout_s=0.5,
                                          startup_timeout_s=10.0)
    barrier.start_tick(0, now_wall_s=0.0)
    return barrier


def test_a_tick_waits_for_every_output_due_at_it() -> None:
    barrier = _barrier()
    assert barrier.waiting_for == {COMMAND, "est", "plan"}  # tick 0 is a 10 ms boundary
    barrier.arrived(COMMAND, 0.0)
    barrier.arrived("est", 0.0)
    assert not barrier.ready(0.001)
    barrier.arrived("plan", 0.005)  # not this tick's output: still waiting
    assert not barrier.ready(0.001)
    barrier.arrived("plan", 0.0)
    assert barrier.ready(0.001)
    barrier.start_tick(1, 0.002)  # 5 ms: only the command is due
    assert barrier.waiting_for == {COMMAND}
    barrier.arrived(COMMAND, PERIOD_S)
    assert barrier.ready(0.003)


def test_a_late_output_is_absent_until_it_publishes_again() -> None:
    barrier = _barrier()
    for key in (COMMAND, "est", "plan"):
        barrier.arrived(key, 0.0)
    barrier.start_tick(2, 1.0)
    barrier.arrived(COMMAND, 2 * PERIOD_S)
    barrier.arrived("plan", 2 * PERIOD_S)
    assert barrier.expire(1.4) == [] and not barrier.ready(1.4)  # deadline 0.5 s not yet passed
    assert barrier.expire(1.6) == ["est"] and barrier.ready(1.6)
    assert not barrier.outputs["est"].present and barrier.outputs["est"].misses == 1
    barrier.start_tick(4, 1.7)
    assert barrier.waiting_for == {COMMAND, "plan"}  # the absent estimator is not waited for
    barrier.arrived("est", 2 * PERIOD_S)  # a late output of an earlier tick: it is alive
    barrier.start_tick(6, 1.8)
    assert barrier.waiting_for == {COMMAND, "est", "plan"}


def test_without_a_command_the_simulator_steps_on_the_wall_clock() -> None:
    barrier = _barrier()
    barrier.expire(20.0)  # nothing answered tick 0 within the start-up timeout
    assert all(not o.present for o in barrier.outputs.values())
    barrier.start_tick(1, 20.0)
    assert barrier.waiting_for == frozenset()
    assert not barrier.ready(20.0 + 0.5 * PERIOD_S)  # not faster than real time
    assert barrier.ready(20.0 + PERIOD_S)


def test_the_wall_clock_pace_counts_from_the_steps_beginning() -> None:
    barrier = _barrier()
    barrier.expire(20.0)
    barrier.start_tick(1, now_wall_s=20.003, step_began_wall_s=20.0)  # the step itself took 3 ms
    assert not barrier.ready(20.0 + 0.5 * PERIOD_S)
    assert barrier.ready(20.0 + PERIOD_S)  # the next 5 ms poll steps: real time, not every other poll


def test_tick_zero_waits_for_the_start_up_timeout() -> None:
    barrier = _barrier()
    barrier.arrived(COMMAND, 0.0)
    assert barrier.expire(5.0) == [] and not barrier.ready(5.0)  # past the tick timeout, within the start-up one
    assert barrier.expire(10.5) == ["est", "plan"] and barrier.ready(10.5)


def test_with_one_tick_of_latency_a_step_waits_for_the_outputs_of_the_tick_before() -> None:
    barrier = LockstepBarrier.for_outputs({COMMAND: 1, "est": 2, "plan": 2}, PERIOD_S, timeout_s=0.5,
                                          startup_timeout_s=10.0, latency_ticks=1)
    barrier.start_tick(0, now_wall_s=0.0)
    assert barrier.waiting_for == {COMMAND, "est", "plan"}  # the start: tick 0's own answers (nodes are up)
    for key in (COMMAND, "est", "plan"):
        barrier.arrived(key, 0.0)
    assert barrier.ready(0.001)
    barrier.start_tick(1, 0.002)  # awaits tick 0 again: every output answered it already
    assert barrier.waiting_for == frozenset() and barrier.ready(0.002)
    barrier.start_tick(2, 0.003)  # the step from tick 2 applies the command of tick 1
    assert barrier.waiting_for == {COMMAND}
    barrier.arrived(COMMAND, 2 * PERIOD_S)  # tick 2's own command (computed beside this step) is not awaited
    assert not barrier.ready(0.004)
    barrier.arrived(COMMAND, PERIOD_S)
    assert barrier.ready(0.004)
    barrier.arrived("est", 2 * PERIOD_S)  # computed beside the step from tick 2, before the wait for it began
    barrier.start_tick(3, 0.005)
    assert barrier.waiting_for == {"plan"}  # tick 2's command and estimate are in
    barrier.arrived("plan", 2 * PERIOD_S)
    assert barrier.ready(0.006)


def test_the_start_waits_for_its_readers_after_the_outputs_within_the_start_up_timeout() -> None:
    barrier = LockstepBarrier.for_outputs({COMMAND: 1}, PERIOD_S, timeout_s=0.5, startup_timeout_s=10.0,
                                          start_readers=("bag_recorder",))
    barrier.start_tick(0, now_wall_s=0.0)
    barrier.arrived(COMMAND, 0.0)
    assert barrier.start_missing == {"bag_recorder"} and not barrier.ready(1.0)  # nothing said of it yet
    barrier.hold_start(["bag_recorder on /sim/ground_truth/zmp"])
    assert not barrier.ready(1.0) and barrier.expire(5.0) == []
    barrier.hold_start([])  # it reads every judged topic now
    assert barrier.ready(5.0)
    barrier.start_tick(1, 5.0)
    barrier.hold_start(["bag_recorder on /sim/ground_truth/zmp"])  # after tick 0 the start readers do not count
    barrier.arrived(COMMAND, PERIOD_S)
    assert barrier.ready(5.1) and barrier.start_missing == frozenset()


def test_a_start_reader_that_never_comes_is_given_up_at_the_start_up_timeout_and_again_awaited_after_a_reset() -> None:
    barrier = LockstepBarrier.for_outputs({COMMAND: 1}, PERIOD_S, timeout_s=0.5, startup_timeout_s=10.0,
                                          start_readers=("bag_recorder",))
    barrier.start_tick(0, now_wall_s=0.0)
    barrier.arrived(COMMAND, 0.0)
    barrier.hold_start(["bag_recorder on /sim/ground_truth/zmp"])
    assert barrier.expire(10.5) == ["bag_recorder on /sim/ground_truth/zmp"] and barrier.ready(10.5)
    barrier.hold_start(["bag_recorder on /sim/ground_truth/zmp"])  # given up: not waited for again in this start
    assert barrier.ready(10.6)
    barrier.start_tick(0, now_wall_s=20.0)  # a reset
    barrier.arrived(COMMAND, 0.0)
    assert barrier.start_missing == {"bag_recorder"} and not barrier.ready(20.1)


def test_readers_missing_names_each_reader_not_subscribed_to_each_topic() -> None:
    subscribers = {"/sim/ground_truth/zmp": {"bag_recorder", "viewer"}, "/com_planner/contacts": {"viewer"}}
    assert readers_missing(("bag_recorder",), subscribers) == ["bag_recorder on /com_planner/contacts"]
    assert readers_missing(("bag_recorder",), {"/sim/ground_truth/zmp": {"bag_recorder"}}) == []
    assert readers_missing((), subscribers) == []
