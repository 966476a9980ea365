"""Cycle time of the whole-body controller (kinematics + both QPs + integration) and the QP sizes.

Three open-loop scenarios on the nominal model: standing CoM sway, a swinging foot while the arms change pose,
and targets far beyond the joint limits (many active bounds); and the closed loop as the node runs it: the inputs
of `--closed-loop-seconds` of headless test-1 reactive (joint states, IMU, planner reference, arm goals) recorded,
then replayed into a fresh controller, which then also runs its base state every tick. Prints p50 / p99 / max in
microseconds; the budget is the control period, 5 ms. `--against main:/work/main/.venv/bin`: before / after in one
run (bench/ab_runs.py). `--inputs FILE`: the closed loop's recorded inputs are kept in FILE (recorded by the first
run that finds none), so every run of an A/B pair replays the same inputs and none spends its time recording them;
`--replays N` replays them N times into fresh controllers (the row pools every replay); `--closed-loop-only` skips
the open-loop rows. The closed loop's second row is the thread CPU of the base-state steps (estimator/base_state.py)
within the steps of one more replay (timed apart: the timer's own calls are ~6 % of a step), so its p50 / p99
columns are CPU times too.

    .venv/bin/python bench/bench_controller.py [--steps 4000] [--closed-loop-seconds 5] [--against NAME:BIN]
        [--inputs /tmp/inputs.pickle] [--replays N] [--closed-loop-only]
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
from ab_runs import add_arguments, alternate, print_json

from centauro_payload_walk.controller.config import ControllerConfig, default_config
from centauro_payload_walk.controller.kinematics import Kinematics
from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.controller.whole_body_controller import ARM_TARGET_JOINTS, WholeBodyController
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))
from controller_scenarios import ARM_POSE_2, standing_reference


def sway(t: float) -> ControllerReference:
    return standing_reference(t, com_sway_m=0.03, sway_hz=0.2)


def swing(t: float) -> ControllerReference:
    reference = standing_reference(t)
    phase = (t % 1.5) / 1.0  # 1 s swing + 0.5 s four-feet contact, as the crawl gait
    lift = np.array([0.1 * min(phase, 1.0), 0.0, 0.08 * math.sin(math.pi * min(phase, 1.0))])
    swinging = phase < 1.0
    feet = dict(reference.foot_position_m) | {"lf": reference.foot_position_m["lf"] + lift}
    return replace(reference, foot_position_m=feet, in_contact=dict(reference.in_contact) | {"lf": not swinging})


def beyond_limits(t: float) -> ControllerReference:
    reference = standing_reference(t)
    return replace(
        reference,
        com_position_m=reference.com_position_m + np.array([1.0, -0.8, -0.5]),
        pelvis_orientation_xyzw=np.array([0.0, math.sin(0.6), 0.0, math.cos(0.6)]),
        foot_position_m={leg: p + np.array([0.0, 0.0, 2.0]) for leg, p in reference.foot_position_m.items()},
        in_contact={"lf": False, "rf": True, "lh": True, "rh": False},
    )


def run(name: str, steps: int, reference_at: Callable[[float], ControllerReference], arms: bool) -> list[tuple]:
    robot = load_robot_model()
    controller = WholeBodyController(default_config(), robot)
    dt = controller.config.control_period_s
    references = [reference_at(k * dt) for k in range(steps)]  # built outside the timed loop
    cycle, cpu, level1, level2, iterations, active = (np.empty(steps) for _ in range(6))
    poses = [
        [ARM_POSE_2[n] for n in ARM_TARGET_JOINTS],
        [robot.q_standing[7 + robot.joint_index(n)] for n in ARM_TARGET_JOINTS],
    ]
    for k in range(steps):
        if arms and k % 800 == 0:  # alternate between pose-2 and the standing arms every 4 s
            controller.set_arm_target(ARM_TARGET_JOINTS, poses[(k // 800) % 2])
        started, cpu_started = time.perf_counter(), time.thread_time()
        controller.step(k * dt, references[k])
        cycle[k], cpu[k] = time.perf_counter() - started, time.thread_time() - cpu_started
        solution = controller.last_solution
        assert solution is not None
        level1[k], level2[k] = solution.level1.solve_time_s, solution.level2.solve_time_s
        iterations[k] = solution.level2.iterations
        active[k] = controller.stats.active_position_limits + controller.stats.active_velocity_limits
    return [
        (f"{name}: whole step", 1e6 * cycle, iterations, active, 1e6 * cpu),
        (f"{name}: level-1 QP (build excluded)", 1e6 * level1, None, None, None),
        (f"{name}: level-2 QP (build excluded)", 1e6 * level2, None, None, None),
    ]


def record_closed_loop(seconds: float) -> tuple[ControllerConfig, object, list[tuple]]:
    """The controller's config, its base state's thresholds and the inputs of every step of a headless test-1 run:
    (time, reference, joints, imu, arm goal set before the step or None)."""
    runner = HeadlessRunner(RunConfig(scenario=load_scenario("test-1"), reactive=True, duration_s=seconds))
    recorded: list[tuple] = []
    goal: list[tuple] = []
    step, set_goal = runner.controller.step, runner.controller.set_arm_target

    def recording_step(t, reference, joints, imu):  # type: ignore[no-untyped-def]
        recorded.append((t, reference, joints, imu, goal.pop() if goal else None))
        return step(t, reference, joints, imu)

    def recording_goal(names, positions):  # type: ignore[no-untyped-def]
        goal.append((tuple(names), np.array(positions, dtype=float)))
        set_goal(names, positions)

    runner.controller.step, runner.controller.set_arm_target = recording_step, recording_goal  # type: ignore[method-assign]
    runner.run()
    config = ControllerConfig.from_parameters(runner.config.parameters("whole_body_controller"))
    return config, runner.controller._base_state.thresholds, recorded


def _cpu_timed(call: Callable, cpu_s: list[float]) -> Callable:
    """`call`, appending each call's thread CPU time [s] to `cpu_s`."""
    def timed(*args):  # type: ignore[no-untyped-def]
        started = time.thread_time()
        try:
            return call(*args)
        finally:
            cpu_s.append(time.thread_time() - started)
    return timed


