"""A planner re-initialised mid-walk at every gait phase (docs/faults_history.md): headless, no DDS.

    .venv/bin/python bench/bench_planner_reset.py [--from 8.0] [--to 14.0] [--every 0.1] [--after 8.0]

The fault scenario (test-1 reactive, 2 x 10 kg, 0.05 m/s from 2 s) runs once; at each instant the process forks
and the child calls `planner.reset()` (the planner starts over from the measured joints and the estimated pelvis,
as a restarted planner does) and runs `--after` seconds of sim time. 8.0-14.0 s is one crawl cycle (4 strides of
1.5 s). Per instant: whether and when it fell, the largest reference CoM speed after the reset (walking, before
it: printed last), the largest forward speed of the true pelvis over 50 ms after it (the first strides' lunge;
walking: printed last) and the solves that failed after it. One child at a time: two processes, one simulating.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from fault_injection import walk_scenario
from forked_child import fallen, gait_phase_parser, in_child

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.scenario import arm_pose_table, parse_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

SPEED_TICKS = 10  # the true pelvis's forward speed over 50 ms


def main() -> None:
    parser = gait_phase_parser(__doc__, every_s=0.1)
    args = parser.parse_args()
    scenario = parse_scenario("fault", walk_scenario(args.end_s + args.after_s + 1.0), arm_pose_table())
    runner = HeadlessRunner(RunConfig(scenario=scenario, reactive=True))
    instants = list(np.arange(args.start_s, args.end_s + 1e-9, args.every_s))
    walking_max, walking_forward_max, pelvis_x = 0.0, 0.0, []
    print("| reset [s] | fell at [s] | max reference speed after [m/s] | max true pelvis forward speed after [m/s] "
          "| failed solves after |")
    print("|---:|---|---:|---:|---:|")
    while instants:
        pelvis_x.append(runner.tick().pelvis_position_m[0])
        if runner.sim.time_s > 3.0:
            walking_max = max(walking_max, _reference_speed(runner))
            walking_forward_max = max(walking_forward_max, _forward_mps(pelvis_x, runner))
        if runner.sim.time_s >= instants[0] - 1e-9:
            row = _reset_in_child(runner, instants.pop(0), args.after_s)
            fell = "no" if row["fell_s"] is None else f"{row['fell_s']:.2f}"
            print(f"| {row['reset_s']:.1f} | {fell} | {row['max_speed_mps']:.2f} | {row['max_forward_mps']:.2f} | "
                  f"{row['failed_solves']} |", flush=True)
    print(f"walking without a reset (3 s to the last instant): max reference speed {walking_max:.2f} m/s, max true "
          f"pelvis forward speed {walking_forward_max:.2f} m/s")


def _reference_speed(runner: HeadlessRunner) -> float:
    reference = runner.reference
    return 0.0 if reference is None else float(np.linalg.norm(reference.com_velocity_mps[:2]))


def _forward_mps(pelvis_x: list[float], runner: HeadlessRunner) -> float:
    """Over the last SPEED_TICKS ticks (0 before there are that many)."""
    if len(pelvis_x) <= SPEED_TICKS:
        return 0.0
    return (pelvis_x[-1] - pelvis_x[-1 - SPEED_TICKS]) / (SPEED_TICKS * runner.sim.config.control_period_s)


def _failures(runner: HeadlessRunner) -> int:
    stats = runner.planner.last_solve_stats
    return 0 if stats is None else stats.failures_total


def _reset_in_child(runner: HeadlessRunner, reset_s: float, after_s: float) -> dict[str, float | int | None]:
    def work() -> dict[str, float | int | None]:  # the child: reset, run on
        criteria, failures, end_s = JudgingCriteria(), _failures(runner), runner.sim.time_s + after_s
        runner.planner.reset()
        fell_s, max_speed, max_forward, pelvis_x = None, 0.0, 0.0, []
        while runner.sim.time_s < end_s - 1e-9:
            truth = runner.tick()
            pelvis_x.append(truth.pelvis_position_m[0])
            max_speed = max(max_speed, _reference_speed(runner))
            max_forward = max(max_forward, _forward_mps(pelvis_x, runner))
            if fallen(truth, criteria):
                fell_s = runner.sim.time_s
                break
        return {"reset_s": reset_s, "fell_s": fell_s, "max_speed_mps": max_speed, "max_forward_mps": max_forward,
                "failed_solves": _failures(runner) - failures}

    return in_child(work)


if __name__ == "__main__":
    main()
