"""The respawn test's whole fault schedule, headless, with the outages a loaded machine gives (docs/faults_history.md).

    .venv/bin/python bench/bench_respawn_schedule.py [--estimator 0.8 3.5] [--planner 0.8 3.5]
                                                     [--controller 0.8 3.5] [--end 40.0] [--startup-gap 0.0]
                                                     [--kills 4 11 18]

test/test_fault_injection.py::test_killed_nodes_are_restarted_and_the_walk_goes_on in the graph kills the estimator
at 4 s, the planner at 11 s and the controller at 18 s (with `step_height_m` set to 0.08 at 8 s), and each comes
back 0.7-4.0 s of sim time later (README: the outage from the kill to the watching node hearing the restarted one,
measured on loads 2-21). Here the cores play it, no DDS, every combination of the outages given (sim time, from the
kill to the restarted node's first step), one branch per outage forked at each kill, as the graph does:
- estimator dead: the planner gets no estimate, and after its `estimate_missed_periods` rests (no_estimate);
  restarted: a new estimator steps from the measured joints and publishes only once it has joined the planner's
  frame on a planner reference (`frame_shift_xy`, as com_estimator_node); the planner walks on at its first estimate;
- planner dead: no new reference, the controller holds after its reference_timeout_s (no_reference); restarted: a
  new planner (with the runtime step_height_m) starts from the measured joints and the estimated pelvis;
- controller dead: the simulator holds its last command, the planner rests after `controller_missed_periods`;
  restarted: a new controller as its node starts (HeadlessRunner.restart_controller; joins the planner's frame on the
  re-plan), the arm pose re-sent (the scenario driver re-sends it at the command rate), the planner re-plans
  from the measured stance at its next step. `--startup-gap`: what a recorded graph run showed at that return, the
  restarted controller's first tick, then none for that long (the bridge holding the command), then the planner
  re-planning twice, 10 ms apart (the gap in the commands is longer than `held_replan_periods`).
Per combination: whether and when it fell, how far the true pelvis went forward from 0.5 s after the controller's
return to the end (the test asks > 0.05 m), the largest |controller model - true pelvis| in the plane and the
largest model - IMU angle after that return. One child at a time: two processes, one simulating.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from fault_injection import RESPAWN_RUN_S, respawn_faults, walk_scenario
from forked_child import fallen, in_child

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.estimator.base_state import frame_shift_xy
from centauro_payload_walk.estimator.com_estimator import ComEstimator
from centauro_payload_walk.estimator.config import ESTIMATOR_PERIOD_S, EstimatorConfig
from centauro_payload_walk.planner.com_planner import ComPlanner
from centauro_payload_walk.planner.config import PlannerConfig
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.scenario import arm_pose_table, parse_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

RETUNE_S, STEP_HEIGHT_M = 8.0, 0.08  # the test's runtime change of the planner's step_height_m
_PLANNER = parameter_defaults("com_planner")
ESTIMATE_MISSED_S = 0.01 * float(_PLANNER["estimate_missed_periods"])
CONTROLLER_MISSED_S = 0.01 * float(_PLANNER["controller_missed_periods"])


class Schedule:
    """The runner and what the graph's degraded modes do while a node is dead or joining."""

    def __init__(self, runner: HeadlessRunner, end_s: float) -> None:
        self.runner, self.end_s = runner, end_s
        self.criteria = JudgingCriteria()
        self.fell_s: float | None = None
        self.retuned = False
        self.startup_gap_s = 0.0  # a restarted controller's gap in its ticks after the first one (graph: 0.125 s)

    def run_until(self, until_s: float, gone: frozenset[str] = frozenset(),
                  each_tick: Callable[[], None] | None = None) -> bool:
        """Tick until `until_s` (or a fall); False once fallen."""
        runner = self.runner
        while self.fell_s is None and runner.sim.time_s < min(until_s, self.end_s) - 1e-9:
            if not self.retuned and runner.sim.time_s >= RETUNE_S - 1e-9:
                self.retuned = True
                runner.planner.set_config(planner_config(runner))
            if each_tick is not None:
                each_tick()
            if fallen(runner.tick(gone=gone), self.criteria):
                self.fell_s = runner.sim.time_s
        return self.fell_s is None

    def estimator_outage(self, kill_s: float, outage_s: float) -> None:
        runner = self.runner
        self.run_until(kill_s + ESTIMATE_MISSED_S, frozenset({"com_estimator"}))
        runner.planner.come_to_rest(True)  # no_estimate (reactive)
        self.run_until(kill_s + outage_s, frozenset({"com_estimator"}))
        config = EstimatorConfig.from_parameters(runner.config.parameters("com_estimator"))
        joining = ComEstimator(config, runner.robot)
        next_step_s = runner.sim.time_s

        def step_joining() -> None:  # steps on the 10 ms periods before the runner's tick, as the node would
            nonlocal next_step_s
            if runner.sim.time_s < next_step_s - 1e-9:
                return
            next_step_s += ESTIMATOR_PERIOD_S
            joining.step(runner.sim.joint_state(), runner.sim.imu())
            reference = runner.reference
            if reference is not None and joining.base_state is not None:
                shift = frame_shift_xy(joining.base_state, reference.controller_reference().foot_position_m,
                                       reference.in_contact)
                if shift is not None:
                    joining.shift_xy(shift)
                    runner.estimator = joining  # publishes from its next step on

        while self.fell_s is None and runner.estimator is not joining and runner.sim.time_s < self.end_s - 1e-9:
            self.run_until(runner.sim.time_s + 0.005, frozenset({"com_estimator"}), step_joining)
        self.run_until(runner.sim.time_s + ESTIMATOR_PERIOD_S + 0.005)  # its first estimate reaches the planner
        runner.planner.come_to_rest(False)

    def planner_outage(self, kill_s: float, outage_s: float) -> None:
        runner = self.runner
        self.run_until(kill_s + outage_s, frozenset({"com_planner"}))
        runner.planner = ComPlanner(planner_config(runner), runner.robot, runner.config.scenario.terrain)

    def controller_outage(self, kill_s: float, outage_s: float) -> dict[str, float]:
        runner = self.runner
        command = runner.last_command
        while self.fell_s is None and runner.sim.time_s < kill_s + outage_s - 1e-9:
            if runner.sim.time_s >= kill_s + CONTROLLER_MISSED_S:
                runner.planner.come_to_rest(True)  # no_controller
            truth = runner.tick(held_command=command)
            if fallen(truth, self.criteria):
                self.fell_s = runner.sim.time_s
        back_s = runner.sim.time_s
        command = runner.restart_controller()  # its first tick has no IMU yet: the simulator gets that command
        if fallen(runner.tick(held_command=command), self.criteria):
            self.fell_s = runner.sim.time_s
        if self.startup_gap_s > 0.0:  # graph: its first tick, then none for a while (start-up), the bridge holding
            while self.fell_s is None and runner.sim.time_s < back_s + 0.005 + self.startup_gap_s - 1e-9:
                if fallen(runner.tick(held_command=command), self.criteria):
                    self.fell_s = runner.sim.time_s
        runner.planner.come_to_rest(False)
        runner.planner.reset()
        if self.startup_gap_s > 0.0:  # and the planner re-plans again at its next step for that gap in the commands
            self.run_until(runner.sim.time_s + 0.01)
            runner.planner.reset()
        max_gap, max_tilt, x_from = 0.0, 0.0, None

        def follow() -> None:
            nonlocal max_gap, max_tilt, x_from
            truth = runner.sim.ground_truth()
            if x_from is None and runner.sim.time_s >= back_s + 0.5:
                x_from = float(truth.pelvis_position_m[0])
            if runner.controller.frame_joins:
                model = runner.controller.model_configuration
                max_gap = max(max_gap, float(np.linalg.norm(model[:2] - truth.pelvis_position_m[:2])))
                max_tilt = max(max_tilt, math.degrees(runner.controller.orientation_discrepancy_rad(runner.sim.imu())))

        self.run_until(self.end_s, each_tick=follow)
        end_x = float(runner.sim.ground_truth().pelvis_position_m[0])
        return {"back_s": back_s, "walked_after_m": math.nan if x_from is None else end_x - x_from,
                "max_model_gap_m": max_gap, "max_tilt_deg": max_tilt}


