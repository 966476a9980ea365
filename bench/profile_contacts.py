"""Which foot the robot loses, and what the plan asked then: a trace every --every s from --from on (headless).

    .venv/bin/python bench/profile_contacts.py [--scenario soak] [--mode reactive] [--duration 372]
                                               [--from 358] [--every 0.1] [--set node.parameter=value ...]

Steps the headless runner tick by tick and prints one row per sample: the true and planned heading, the planned and
the truly loaded feet, each foot's true vertical force, the true ZMP's signed distance to the true support polygon
(> 0 outside), the plan's ZMP (c + c_e - c'' / omega^2 of the reference the controller used, c_e as the planner uses
it) to the planned support polygon and the true ZMP minus the plan's (along / left of the heading), the planned CoM
against the centre of the planned stance feet and the true CoM against the centre of the loaded feet (both along /
left of their heading), the true CoM offset (same axes) and the estimate's error, the controller's model against the
true pelvis, the stance feet its model does not hold (more than 2 cm from their stance points: the error, the model's
knee bend and the bend the point needs from the model's pelvis, 0.00 = out of reach), and the pelvis tilt. Stops
once the pelvis tilts past 30 deg (a fall).
Ground truth is read for judging only. Used for the soak's fall in its second turn (docs/tracking_history.md).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from bench_scenarios import profile_parser, profile_runner

from centauro_payload_walk.analysis.metrics import JudgingCriteria, tilt_rad
from centauro_payload_walk.geometry2d import signed_distance_to_polygon, yaw_rad
from centauro_payload_walk.planner.leg_reach import LegReach
from centauro_payload_walk.robot_model import LEG_KEYS, foot_positions, leg_joints

FALL_TILT_DEG = JudgingCriteria().max_tilt_deg  # the judging's fall bound (pelvis tilt)
# a stance foot the model has this far from its stance point is listed: the IK's lag while walking is up to 1.3 cm
# (test-1 reactive 5.0-5.6 s, 2-5 mm of it up); the soak's lf, pulled out of reach, 2.8 cm at 362.8 s, 6.5 at 363.0
UNHELD_M = 0.02


def _along_heading(yaw: float, vector_xy: np.ndarray) -> np.ndarray:
    """(2,) a world vector as (along, left of) the heading `yaw`."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * vector_xy[0] + s * vector_xy[1], -s * vector_xy[0] + c * vector_xy[1]])


def _feet(flags: dict[str, bool]) -> str:
    return "".join(leg if flags[leg] else "--" for leg in LEG_KEYS)


def _cm(vector: np.ndarray) -> str:
    return ", ".join(f"{100 * v:.1f}" for v in vector)


def main() -> None:
    parser = profile_parser(__doc__, "soak", 372.0, 0.1, "print a row every this many seconds")
    parser.add_argument("--from", dest="from_s", type=float, default=0.0, help="first row at this sim time [s]")
    args = parser.parse_args()
    runner = profile_runner(args)
    robot, reach = runner.robot, LegReach(runner.robot)
    knees = {leg: 7 + robot.joint_index(leg_joints(leg)[2]) for leg in LEG_KEYS}
    model_data = robot.model.createData()
    print(f"{runner.config.scenario.name} {args.mode}, {args.duration:.0f} s, overrides {args.set}")
    print("| t [s] | heading true / planned [deg] | feet planned / loaded | f_z lf rf lh rh [N] | true ZMP to SP [cm] "
          "| plan's ZMP to planned SP [cm] / true ZMP - plan's [cm] | planned CoM - stance centre [cm] "
          "| true CoM - loaded centre [cm] | true offset [cm] / estimate error [cm] | model - true pelvis [cm] "
          "| stance feet the model does not hold: stance point - model foot x, y, z [cm], knee model / needed [rad] "
          "| tilt [deg] |")
    print("|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    omega_squared = runner.planner.config.omega_radps**2
    next_s = args.from_s
    while runner.sim.time_s < args.duration - 1e-9:
        plan = runner.reference
        truth = runner.tick()
        tilt_deg = math.degrees(float(tilt_rad(truth.pelvis_orientation_xyzw)[0]))
        if truth.stamp_s < next_s - 1e-9 and tilt_deg <= FALL_TILT_DEG:
            continue
        next_s += args.every
        yaw = yaw_rad(truth.pelvis_orientation_xyzw)
        zmp = "-" if truth.zmp_m is None or not len(truth.support_polygon_m) else (
            f"{100 * signed_distance_to_polygon(truth.zmp_m, truth.support_polygon_m[:, :2]):.1f}")
        loaded = [truth.foot_position_m[leg][:2] for leg in LEG_KEYS if truth.in_contact[leg]]
        true_com = "-" if not loaded else _cm(_along_heading(yaw, truth.com_m[:2] - np.mean(loaded, axis=0)))
        planned, planned_com, planned_yaw, planned_zmp = "-", "-", "-", "-"
        if plan is not None:
            plan_yaw = yaw_rad(plan.pelvis_orientation_xyzw)
            stance = [plan.foot_position_m[leg][:2] for leg in LEG_KEYS if plan.in_contact[leg]]
            planned, planned_yaw = _feet(plan.in_contact), f"{math.degrees(plan_yaw):.1f}"
            planned_com = _cm(_along_heading(plan_yaw, plan.com_position_m[:2] - np.mean(stance, axis=0)))
            plan_zmp = (plan.com_position_m[:2] + runner.planner.com_offset_in_use_xy_m
                        - plan.com_acceleration_mps2[:2] / omega_squared)
            planned_zmp = f"{100 * signed_distance_to_polygon(plan_zmp, plan.support_polygon_m[:, :2]):.1f}"
            if truth.zmp_m is not None:
                planned_zmp += f" / {_cm(_along_heading(yaw, truth.zmp_m[:2] - plan_zmp))}"
        estimate = runner.estimate
        error = "-" if estimate is None else (
            f"{100 * np.linalg.norm(estimate.com_offset_m[:2] - truth.com_offset_m[:2]):.1f}")
        model = runner.controller.model_configuration
        gap = np.linalg.norm(model[:2] - truth.pelvis_position_m[:2])
        forces = " ".join(f"{truth.contact_force_n[leg][2]:.0f}" for leg in LEG_KEYS)
        pelvis, model_feet = pin.XYZQUATToSE3(model[:7]), foot_positions(robot, model_data, model)
        unheld = "; ".join(
            f"{leg} {_cm(off)}, {abs(model[knees[leg]]):.2f} / {reach.knee_bend_rad(leg, pelvis, point):.2f}"
            for leg, off in runner.controller.stance_foot_errors_m.items() if np.linalg.norm(off) > UNHELD_M
            for point in [model_feet[leg] + off]) or "-"
        print(f"| {truth.stamp_s:.3f} | {math.degrees(yaw):.1f} / {planned_yaw} | {planned} / "
              f"{_feet(truth.in_contact)} | {forces} | {zmp} | {planned_zmp} | {planned_com} | {true_com} | "
              f"{_cm(_along_heading(yaw, truth.com_offset_m[:2]))} / {error} | {100 * gap:.1f} | {unheld} | "
              f"{tilt_deg:.1f} |", flush=True)
        if tilt_deg > FALL_TILT_DEG:
            break


if __name__ == "__main__":
    main()
