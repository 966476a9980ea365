"""What the stance legs squeeze against, per foot (headless): the model's held stance points vs the measured feet.

    .venv/bin/python bench/profile_squeeze.py [--scenario test-4] [--mode nominal] [--duration 40]
                                              [--set whole_body_controller.alignment_gain=5 ...]

The controller holds each stance foot at a point of its model and aligns the model with the measured stance feet by
a rigid planar motion (x, y, yaw). The joints are stiff position servos, so what the model's stance geometry differs
from the real one non-rigidly (in the plane) the legs push against each other. Per tick, over the feet the base state
has in stance and the controller holds as stance points (three or more), this fits the rigid planar motion of the
model's feet onto the measured ones (FK of the measured joints + IMU, the base state's foot positions) and keeps the
residual: for the held stance points and for the model's own feet (its FK; the IK's foot error apart). Against the
simulator's true contact forces it prints per foot the mean residual, the mean true force and the least-squares
stiffness and correlation of force on residual (x, y), and each foot's slip: the motion of the sphere's material
contact point while it is truly loaded (the centre's motion plus the sphere's rotation applied to its radius: rolling
is not slip), in total, at the friction cone's edge (|f_t| / f_z >= 0.8), with fewer than four / four feet loaded,
split into the centre's motion and the rotation's part, with the time loaded in each phase, and its rate against
the true f_x. The ground truth is for judging only: nothing of it goes back into the loop.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from bench_scenarios import COLUMNS, profile_parser, profile_runner, table_row

from centauro_payload_walk.geometry2d import planar_registration
from centauro_payload_walk.robot_model import CONTACT_FRAMES, LEG_KEYS

SETTLE_S = 10.0  # statistics from here on (the first steps start from standing)
CONE_EDGE = 0.8  # |f_t| / f_z at which a foot counts as at the friction cone's edge (friction coefficient 1.0)


def nonrigid_residual(source_xy: np.ndarray, target_xy: np.ndarray) -> np.ndarray:
    """(n, 2): target minus the best rigid planar image of source (least squares), in the target's frame."""
    yaw, source_centre, target_centre = planar_registration(source_xy, target_xy)
    c, s = np.cos(yaw), np.sin(yaw)
    image = (source_xy - source_centre) @ np.array([[c, s], [-s, c]]) + target_centre
    return np.asarray(target_xy - image)


