"""Where the real robot parts from the controller's model and from the plan: a per-tick decomposition (headless).

    .venv/bin/python bench/profile_tracking.py [--scenario test-1] [--mode reactive] [--duration 30]
                                               [--set com_planner.t_swing_s=0.6 ...]

Steps the headless runner tick by tick and reads, besides what the controller and planner compute, the simulator's
ground truth (evaluation only: nothing of it goes back into the loop). Prints
- the model-vs-real pelvis gap (controller model minus true pelvis, and estimate minus true pelvis) over time;
- the gap's growth split into its causes, integrated over the ticks on which a foot stayed in stance both before and
  after: the model's stance feet moving, the real stance feet slipping, and the rest (joint tracking, orientation,
  which stance feet count);
- per touchdown (planned instant): the real foot vs the planned foothold, leg reach and the knee angle;
- the commanded vs achieved distance and heading, and the time on fewer loaded feet than planned.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pinocchio as pin
import yaml

from centauro_payload_walk.geometry2d import yaw_rad
from centauro_payload_walk.robot_model import LEG_INDEX, LEG_KEYS, foot_positions
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig
from sim_bridge.simulation import GroundTruth


def _overrides(items: list[str]) -> dict[str, dict[str, object]]:
    result: dict[str, dict[str, object]] = {}
    for item in items:
        key, value = item.split("=", 1)
        node, name = key.split(".", 1)
        result.setdefault(node, {})[name] = yaml.safe_load(value)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="test-1")
    parser.add_argument("--mode", default="reactive", choices=("reactive", "nominal"))
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--set", nargs="*", default=[], help="node.parameter=value overrides")
    parser.add_argument("--every", type=float, default=5.0, help="print the gap every this many seconds")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario)
    runner = HeadlessRunner(RunConfig(scenario=scenario, reactive=args.mode == "reactive",
                                      duration_s=args.duration, overrides=_overrides(args.set)))
    robot = runner.robot
    data = robot.model.createData()
    knee = {leg: robot.joint_index(f"knee_pitch_{LEG_INDEX[leg]}") for leg in LEG_KEYS}
    hip = {leg: robot.model.getFrameId(f"hip2_{LEG_INDEX[leg]}") for leg in LEG_KEYS}
    ankle = {leg: robot.model.getFrameId(f"ankle1_{LEG_INDEX[leg]}") for leg in LEG_KEYS}

    previous: dict[str, object] | None = None
    causes = {"model stance feet moving": np.zeros(2), "real stance feet slipping": np.zeros(2),
              "joint tracking / orientation / re-anchoring": np.zeros(2)}
    touchdowns: list[tuple[float, str, np.ndarray, float, float]] = []
    gap_max = np.zeros(3)
    estimate_gap_max = 0.0
    next_print = 0.0
    fewer_feet_ticks = 0
    ticks = 0
    print(f"{scenario.name} {args.mode}, {args.duration:.0f} s, overrides {args.set}")
    print("| t [s] | model - real pelvis x, y [cm] | yaw [deg] | estimate - real pelvis x, y [cm] | planned - real "
          "pelvis x, y [cm] |")
    print("|---:|---:|---:|---:|---:|")
    while runner.sim.time_s < args.duration - 1e-9:
        plan = runner.reference  # the reference the controller uses this tick
        truth = runner.tick()
        q_model = runner.controller.model_configuration
        model_feet = foot_positions(robot, data, q_model)
        true_feet = truth.foot_position_m
        gap = q_model[:2] - truth.pelvis_position_m[:2]
        gap_yaw = math.remainder(yaw_rad(q_model[3:7]) - yaw_rad(truth.pelvis_orientation_xyzw), math.tau)
        if np.linalg.norm(gap) > np.linalg.norm(gap_max[:2]):
            gap_max = np.array([*gap, gap_yaw])
        estimate = runner.estimate
        estimate_gap = (estimate.pelvis_position_m[:2] - truth.pelvis_position_m[:2]) if estimate else np.zeros(2)
        estimate_gap_max = max(estimate_gap_max, float(np.linalg.norm(estimate_gap)))
        planned_gap = plan.pelvis_position_m[:2] - truth.pelvis_position_m[:2] if plan is not None else np.zeros(2)
        stance_planned = {leg: plan is None or plan.in_contact[leg] for leg in LEG_KEYS}
        loaded = sum(truth.in_contact.values())
        ticks += 1
        if loaded < sum(stance_planned.values()) and loaded < 3:
            fewer_feet_ticks += 1
        if previous is not None:
            kept = [leg for leg in LEG_KEYS if stance_planned[leg] and previous["stance"][leg]]  # type: ignore[index]
            if kept:
                model_move = np.mean([model_feet[leg][:2] - previous["model_feet"][leg][:2] for leg in kept], axis=0)  # type: ignore[index]
                slip = np.mean([true_feet[leg][:2] - previous["true_feet"][leg][:2] for leg in kept], axis=0)  # type: ignore[index]
                # gap = model pelvis - real pelvis; with a foot fixed in both, the pelvis moves opposite to the foot
                # relative to it: a model foot moving forward (+) carries the model pelvis with it
                growth = gap - previous["gap"]  # type: ignore[operator]
                causes["model stance feet moving"] += model_move
                causes["real stance feet slipping"] -= slip
                causes["joint tracking / orientation / re-anchoring"] += growth - model_move + slip
            for leg in LEG_KEYS:
                if stance_planned[leg] and not previous["stance"][leg]:  # type: ignore[index]
                    pin.framesForwardKinematics(robot.model, data, _true_configuration(runner, truth))
                    reach = float(np.linalg.norm(data.oMf[ankle[leg]].translation - data.oMf[hip[leg]].translation))
                    planned = plan.foot_position_m[leg] if plan is not None else true_feet[leg]
                    knee_rad = float(runner.sim.joint_state().position_rad[knee[leg]])
                    touchdowns.append((truth.stamp_s, leg, true_feet[leg] - planned, reach, knee_rad))
        previous = {"stance": stance_planned, "model_feet": model_feet, "true_feet": dict(true_feet), "gap": gap}
        if truth.stamp_s >= next_print - 1e-9:
            next_print += args.every
            print(f"| {truth.stamp_s:.1f} | {100 * gap[0]:.1f}, {100 * gap[1]:.1f} | {math.degrees(gap_yaw):.1f} | "
                  f"{100 * estimate_gap[0]:.1f}, {100 * estimate_gap[1]:.1f} | "
                  f"{100 * planned_gap[0]:.1f}, {100 * planned_gap[1]:.1f} |", flush=True)
    print(f"\nmax |model - real pelvis| {100 * np.linalg.norm(gap_max[:2]):.1f} cm (x {100 * gap_max[0]:.1f}, "
          f"y {100 * gap_max[1]:.1f}, yaw {math.degrees(gap_max[2]):.1f} deg); max |estimate - real| "
          f"{100 * estimate_gap_max:.1f} cm")
    print("gap growth on kept-stance ticks, x, y [cm]:")
    for name, value in causes.items():
        print(f"  {name}: {100 * value[0]:.1f}, {100 * value[1]:.1f}")
    print(f"fewer than three loaded feet while more were planned: {100 * fewer_feet_ticks / max(ticks, 1):.2f} % "
          "of ticks")
    print("\n| touchdown [s] | leg | real foot - planned x, y, z [cm] | hip-ankle distance [m] | knee [rad] |")
    print("|---:|---|---:|---:|---:|")
    for stamp, leg, error, reach, knee_rad in touchdowns:
        print(f"| {stamp:.2f} | {leg} | {100 * error[0]:.1f}, {100 * error[1]:.1f}, {100 * error[2]:.1f} | "
              f"{reach:.3f} | {knee_rad:.2f} |")


def _true_configuration(runner: HeadlessRunner, truth: GroundTruth) -> np.ndarray:
    """(nq,) the simulated robot: true pelvis pose, measured (= true) joints."""
    world_T_pelvis = pin.XYZQUATToSE3(np.concatenate([truth.pelvis_position_m, truth.pelvis_orientation_xyzw]))
    return runner.robot.q_from_joints(world_T_pelvis, runner.sim.joint_state().position_rad)


if __name__ == "__main__":
    main()
