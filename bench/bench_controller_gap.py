"""A controller gone for a while mid-walk at every gait phase (docs/faults_history.md): headless, no DDS.

    .venv/bin/python bench/bench_controller_gap.py [--from 8.0] [--to 14.0] [--every 0.25] [--gap 1.5 ...]
                                                   [--restart] [--startup-gap 0.0] [--after 8.0]

The fault scenario (test-1 reactive, 2 x 10 kg, 0.05 m/s from 2 s) runs once; at each instant the process forks
and the child plays what the graph does when the controller dies (`--restart`) or is paused: for `--gap` s of
sim time the simulator holds the controller's last command (sim_bridge's no_command), the planner goes on and,
after its `controller_missed_periods`, comes to rest (no_controller); then the controller is back (restarted: a
new one from its first joint state, which joins the planner's frame on its first reference; paused: the same one)
and the planner re-plans from the measured stance at its next step, as com_planner_node does when its
no_controller mode ends (or, after a gap shorter than `controller_missed_periods`, when the gap in the command
stamps exceeds `held_replan_periods`). A restarted node's first tick has no IMU yet (no base state, no reference
tracked); `--startup-gap`: after that first tick none for so long (a respawned node's start-up in a recorded graph
run: 0.125 s), the simulator holding the command, and the planner re-plans once more. Per instant and gap: whether
and when it fell, and the largest |true pelvis - controller model| in the plane and the mean / largest angle between
the controller's model and the IMU's orientation after the return (after the join, restarted). One child at a
time: two processes, one simulating.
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
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.scenario import arm_pose_table, parse_scenario
from centauro_payload_walk.sensor_samples import JointCommand
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

CONTROLLER_MISSED_S = 0.01 * float(parameter_defaults("com_planner")["controller_missed_periods"])
HELD_REPLAN_S = 0.01 * float(parameter_defaults("com_planner")["held_replan_periods"])


def main() -> None:
    parser = gait_phase_parser(__doc__, every_s=0.25)
    parser.add_argument("--gap", dest="gaps_s", type=float, nargs="+", default=[1.5], help="outages [s, sim time]")
    parser.add_argument("--restart", action="store_true")
    parser.add_argument("--startup-gap", dest="startup_gap_s", type=float, default=0.0,
                        help="restarted: sim s without ticks after its first one [s]")
    args = parser.parse_args()
    scenario = parse_scenario("fault", walk_scenario(args.end_s + max(args.gaps_s) + args.startup_gap_s
                                                     + args.after_s + 1.0), arm_pose_table())
    runner = HeadlessRunner(RunConfig(scenario=scenario, reactive=True))
    instants = list(np.arange(args.start_s, args.end_s + 1e-9, args.every_s))
    print(f"{'restart' if args.restart else 'pause'}, start-up gap {args.startup_gap_s} s, {args.after_s} s after")
    print("| gone at [s] | gap [s] | fell at [s] | max model - true pelvis after [m] | model - IMU orientation, "
          "mean / max [deg] | frame shift [m] |")
    print("|---:|---:|---|---:|---:|---:|")
    while instants:
        runner.tick()
        if runner.sim.time_s >= instants[0] - 1e-9:
            gone_s = instants.pop(0)
            for gap_s in args.gaps_s:
                row = _gap_in_child(runner, gone_s, gap_s, args)
                fell = "no" if row["fell_s"] is None else f"{row['fell_s']:.2f}"
                print(f"| {gone_s:.2f} | {gap_s:.2f} | {fell} | {row['max_model_gap_m']:.3f} | "
                      f"{row['tilt_mean_deg']:.2f} / {row['tilt_max_deg']:.2f} | {row['shift_m']:.3f} |", flush=True)


def _gap_in_child(runner: HeadlessRunner, gone_s: float, gap_s: float,
                  args: argparse.Namespace) -> dict[str, float | None]:
    def hold(until_s: float, command: JointCommand | None, silent: bool = True) -> None:
        while runner.sim.time_s < until_s - 1e-9:
            if silent and runner.sim.time_s >= gone_s + CONTROLLER_MISSED_S:
                runner.planner.come_to_rest(True)  # no_controller
            runner.tick(held_command=command)

    def work() -> dict[str, float | None]:
        criteria = JudgingCriteria()
        back_s, end_s = gone_s + gap_s, gone_s + gap_s + args.startup_gap_s + args.after_s
        hold(back_s, runner.last_command)
        replans = 1 if gap_s > HELD_REPLAN_S else 0  # the planner re-plans when it hears the controller again
        if args.restart:  # as the node restarts: its first tick has no IMU yet (HeadlessRunner.restart_controller)
            command = runner.restart_controller()
            hold(runner.sim.time_s + 0.005, command)
            if args.startup_gap_s > 0.0:  # the planner heard that first command: not silent any more
                hold(runner.sim.time_s + args.startup_gap_s, command, silent=False)
                replans += 1 if args.startup_gap_s > HELD_REPLAN_S else 0
        fell_s, max_gap, tilts = None, 0.0, []
        next_replan_s = runner.sim.time_s
        while runner.sim.time_s < end_s - 1e-9:
            if replans and runner.sim.time_s >= next_replan_s - 1e-9 and \
                    abs(runner.sim.time_s / 0.01 - round(runner.sim.time_s / 0.01)) < 1e-6:
                runner.planner.come_to_rest(False)  # a planner step: the re-plan(s), 10 ms apart
                runner.planner.reset()
                replans -= 1
                next_replan_s = runner.sim.time_s + 0.01
            truth = runner.tick()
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
