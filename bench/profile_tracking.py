"""Where the real robot parts from the controller's model and from the plan: a per-tick decomposition (headless).

    .venv/bin/python bench/profile_tracking.py [--scenario test-1] [--mode reactive] [--duration 30]
                                               [--set com_planner.t_swing_s=0.6 ...]

Steps the headless runner tick by tick and reads, besides what the controller and planner compute, the simulator's
ground truth (evaluation only: nothing of it goes back into the loop). Prints
- the model-vs-real pelvis gap (controller model minus true pelvis, and estimate minus true pelvis) over time;
- the gap's growth split into its causes, integrated over the ticks on which a foot stayed in stance both before and
  after: the model's stance feet moving, the real stance feet slipping, and the rest (joint tracking, orientation,
  which stance feet count);
- per touchdown (planned instant): the real foot vs the planned foothold, leg reach and the knee angle, the knee bend
  the nominal leg needs for the planned foothold from the planned and from the true pelvis (planner.leg_reach; 0 =
  out of reach) and how late the real foot touched down (first true contact after it left the ground);
- the planned pelvis relative to the planned feet centre (along the heading), mean and at front touchdowns;
- the commanded vs achieved distance and heading, and the time on fewer loaded feet than planned.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from bench_scenarios import COLUMNS, profile_parser, profile_runner, table_row

from centauro_payload_walk.geometry2d import yaw_rad
from centauro_payload_walk.planner.leg_reach import LegReach
from centauro_payload_walk.robot_model import LEG_INDEX, LEG_KEYS, foot_positions
from sim_bridge.headless_runner import HeadlessRunner
from sim_bridge.simulation import GroundTruth

KNEE_AFTER_S = 0.2  # the knee this long after a planned touchdown, when the landed leg carries its share


def _rad(value: object) -> str:
    return "-" if value is None else f"{value:.2f}"


def main() -> None:
    args = profile_parser(__doc__, "test-1", 30.0, 5.0, "print the gap every this many seconds").parse_args()
    runner = profile_runner(args)
    scenario = runner.config.scenario
    robot = runner.robot
    data = robot.model.createData()
    knee = {leg: robot.joint_index(f"knee_pitch_{LEG_INDEX[leg]}") for leg in LEG_KEYS}
    hip = {leg: robot.model.getFrameId(f"hip2_{LEG_INDEX[leg]}") for leg in LEG_KEYS}
    ankle = {leg: robot.model.getFrameId(f"ankle1_{LEG_INDEX[leg]}") for leg in LEG_KEYS}

    previous: dict[str, object] | None = None
    causes = {"model stance feet moving": np.zeros(2), "real stance feet slipping": np.zeros(2),
              "joint tracking / orientation / re-anchoring": np.zeros(2)}
    reach = LegReach(robot)
    touchdowns: list[dict[str, object]] = []
    swing_state: dict[str, dict[str, object]] = {}  # leg -> airborne seen, first true contact, touchdown row
    pelvis_ahead: list[float] = []  # planned pelvis minus planned feet centre along the heading [m], per tick
    gap_max = np.zeros(3)
    gap_max_s = 0.0
    gap_max_tilt = np.zeros(2)
    gap_max_z = 0.0
    estimate_gap_max = 0.0
    # the controller's base state (leg odometry) minus the true pelvis, its growth per tick split over the feet the
    # base state has in stance: a stance foot that really moves by u moves the odometry's pelvis by -u / (their count)
    drift: dict[str, np.ndarray] = {}
    previous_drift: np.ndarray | None = None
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
        knees_now = runner.sim.joint_state().position_rad
        for row in touchdowns:  # the knee a while after the planned touchdown: what the landed leg stands on
            if row["knee_after"] is None and truth.stamp_s >= row["t_s"] + KNEE_AFTER_S - 1e-9:  # type: ignore[operator]
                row["knee_after"] = abs(float(knees_now[knee[row["leg"]]]))  # type: ignore[index]
        model_feet = foot_positions(robot, data, q_model)
        true_feet = truth.foot_position_m
        gap = q_model[:2] - truth.pelvis_position_m[:2]
        gap_yaw = math.remainder(yaw_rad(q_model[3:7]) - yaw_rad(truth.pelvis_orientation_xyzw), math.tau)
        if np.linalg.norm(gap) > np.linalg.norm(gap_max[:2]):
            gap_max = np.array([*gap, gap_yaw])
            gap_max_s = truth.stamp_s
            model_rpy = pin.rpy.matrixToRpy(pin.XYZQUATToSE3(q_model[:7]).rotation)
            true_rpy = pin.rpy.matrixToRpy(pin.XYZQUATToSE3(np.concatenate([truth.pelvis_position_m,
                                                                           truth.pelvis_orientation_xyzw])).rotation)
            gap_max_tilt = np.degrees(model_rpy[:2] - true_rpy[:2])
            gap_max_z = float(q_model[2] - truth.pelvis_position_m[2])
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
                if not stance_planned[leg] and previous["stance"][leg]:  # type: ignore[index]
                    swing_state[leg] = {"airborne": False, "contact_s": None, "row": None}
                state = swing_state.get(leg)
                if state is not None:  # contact_s: when the current true contact began (a lift-off drags)
                    if not truth.in_contact[leg]:
                        state["airborne"], state["contact_s"] = True, None
                    elif state["airborne"] and state["contact_s"] is None:
                        state["contact_s"] = truth.stamp_s
                        state["contact_knee"] = abs(float(knees_now[knee[leg]]))
                        row = state["row"]
                        if row is not None:
                            row["late_s"] = truth.stamp_s - row["t_s"]  # type: ignore[index, operator]
                            row["knee_landed"] = state["contact_knee"]  # type: ignore[index]
                            del swing_state[leg]
                if stance_planned[leg] and not previous["stance"][leg] and plan is not None:  # type: ignore[index]
                    pin.framesForwardKinematics(robot.model, data, _true_configuration(runner, truth))
                    hip_ankle = float(np.linalg.norm(data.oMf[ankle[leg]].translation
                                                     - data.oMf[hip[leg]].translation))
                    planned = plan.foot_position_m[leg]
                    x, y, z, w = plan.pelvis_orientation_xyzw
                    planned_pelvis = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), plan.pelvis_position_m)
                    true_pelvis = pin.XYZQUATToSE3(np.concatenate([truth.pelvis_position_m,
                                                                   truth.pelvis_orientation_xyzw]))
                    row = {"t_s": truth.stamp_s, "leg": leg, "error": true_feet[leg] - planned, "reach": hip_ankle,
                           "knee": float(runner.sim.joint_state().position_rad[knee[leg]]),
                           "bend_planned": reach.knee_bend_rad(leg, planned_pelvis, planned),
                           "bend_true": reach.knee_bend_rad(leg, true_pelvis, planned),
                           "pelvis_ahead": _pelvis_ahead_m(plan), "late_s": None, "knee_landed": None,
                           "knee_after": None}
                    touchdowns.append(row)
                    state = swing_state.get(leg)
                    if state is not None and state["contact_s"] is not None:  # landed before the planned instant
                        row["late_s"] = state["contact_s"] - truth.stamp_s  # type: ignore[operator]
                        row["knee_landed"] = state["contact_knee"]
                        del swing_state[leg]
                    elif state is not None:
                        state["row"] = row
        if plan is not None:
            pelvis_ahead.append(_pelvis_ahead_m(plan))
        measured = runner.controller.measured_base_state
        if measured is not None:
            odometry_gap = measured.pelvis_position_m[:2] - truth.pelvis_position_m[:2]
            if previous_drift is not None and previous is not None and measured.in_stance.any():
                growth = odometry_gap - previous_drift
                legs = [leg for i, leg in enumerate(LEG_KEYS) if measured.in_stance[i]]
                explained = np.zeros(2)
                for leg in legs:
                    share = -(true_feet[leg][:2] - previous["true_feet"][leg][:2]) / len(legs)  # type: ignore[index]
                    phase = "stance" if stance_planned[leg] else "swing"
                    key = f"{leg} ({phase} in the plan, {'loaded' if truth.in_contact[leg] else 'unloaded'})"
                    drift[key] = drift.get(key, np.zeros(2)) + share
                    explained += share
                drift["rest (orientation, joints)"] = drift.get("rest (orientation, joints)", np.zeros(2)) + (
                    growth - explained)
            previous_drift = odometry_gap
        previous = {"stance": stance_planned, "model_feet": model_feet, "true_feet": dict(true_feet), "gap": gap}
        if truth.stamp_s >= next_print - 1e-9:
            next_print += args.every
            print(f"| {truth.stamp_s:.1f} | {100 * gap[0]:.1f}, {100 * gap[1]:.1f} | {math.degrees(gap_yaw):.1f} | "
                  f"{100 * estimate_gap[0]:.1f}, {100 * estimate_gap[1]:.1f} | "
                  f"{100 * planned_gap[0]:.1f}, {100 * planned_gap[1]:.1f} |", flush=True)
    print(f"\nmax |model - real pelvis| {100 * np.linalg.norm(gap_max[:2]):.1f} cm (x {100 * gap_max[0]:.1f}, "
          f"y {100 * gap_max[1]:.1f}, yaw {math.degrees(gap_max[2]):.1f} deg); max |estimate - real| "
          f"{100 * estimate_gap_max:.1f} cm; the max at {gap_max_s:.2f} s, there model - real roll, pitch "
          f"{gap_max_tilt[0]:.1f}, {gap_max_tilt[1]:.1f} deg, z {100 * gap_max_z:.1f} cm")
    print(f"planned pelvis ahead of the planned feet centre, along the heading: mean {100 * np.mean(pelvis_ahead):.1f} "
          "cm")
    print("gap growth on kept-stance ticks, x, y [cm]:")
    for name, value in causes.items():
        print(f"  {name}: {100 * value[0]:.1f}, {100 * value[1]:.1f}")
    print("leg odometry (controller's base state) minus real pelvis, growth split over its stance feet's real motion, "
          "x, y [cm]:")
    for name in sorted(drift):
        print(f"  {name}: {100 * drift[name][0]:.1f}, {100 * drift[name][1]:.1f}")
    print(f"fewer than three loaded feet while more were planned: {100 * fewer_feet_ticks / max(ticks, 1):.2f} % "
          "of ticks")
    print("\n| touchdown [s] | leg | real foot - planned x, y, z [cm] | hip-ankle distance [m] | knee [rad] | "
          "knee bend needed from the planned / true pelvis [rad] | planned pelvis - feet centre [cm] | late [s] | "
          f"knee at first contact / {KNEE_AFTER_S} s after [rad] |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for row in touchdowns:
        error = row["error"]
        late = row["late_s"]
        print(f"| {row['t_s']:.2f} | {row['leg']} | {100 * error[0]:.1f}, {100 * error[1]:.1f}, "  # type: ignore[index]
              f"{100 * error[2]:.1f} | {row['reach']:.3f} | {row['knee']:.2f} | {row['bend_planned']:.2f} / "  # type: ignore[index]
              f"{row['bend_true']:.2f} | {100 * row['pelvis_ahead']:.1f} | "  # type: ignore[operator]
              f"{'-' if late is None else f'{late:.3f}'} | {_rad(row['knee_landed'])} / {_rad(row['knee_after'])} |")
    print("\n| " + " | ".join(COLUMNS) + " |")
    print("| " + "---|" * len(COLUMNS))
    print(table_row(runner, runner.result(0.0)))
    for group, legs in (("front", ("lf", "rf")), ("hind", ("lh", "rh"))):
        rows = [row for row in touchdowns if row["leg"] in legs]
        if not rows:
            continue
        lates = [float(row["late_s"]) for row in rows if row["late_s"] is not None]  # type: ignore[arg-type]
        print(f"{group}: {len(rows)} touchdowns, knee bend needed from the planned pelvis min / median "
              f"{min(float(r['bend_planned']) for r in rows):.2f} / "  # type: ignore[arg-type]
              f"{np.median([float(r['bend_planned']) for r in rows]):.2f} rad (0 = out of reach: "  # type: ignore[arg-type]
              f"{sum(float(r['bend_planned']) == 0.0 for r in rows)}), measured knee min "  # type: ignore[arg-type]
              f"{min(abs(float(r['knee'])) for r in rows):.2f} rad, late median / max "  # type: ignore[arg-type]
              f"{np.median(lates) if lates else float('nan'):.3f} / {max(lates) if lates else float('nan'):.3f} s, "
              f"real - planned z median {100 * np.median([r['error'][2] for r in rows]):.1f} cm")  # type: ignore[index]
        for key, what in (("knee_landed", "at first contact"), ("knee_after", f"{KNEE_AFTER_S} s after")):
            bends = [float(r[key]) for r in rows if r[key] is not None]  # type: ignore[arg-type]
            if bends:
                print(f"  knee {what}: min / p10 / median {min(bends):.2f} / {np.percentile(bends, 10):.2f} / "
                      f"{np.median(bends):.2f} rad, below 0.4 rad {sum(b < 0.4 for b in bends)} of {len(bends)}")


def _pelvis_ahead_m(plan: object) -> float:
    """Planned pelvis minus the centre of the four planned feet, along the planned heading [m]."""
    x, y, z, w = plan.pelvis_orientation_xyzw  # type: ignore[attr-defined]
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    centre = np.mean([plan.foot_position_m[leg][:2] for leg in LEG_KEYS], axis=0)  # type: ignore[attr-defined]
    return float(np.array([math.cos(yaw), math.sin(yaw)]) @ (plan.pelvis_position_m[:2] - centre))  # type: ignore[attr-defined]


def _true_configuration(runner: HeadlessRunner, truth: GroundTruth) -> np.ndarray:
    """(nq,) the simulated robot: true pelvis pose, measured (= true) joints."""
    world_T_pelvis = pin.XYZQUATToSE3(np.concatenate([truth.pelvis_position_m, truth.pelvis_orientation_xyzw]))
    return runner.robot.q_from_joints(world_T_pelvis, runner.sim.joint_state().position_rad)


if __name__ == "__main__":
    main()
