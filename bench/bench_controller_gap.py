"""A controller gone for a while mid-walk at every gait phase (docs/faults_history.md): headless, no DDS.

    .venv/bin/python bench/bench_controller_gap.py [--from 8.0] [--to 14.0] [--every 0.25] [--gap 1.5]
                                                   [--restart] [--after 8.0]

The fault scenario (test-1 reactive, 2 x 10 kg, 0.05 m/s from 2 s) runs once; at each instant the process forks
and the child plays what the graph does when the controller dies (`--restart`) or is paused: for `--gap` s of
sim time the simulator holds the controller's last command (sim_bridge's no_command), the planner goes on and,
after its `controller_missed_periods`, comes to rest (no_controller); then the controller is back (restarted: a
new one from the measured joints, which joins the planner's frame on its first reference; paused: the same one)
and the planner re-plans from the measured stance at its next step, as com_planner_node does when its
no_controller mode ends. Per instant: whether and when it fell, and the largest |true pelvis - controller model|
in the plane and the mean / largest angle between the controller's model and the IMU's orientation after the
return (after the join, restarted). One child at a time: two processes, one simulating.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from fault_injection import walk_scenario
from forked_child import fallen, gait_phase_parser, in_child

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.controller.config import ControllerConfig
from centauro_payload_walk.controller.whole_body_controller import WholeBodyController
from centauro_payload_walk.estimator.com_estimator import contact_thresholds
from centauro_payload_walk.estimator.config import EstimatorConfig
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.scenario import arm_pose_table, parse_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

CONTROLLER_MISSED_S = 0.01 * float(parameter_defaults("com_planner")["controller_missed_periods"])


def main() -> None:
    parser = gait_phase_parser(__doc__, every_s=0.25)
    parser.add_argument("--gap", dest="gap_s", type=float, default=1.5)
    parser.add_argument("--restart", action="store_true")
    args = parser.parse_args()
    scenario = parse_scenario("fault", walk_scenario(args.end_s + args.gap_s + args.after_s + 1.0), arm_pose_table())
    runner = HeadlessRunner(RunConfig(scenario=scenario, reactive=True))
    instants = list(np.arange(args.start_s, args.end_s + 1e-9, args.every_s))
    print(f"gap {args.gap_s} s, {'restart' if args.restart else 'pause'}")
    print("| gone at [s] | fell at [s] | max model - true pelvis after [m] | model - IMU orientation, mean / max "
          "[deg] | frame shift [m] |")
    print("|---:|---|---:|---:|---:|")
    while instants:
        runner.tick()
        if runner.sim.time_s >= instants[0] - 1e-9:
            row = _gap_in_child(runner, instants.pop(0), args)
            fell = "no" if row["fell_s"] is None else f"{row['fell_s']:.2f}"
            print(f"| {row['gone_s']:.2f} | {fell} | {row['max_model_gap_m']:.3f} | {row['tilt_mean_deg']:.2f} / "
                  f"{row['tilt_max_deg']:.2f} | {row['shift_m']:.3f} |", flush=True)


def _gap_in_child(runner: HeadlessRunner, gone_s: float, args: argparse.Namespace) -> dict[str, float | None]:
    def work() -> dict[str, float | None]:
        criteria, command = JudgingCriteria(), runner.last_command
        back_s, end_s = gone_s + args.gap_s, gone_s + args.gap_s + args.after_s
        while runner.sim.time_s < back_s - 1e-9:
            if runner.sim.time_s >= gone_s + CONTROLLER_MISSED_S:
                runner.planner.come_to_rest(True)
            runner.tick(held_command=command)
        if args.restart:
            config = ControllerConfig.from_parameters(runner.config.parameters("whole_body_controller"))
            estimator = EstimatorConfig.from_parameters(runner.config.parameters("com_estimator"))
            runner.controller = WholeBodyController(config, runner.robot, contact_thresholds(estimator))
            runner.controller.reset(runner.sim.joint_state().position_rad, in_running_graph=True)
        fell_s, max_gap, replanned, tilts = None, 0.0, False, []
        while runner.sim.time_s < end_s - 1e-9:
            truth = runner.tick()
            if not replanned:  # the planner heard the controller's first command: it re-plans at its next step
                runner.planner.come_to_rest(False)
                runner.planner.reset()
                replanned = True
            if runner.controller.frame_joins or not args.restart:  # a restarted one is elsewhere until it joins
                model = runner.controller.model_configuration
                max_gap = max(max_gap, float(np.linalg.norm(model[:2] - truth.pelvis_position_m[:2])))
                tilts.append(math.degrees(runner.controller.orientation_discrepancy_rad(runner.sim.imu())))
            if fallen(truth, criteria):
                fell_s = runner.sim.time_s
                break
        return {"gone_s": gone_s, "fell_s": fell_s, "max_model_gap_m": max_gap,
                "tilt_mean_deg": float(np.mean(tilts)) if tilts else math.nan,
                "tilt_max_deg": max(tilts, default=math.nan), "shift_m": runner.controller.last_frame_shift_m}

    return in_child(work)


if __name__ == "__main__":
    main()
