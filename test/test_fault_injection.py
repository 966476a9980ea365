"""Fault injection in the node graph (`payload_walk up`, test-1 reactive with 2 x 10 kg): SIGKILL of the estimator,
planner and controller with and without --respawn, and each paused by SIGSTOP for 1.4 s of sim time (SIGCONT when the
clock passed it: CI's 2 s wall-clock pauses on its quiet machine, the same fault on a loaded one). With respawn the
robot does not fall and walks on; without, it comes to rest and does not fall. Real signals to real processes."""

from __future__ import annotations

from pathlib import Path

import pytest
from fault_injection import (
    PAUSE_RUN_S,
    RESPAWN_RUN_S,
    RETUNED_STEP_HEIGHT_M,
    Fault,
    PlannerRetune,
    moved_m,
    pause_faults,
    real_time_factor,
    respawn_faults,
    run_with_faults,
)

NODES = ("com_estimator", "com_planner", "whole_body_controller")


def _assert_walked(run, what: str) -> None:  # type: ignore[no-untyped-def]
    assert run.metrics, run.output[-4000:]
    falls = run.metrics["falls"]
    if falls["fell"]:  # how the true pelvis went in the 4 s before the fall: (sim time, x)
        before = [(round(t, 1), round(x, 3)) for t, x in run.watch.pelvis_x_history
                  if falls["time_s"] - 4.0 <= t <= falls["time_s"] + 0.5]
        raise AssertionError((what, falls, before, [f.__dict__ for f in run.faults], run.output[-2000:]))


# Fell in 3 of 55 graph plays on 2026-12-18 before two planner fixes after the controller's restart (a front foot
# held up ahead landing over a tipping CoM; a lift-off planned on schedule after a gap in the command, then refused),
# 1 of 20 with the first, 0 of 32 with both (bench_faults --only respawn; docs/faults_history.md)
@pytest.mark.scenario
def test_killed_nodes_are_restarted_and_the_walk_goes_on(spinner, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Each of estimator, planner, controller killed and restarted in one walk: no fall, and it walks on."""
    faults = respawn_faults()
    retune = PlannerRetune(spinner)
    run = run_with_faults(spinner, tmp_path, faults, duration_s=RESPAWN_RUN_S, respawn=True,
                          actions=retune.actions(faults))
    print("\n".join(run.table_rows(respawn=True)))
    assert retune.read_back_m == [RETUNED_STEP_HEIGHT_M], retune.read_back_m
    assert run.returncode == 0, run.output[-4000:]
    _assert_walked(run, "respawn")
    for fault in faults:
        assert fault.degraded_s is not None and fault.recovered_s is not None, (fault, run.output[-4000:])
        assert f"{fault.node} died (-9): restarting" in run.output
    assert moved_m(run.watch, faults[-1].recovered_s + 0.5, RESPAWN_RUN_S) > 0.05  # walks on after the last restart
    degraded = run.metrics["degraded_modes"]["nodes"]
    assert degraded["/com_planner"]["no_estimate"]["entries"] >= 1
    assert degraded["/whole_body_controller"]["no_reference"]["time_s"] > 0.0


@pytest.mark.scenario
@pytest.mark.parametrize("node", NODES)
def test_a_killed_node_without_respawn_brings_the_robot_to_rest(spinner, tmp_path: Path, node: str) -> None:  # type: ignore[no-untyped-def]
    fault = Fault(5.0, node, "kill")
    run = run_with_faults(spinner, tmp_path, [fault], duration_s=13.0, respawn=False, wall_timeout_s=300.0)
    print("\n".join(run.table_rows(respawn=False)))
    if "wall timeout" in run.output and run.watch.clock_history and run.watch.clock_history[-1][1] < 12.0:
        # Seen once (CI of 744ab6d, 2026-12-17, the controller killed): the simulator's clock stopped for good,
        # its main thread blocked in a publish inside Fast DDS's shared-memory transport (py-spy --native:
        # SharedMemManager::Port::regenerate_port -> interprocess_mutex::lock, a lock the killed process held).
        # A stall of this package's own code would leave the bridge stepping on the wall clock (no_command).
        pytest.xfail(f"the simulator's clock stopped at {run.watch.clock_history[-1][1]:.2f} s of sim time after "
                     "the SIGKILL: Fast DDS shared-memory transport lock held by the killed process "
                     "(docs/faults_history.md)")
    assert run.returncode == 1, run.output[-4000:]  # a node died: reported, but the others went on
    assert f"{node} was killed (-9); the others go on" in run.output
    _assert_walked(run, node)
    assert fault.degraded_s is not None and fault.recovered_s is None, fault
    assert abs(moved_m(run.watch, 10.0, 13.0)) < 0.02  # at rest
    # lockstep goes on without the dead node: no stall below the pace it had (0.05x before issue 17)
    before = real_time_factor(run.watch, 2.0, fault.at_s)
    after = real_time_factor(run.watch, fault.at_s + 1.0, 13.0)
    assert before is not None and after is not None and after >= 0.5 * before, (before, after)


@pytest.mark.scenario
def test_nodes_paused_for_1_4_s_of_sim_time_rejoin(spinner, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    faults = pause_faults()
    run = run_with_faults(spinner, tmp_path, faults, duration_s=PAUSE_RUN_S, respawn=False)
    print("\n".join(run.table_rows(respawn=False)))
    assert run.returncode == 0, run.output[-4000:]
    _assert_walked(run, "SIGSTOP")
    for fault in faults:
        assert fault.degraded_s is not None and fault.recovered_s is not None, (fault, run.output[-4000:])
    assert moved_m(run.watch, faults[-1].recovered_s + 0.5, PAUSE_RUN_S) > 0.03