def planner_config(runner: HeadlessRunner) -> PlannerConfig:
    values = runner.config.parameters("com_planner")
    values["step_height_m"] = STEP_HEIGHT_M
    return PlannerConfig.from_parameters(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--estimator", nargs="+", type=float, default=[0.8, 3.5], help="outages [s, sim time]")
    parser.add_argument("--planner", nargs="+", type=float, default=[0.8, 3.5])
    parser.add_argument("--controller", nargs="+", type=float, default=[0.8, 3.5])
    parser.add_argument("--end", dest="end_s", type=float, default=RESPAWN_RUN_S)
    parser.add_argument("--kills", nargs=3, type=float, default=[fault.at_s for fault in respawn_faults()],
                        help="sim times of the estimator's, planner's and controller's kills [s]")
    parser.add_argument("--startup-gap", dest="startup_gap_s", type=float, default=0.0,
                        help="sim s without ticks after the restarted controller's first, then two re-plans 10 ms "
                             "apart (a recorded graph run: 0.125 s)")
    args = parser.parse_args()
    kills = list(args.kills)
    scenario = parse_scenario("fault", walk_scenario(args.end_s), arm_pose_table())
    schedule = Schedule(HeadlessRunner(RunConfig(scenario=scenario, reactive=True)), args.end_s)
    schedule.startup_gap_s = args.startup_gap_s
    print(f"kills at {kills} s (estimator, planner, controller), outages in sim time, run to {args.end_s} s, "
          f"restarted controller's start-up gap {args.startup_gap_s} s")
    print("| estimator out [s] | planner out [s] | controller out [s] | fell at [s] | controller back at [s] | "
          "walked from 0.5 s after it [m] | max model - true pelvis after [m] | max model - IMU after [deg] |")
    print("|---:|---:|---:|---|---:|---:|---:|---:|")
    schedule.run_until(kills[0])
    for estimator_s in args.estimator:
        in_child(partial(_estimator_branch, schedule, kills, args, estimator_s))


def _estimator_branch(schedule: Schedule, kills: list[float], args: argparse.Namespace,
                      estimator_s: float) -> dict[str, Any]:
    schedule.estimator_outage(kills[0], estimator_s)
    if not schedule.run_until(kills[1]):
        _print((estimator_s,), schedule.fell_s, {})
        return {}
    for planner_s in args.planner:
        in_child(partial(_planner_branch, schedule, kills, args, (estimator_s, planner_s)))
    return {}


def _planner_branch(schedule: Schedule, kills: list[float], args: argparse.Namespace,
                    outages: tuple[float, float]) -> dict[str, Any]:
    schedule.planner_outage(kills[1], outages[1])
    if not schedule.run_until(kills[2]):
        _print(outages, schedule.fell_s, {})
        return {}
    for controller_s in args.controller:
        row = in_child(partial(_controller_leaf, schedule, kills[2], controller_s))
        _print((*outages, controller_s), row["fell_s"], row)
    return {}


def _controller_leaf(schedule: Schedule, kill_s: float, outage_s: float) -> dict[str, Any]:
    row = schedule.controller_outage(kill_s, outage_s)
    return {"fell_s": schedule.fell_s, **row}


def _print(outages: tuple[float, ...], fell_s: float | None, row: dict[str, Any]) -> None:
    """One row; a branch that fell before the next kill has fewer outages (the rest: "-")."""
    def number(value: Any, digits: int = 2) -> str:
        return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"

    cells = [number(outage, 1) for outage in outages] + ["-"] * (3 - len(outages))
    fell = "no" if fell_s is None else f"{fell_s:.2f}"
    print(f"| {' | '.join(cells)} | {fell} | {number(row.get('back_s'))} | {number(row.get('walked_after_m'))} | "
          f"{number(row.get('max_model_gap_m'), 3)} | {number(row.get('max_tilt_deg'), 1)} |", flush=True)


if __name__ == "__main__":
    main()