def main() -> None:
    parser = profile_parser(__doc__, "test-4", 40.0, 10.0, "print a progress line every this many seconds")
    args = parser.parse_args()
    runner = profile_runner(args)
    sim, model = runner.sim, runner.sim.model
    geoms = [sim.mj.foot_geom_id[leg] for leg in CONTACT_FRAMES]
    radii = np.array([model.geom_size[g][0] for g in geoms])
    frames = [runner.robot.frame_id(CONTACT_FRAMES[leg]) for leg in LEG_KEYS]
    data = runner.robot.model.createData()
    held_res: list[np.ndarray] = []
    model_res: list[np.ndarray] = []
    forces: list[np.ndarray] = []
    cone: list[np.ndarray] = []
    slip = np.zeros((4, 2))
    slip_edge = np.zeros((4, 2))
    slip_ticks = np.zeros(4, dtype=int)
    centre_motion = np.zeros((4, 2))  # the sphere centre's part of the slip (the rest: its rotation)
    slip_by_feet = np.zeros((2, 4, 2))  # [three or fewer / four feet loaded, foot]
    time_by_feet = np.zeros((2, 4))  # [s] the foot loaded, by the same split
    rates: list[tuple[int, float, float, float]] = []  # foot, slip rate x [m/s], true f_x, f_z [N]
    dt_s = runner.controller.config.control_period_s
    previous = None
    next_print = 0.0
    print(f"{args.scenario} {args.mode}, {args.duration:.0f} s, overrides {args.set}", flush=True)
    while sim.time_s < args.duration - 1e-9:
        truth = runner.tick()
        centres = np.array([sim.data.geom_xpos[g] for g in geoms])
        rotations = np.array([sim.data.geom_xmat[g].reshape(3, 3) for g in geoms])
        f = np.array([truth.contact_force_n[leg] for leg in LEG_KEYS])
        loaded = np.array([truth.in_contact[leg] for leg in LEG_KEYS])
        t = truth.stamp_s
        if previous is not None and t >= SETTLE_S:
            for i in range(4):
                if loaded[i] and previous[2][i]:
                    down = np.array([0.0, 0.0, -radii[i]])
                    step = centres[i] - previous[0][i] + (rotations[i] @ previous[1][i].T - np.eye(3)) @ down
                    slip[i] += step[:2]
                    centre_motion[i] += (centres[i] - previous[0][i])[:2]
                    slip_by_feet[int(loaded.sum() >= 4), i] += step[:2]
                    time_by_feet[int(loaded.sum() >= 4), i] += dt_s
                    rates.append((i, step[0] / dt_s, f[i, 0], f[i, 2]))
                    ratio = np.linalg.norm(f[i, :2]) / max(f[i, 2], 1e-9)
                    if ratio >= CONE_EDGE:
                        slip_edge[i] += step[:2]
                        slip_ticks[i] += 1
        previous = (centres, rotations, loaded)
        measured = runner.controller.measured_base_state
        points = runner.controller._stance_point_m  # the held targets (a profiler may read them)
        if measured is None or t < SETTLE_S:
            continue
        legs = [i for i, leg in enumerate(LEG_KEYS) if measured.in_stance[i] and points[leg] is not None]
        if len(legs) < 3:
            continue
        q_model = runner.controller.model_configuration
        pin.framesForwardKinematics(runner.robot.model, data, q_model)
        model_feet = np.array([data.oMf[frames[i]].translation[:2] for i in legs])
        held = np.array([points[LEG_KEYS[i]][:2] for i in legs])  # type: ignore[index]
        real = measured.foot_position_m[legs, :2]
        for residual_list, source in ((held_res, held), (model_res, model_feet)):
            row = np.full((4, 2), np.nan)
            row[legs] = nonrigid_residual(real, source)  # model minus measured: where the servos pull the foot
            residual_list.append(row)
        row_f = np.full((4, 3), np.nan)
        row_f[legs] = np.where(loaded[legs, None], f[legs], np.nan)
        forces.append(row_f)
        cone.append(np.where(loaded, np.linalg.norm(f[:, :2], axis=1) / np.maximum(f[:, 2], 1e-9), np.nan))
        if t >= next_print - 1e-9:
            next_print += args.every
            print(f"  {t:.0f} s", flush=True)
    held_a, model_a, f_a, cone_a = (np.array(x) for x in (held_res, model_res, forces, cone))
    print(f"\nfrom {SETTLE_S:.0f} s, ticks with >= 3 held stance feet the base state has in stance: {len(held_a)}")
    print("| foot | held - measured, non-rigid, mean x, y [cm] | model FK - measured, mean x, y [cm] | true f_x, f_y "
          "mean [N] | f on held residual: slope x, y [N/cm], corr x, y | share at >= 0.5 of the cone | slip x, y "
          "[cm] loaded | of which at the cone's edge [cm] (ticks) |")
    print("|---|---|---|---|---|---|---|---|")
    for i, leg in enumerate(LEG_KEYS):
        ok = np.isfinite(f_a[:, i, 0]) & np.isfinite(held_a[:, i, 0])
        cells = []
        for axis in (0, 1):
            r, force = held_a[ok, i, axis], f_a[ok, i, axis]
            if len(r) > 10 and r.std() > 0 and force.std() > 0:
                slope = np.polyfit(100 * r, force, 1)[0]
                cells.append((slope, np.corrcoef(r, force)[0, 1]))
            else:
                cells.append((np.nan, np.nan))
        share = np.nanmean(cone_a[:, i] >= 0.5) if np.isfinite(cone_a[:, i]).any() else np.nan
        print(f"| {leg} | {100 * np.nanmean(held_a[:, i, 0]):.2f}, {100 * np.nanmean(held_a[:, i, 1]):.2f} | "
              f"{100 * np.nanmean(model_a[:, i, 0]):.2f}, {100 * np.nanmean(model_a[:, i, 1]):.2f} | "
              f"{np.nanmean(f_a[:, i, 0]):.0f}, {np.nanmean(f_a[:, i, 1]):.0f} | "
              f"{cells[0][0]:.0f}, {cells[1][0]:.0f}; {cells[0][1]:.2f}, {cells[1][1]:.2f} | {share:.2f} | "
              f"{100 * slip[i, 0]:.1f}, {100 * slip[i, 1]:.1f} | {100 * slip_edge[i, 0]:.1f}, "
              f"{100 * slip_edge[i, 1]:.1f} ({slip_ticks[i]}) |")
    print("\n| foot | slip x [cm] with < 4 / 4 feet loaded (in s) | slip rate x on true f_x: slope [mm/s per 100 N], "
          "corr | mean slip rate x [mm/s] at f_x < 0 / >= 0 | slip x, y [cm] = centre motion + rotation's |")
    print("|---|---|---|---|---|")
    rate_a = np.array(rates)
    for i, leg in enumerate(LEG_KEYS):
        mine = rate_a[rate_a[:, 0] == i]
        slope = np.polyfit(mine[:, 2] / 100.0, 1000 * mine[:, 1], 1)[0]
        corr = np.corrcoef(mine[:, 2], mine[:, 1])[0, 1]
        back, ahead = mine[mine[:, 2] < 0.0, 1], mine[mine[:, 2] >= 0.0, 1]
        print(f"| {leg} | {100 * slip_by_feet[0, i, 0]:.1f} / {100 * slip_by_feet[1, i, 0]:.1f} "
              f"({time_by_feet[0, i]:.1f} / {time_by_feet[1, i]:.1f}) | {slope:.2f}, "
              f"{corr:.2f} | {1000 * back.mean() if len(back) else np.nan:.2f} / "
              f"{1000 * ahead.mean() if len(ahead) else np.nan:.2f} | {100 * centre_motion[i, 0]:.1f}, "
              f"{100 * centre_motion[i, 1]:.1f} + {100 * (slip[i, 0] - centre_motion[i, 0]):.1f}, "
              f"{100 * (slip[i, 1] - centre_motion[i, 1]):.1f} |")
    internal = f_a[..., :2] - np.nanmean(f_a[..., :2], axis=1, keepdims=True)
    print(f"mean |true horizontal force - the stance feet's mean| {np.nanmean(np.linalg.norm(internal, axis=2)):.0f} N;"
          f" mean |held residual| {100 * np.nanmean(np.linalg.norm(held_a, axis=2)):.2f} cm")
    print("\n| " + " | ".join(COLUMNS) + " |")
    print("| " + "---|" * len(COLUMNS))
    print(table_row(runner, runner.result(0.0)))


if __name__ == "__main__":
    main()