def closed_loop(seconds: float, inputs: Path | None, replays: int) -> list[tuple]:
    """The step of the node: the inputs of a headless test-1 run, replayed into a fresh controller."""
    if inputs is not None and inputs.exists():
        config, thresholds, recorded = pickle.loads(inputs.read_bytes())
    else:
        config, thresholds, recorded = record_closed_loop(seconds)
        if inputs is not None:
            inputs.write_bytes(pickle.dumps((config, thresholds, recorded)))
    robot = load_robot_model()
    durations, cpu = np.empty((replays, len(recorded))), np.empty((replays, len(recorded)))
    base_state_cpu: list[float] = []  # thread CPU of each base-state step inside the controller's steps
    for replay in range(replays + 1):  # the last one only times the base state: its timer is no part of the row above
        controller = WholeBodyController(config, robot, thresholds)  # type: ignore[arg-type]
        if replay == replays:
            base_state = controller._base_state
            base_state.step = _cpu_timed(base_state.step, base_state_cpu)  # type: ignore[method-assign]
        for k, (t, reference, joints, imu, arm_goal) in enumerate(recorded):
            if arm_goal is not None:
                controller.set_arm_target(*arm_goal)
            started, cpu_started = time.perf_counter(), time.thread_time()
            controller.step(t, reference, joints, imu)
            if replay < replays:
                durations[replay, k], cpu[replay, k] = time.perf_counter() - started, time.thread_time() - cpu_started
    label = f"test-1 closed loop {len(recorded) * config.control_period_s:g} s"
    base_cpu = 1e6 * np.array(base_state_cpu)
    return [(f"{label}: whole step", 1e6 * durations.ravel(), None, None, 1e6 * cpu.ravel()),
            (f"{label}: its base state (thread CPU, one more replay)", base_cpu, None, None, base_cpu)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="control ticks per scenario")
    parser.add_argument("--closed-loop-seconds", type=float, default=5.0, help="sim time of the closed-loop row")
    parser.add_argument("--inputs", type=Path, help="keep the closed loop's recorded inputs in this file (pickle)")
    parser.add_argument("--replays", type=int, default=1, help="closed-loop replays into fresh controllers")
    parser.add_argument("--closed-loop-only", action="store_true", help="only the closed-loop row")
    add_arguments(parser)
    args = parser.parse_args()
    if args.against:
        argv = ["--steps", str(args.steps), "--closed-loop-seconds", str(args.closed_loop_seconds),
                "--replays", str(args.replays)]
        argv += ["--inputs", str(args.inputs)] if args.inputs else []
        argv += ["--closed-loop-only"] if args.closed_loop_only else []
        alternate(__file__, argv, args.against, args.rounds)
        return

    robot = load_robot_model()
    controller = WholeBodyController(default_config(), robot)
    rows = []
    if not args.closed_loop_only:
        kin = Kinematics(robot)
        durations = np.empty(args.steps)
        for k in range(args.steps):
            started = time.perf_counter()
            kin.update(robot.q_standing)
            kin.com_jacobian  # noqa: B018 (the pass runs at the first query)
            durations[k] = time.perf_counter() - started
        rows.append(("kinematics: FK + joint Jacobians + CoM Jacobian", 1e6 * durations, None, None, None))
        rows += run("standing CoM sway", args.steps, sway, arms=False)
        rows += run("swinging foot + arm poses", args.steps, swing, arms=True)
        rows += run("targets beyond the limits", args.steps, beyond_limits, arms=False)
    rows += closed_loop(args.closed_loop_seconds, args.inputs, args.replays)
    if args.json:
        print_json([(label, *np.percentile(d, [50, 99]).tolist(), None if c is None else float(c.mean()))
                    for label, d, _, _, c in rows])
        return

    sizes = controller.qp_sizes
    print("QP sizes (both levels: dense proxsuite, box bounds on every variable):")
    print(f"  variables {sizes['variables']} (6 free-flyer + {sizes['variables'] - 6} joints; wheels excluded)")
    print(f"  level 1: {sizes['level1_task_rows']} task rows, 0 equalities, {sizes['bounds_per_level']} bounds")
    print(
        f"  level 2: {sizes['level2_task_rows']} task rows, {sizes['level2_equalities']} equalities "
        f"(J_1 dq_2 = J_1 dq_1*), {sizes['bounds_per_level']} bounds"
    )
    print()
    print(
        f"Whole-body controller cycle, {args.steps} ticks per scenario, budget "
        f"{1e3 * controller.config.control_period_s:.0f} ms"
    )
    header = f"{'what':52s} {'p50 [us]':>9s} {'p99 [us]':>9s} {'max [us]':>9s} {'L2 iter p50/max':>16s} {'active':>7s}"
    print(header)
    for label, durations_us, iterations, active, _ in rows:
        p50, p99 = np.percentile(durations_us, [50, 99])
        extra = ""
        if iterations is not None:
            extra = f"{np.median(iterations):7.0f}/{iterations.max():<8.0f} {active.mean():7.1f}"
        print(f"{label:52s} {p50:9.1f} {p99:9.1f} {durations_us.max():9.1f} {extra}")


if __name__ == "__main__":
    main()
