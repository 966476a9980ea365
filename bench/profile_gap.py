"""Where the controller's model parts from the real pelvis, per tick: odometry vs model, by foot and phase (headless).

    .venv/bin/python bench/profile_gap.py [--scenario test-3] [--mode reactive] [--duration 40] [--every 1]
                                          [--set whole_body_controller.odometry_full_load_n=200 ...]

gap = (model - odometry) + (odometry - real pelvis), in the plane (the analyzer's model gap is x, y). The odometry
is the controller's own base state (leg odometry + IMU). Its error grows, per tick, by
- each foot it keeps in stance (anchor unchanged since the last tick): the foot's real motion (slip) and its
  kinematic offset's error change (nominal contact point vs the simulated sphere's lowest point), each weighted as the
  odometry weighs it (inferred from the base: the rest goes to "re-anchoring / weights");
- re-anchoring: a foot leaving the kept set moves the mean onto the others'.
The model's part (model - odometry) is split, over the base state's stance feet, into: the model's feet off the
anchors (the alignment's lag and the IK's foot error), its orientation (level vs the IMU's roll / pitch, and yaw:
(R_imu - R_model) applied to the measured foot offsets), the legs' shape (the model's joints vs the measured ones
under load: the foot offsets at the model's orientation) and the odometry's weights (its pelvis vs the plain mean).
Each foot's share is filed under (leg, planned stance / swing, really loaded / unloaded). The ground truth is for
judging only: nothing of it goes back into the loop.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pinocchio as pin
from bench_scenarios import COLUMNS, profile_parser, profile_runner, table_row

from centauro_payload_walk.estimator.base_state import BaseState
from centauro_payload_walk.robot_model import CONTACT_FRAMES, LEG_KEYS, RobotModel


def _rpy_deg(quat_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = quat_xyzw
    return np.degrees(pin.rpy.matrixToRpy(pin.Quaternion(w, x, y, z).toRotationMatrix()))


class _ModelFeet:
    """The controller's model's contact frames (world) at its configuration."""

    def __init__(self, robot: RobotModel) -> None:
        self._model, self._data = robot.model, robot.model.createData()
        self._ids = [robot.frame_id(CONTACT_FRAMES[leg]) for leg in LEG_KEYS]

    def of(self, q_model: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self._model, self._data, q_model)
        return np.array([self._data.oMf[i].translation for i in self._ids])


def _model_split(q_model: np.ndarray, model_feet: np.ndarray, measured: BaseState) -> dict[str, np.ndarray]:
    """model - odometry pelvis (x, y, z) = feet + tilt + yaw + shape + weights, over the base state's stance feet."""
    stance = measured.in_stance
    if not stance.any():
        return {}
    x, y, z, w = q_model[3:7]
    r_model = pin.Quaternion(w, x, y, z).toRotationMatrix()
    r_imu = measured.world_R_pelvis
    roll, pitch, _ = pin.rpy.matrixToRpy(r_imu)
    r_tilt = pin.rpy.rpyToMatrix(roll, pitch, pin.rpy.matrixToRpy(r_model)[2])  # the IMU's tilt, the model's yaw
    w_meas = (measured.foot_position_m - measured.pelvis_position_m)[stance]  # R_imu o_meas
    o_meas = w_meas @ r_imu  # rows: o_meas (pelvis frame)
    w_model = model_feet[stance] - q_model[:3]
    plain = (measured.anchor_m[stance] - w_meas).mean(axis=0)
    return {"feet": (model_feet[stance] - measured.anchor_m[stance]).mean(axis=0),
            "tilt": (o_meas @ r_tilt.T - o_meas @ r_model.T).mean(axis=0),
            "yaw": (w_meas - o_meas @ r_tilt.T).mean(axis=0),
            "shape": -(w_model - o_meas @ r_model.T).mean(axis=0),
            "weights": plain - measured.pelvis_position_m}


def main() -> None:
    parser = profile_parser(__doc__, "test-3", 40.0, 1.0, "print a line every this many seconds")
    parser.add_argument("--save", default="", help="write the per-tick record here (.npz), for replaying the odometry")
    args = parser.parse_args()

    runner = profile_runner(args)
    scenario = runner.config.scenario
    shares: dict[str, np.ndarray] = defaultdict(lambda: np.zeros(2))
    windows: dict[int, np.ndarray] = defaultdict(lambda: np.zeros(2))  # second -> odometry error growth
    unloaded_kept_force: list[float] = []
    previous = None
    worst = (0.0, 0.0, "")
    next_print = 0.0
    record: dict[str, list[np.ndarray]] = defaultdict(list)
    print(f"{scenario.name} {args.mode}, {args.duration:.0f} s, overrides {args.set}")
    print("| t [s] | model - real x, y [cm] | odometry - real x, y [cm] | model - odometry x, y [cm] | real roll, "
          "pitch [deg] | model - real z [cm] | planned swing | odometry keeps | really loaded | eq. (9) fz [N] |")
    print("|---:|---:|---:|---:|---:|---:|---|---|---|---|")
    model_feet = _ModelFeet(runner.robot)
    window_worst: dict[int, tuple[float, float, str]] = {}  # 5 s window -> (largest gap, at [s], its split)
    while runner.sim.time_s < args.duration - 1e-9:
        plan = runner.reference
        truth = runner.tick()
        measured = runner.controller.measured_base_state
        if measured is None:
            continue
        q_model = runner.controller.model_configuration
        real = truth.pelvis_position_m
        odometry = measured.pelvis_position_m
        offsets = measured.foot_position_m - odometry
        true_feet = np.array([truth.foot_position_m[leg] for leg in LEG_KEYS])
        true_offsets = true_feet - real
        loaded = np.array([truth.in_contact[leg] for leg in LEG_KEYS])
        swing = np.array([plan is not None and not plan.in_contact[leg] for leg in LEG_KEYS])
        error = odometry[:2] - real[:2]
        model_gap = q_model[:2] - real[:2]
        t = truth.stamp_s
        if args.save:
            for key, value in (("t", t), ("offsets", offsets), ("in_stance", measured.in_stance),
                               ("fz", measured.contact_force_n[:, 2]), ("odometry", odometry), ("real", real),
                               ("anchors", measured.anchor_m), ("true_feet", true_feet), ("loaded", loaded),
                               ("swing", swing), ("model", q_model[:7]),
                               ("real_quat", truth.pelvis_orientation_xyzw)):
                record[key].append(np.array(value))
        if previous is not None:
            kept = np.all(measured.anchor_m == previous["anchors"], axis=1)
            growth = error - previous["error"]
            windows[int(t)] += growth
            explained = np.zeros(2)
            if kept.any():
                n = int(kept.sum())
                for i in np.flatnonzero(kept):
                    key = (f"{LEG_KEYS[i]} {'swing' if swing[i] else 'stance'} in the plan, "
                           f"{'loaded' if loaded[i] else 'unloaded'}")
                    slip = -(true_feet[i, :2] - previous["true_feet"][i, :2]) / n
                    kinematic = -((offsets[i, :2] - true_offsets[i, :2])
                                  - (previous["offsets"][i, :2] - previous["true_offsets"][i, :2])) / n
                    shares[key + ": slip"] += slip
                    shares[key + ": offset error"] += kinematic
                    explained += slip + kinematic
                    if not loaded[i]:
                        unloaded_kept_force.append(float(measured.contact_force_n[i, 2]))
            shares["re-anchoring / weights"] += growth - explained
        split = _model_split(q_model, model_feet.of(q_model), measured)
        split_text = ", ".join(f"{key} {100 * v[0]:.1f}, {100 * v[1]:.1f}" for key, v in split.items())
        window = int(t // 5.0)
        if np.linalg.norm(model_gap) > window_worst.get(window, (0.0, 0.0, ""))[0]:
            window_worst[window] = (float(np.linalg.norm(model_gap)), t,
                                    f"model - real {100 * model_gap[0]:.1f}, {100 * model_gap[1]:.1f} = odometry - "
                                    f"real {100 * error[0]:.1f}, {100 * error[1]:.1f} + model - odometry "
                                    f"({split_text}); planned swing "
                                    f"{''.join(leg for i, leg in enumerate(LEG_KEYS) if swing[i]) or '-'}, loaded "
                                    f"{' '.join(leg for i, leg in enumerate(LEG_KEYS) if loaded[i])}, roll, pitch "
                                    f"{_rpy_deg(truth.pelvis_orientation_xyzw)[0]:.1f}, "
                                    f"{_rpy_deg(truth.pelvis_orientation_xyzw)[1]:.1f} deg")
        if np.linalg.norm(model_gap) > worst[0]:
            worst = (float(np.linalg.norm(model_gap)), t,
                     f"model - real {100 * model_gap[0]:.1f}, {100 * model_gap[1]:.1f} cm = odometry - real "
                     f"{100 * error[0]:.1f}, {100 * error[1]:.1f} + model - odometry "
                     f"{100 * (q_model[0] - odometry[0]):.1f}, {100 * (q_model[1] - odometry[1]):.1f}; real roll, "
                     f"pitch {_rpy_deg(truth.pelvis_orientation_xyzw)[0]:.1f}, "
                     f"{_rpy_deg(truth.pelvis_orientation_xyzw)[1]:.1f} deg, model "
                     f"{_rpy_deg(q_model[3:7])[0]:.1f}, {_rpy_deg(q_model[3:7])[1]:.1f} deg; swing "
                     f"{[leg for i, leg in enumerate(LEG_KEYS) if swing[i]]}, loaded "
                     f"{[leg for i, leg in enumerate(LEG_KEYS) if loaded[i]]}, stance "
                     f"{[leg for i, leg in enumerate(LEG_KEYS) if measured.in_stance[i]]}; model - odometry: "
                     f"{split_text} cm")
        if t >= next_print - 1e-9:
            next_print += args.every
            kept_now = (np.all(measured.anchor_m == previous["anchors"], axis=1) if previous is not None
                        else measured.in_stance)
            rpy = _rpy_deg(truth.pelvis_orientation_xyzw)
            print(f"| {t:.1f} | {100 * model_gap[0]:.1f}, {100 * model_gap[1]:.1f} | {100 * error[0]:.1f}, "
                  f"{100 * error[1]:.1f} | {100 * (q_model[0] - odometry[0]):.1f}, "
                  f"{100 * (q_model[1] - odometry[1]):.1f} | {rpy[0]:.1f}, {rpy[1]:.1f} | "
                  f"{100 * (q_model[2] - real[2]):.1f} | "
                  f"{''.join(leg for i, leg in enumerate(LEG_KEYS) if swing[i])} | "
                  f"{' '.join(leg for i, leg in enumerate(LEG_KEYS) if kept_now[i])} | "
                  f"{' '.join(leg for i, leg in enumerate(LEG_KEYS) if loaded[i])} | "
                  f"{' '.join(f'{f:.0f}' for f in measured.contact_force_n[:, 2])} |", flush=True)
        previous = {"anchors": measured.anchor_m.copy(), "error": error, "true_feet": true_feet,
                    "offsets": offsets, "true_offsets": true_offsets}
    if args.save:
        np.savez_compressed(args.save, **{key: np.array(values) for key, values in record.items()})
    print(f"\nmax |model - real pelvis| {100 * worst[0]:.1f} cm at {worst[1]:.2f} s: {worst[2]}")
    print("largest model gap per 5 s window, x, y [cm]:")
    for window in sorted(window_worst):
        gap_m, at_s, text = window_worst[window]
        print(f"  {5 * window}-{5 * window + 5} s: {100 * gap_m:.1f} at {at_s:.2f} s: {text}")
    print("odometry - real pelvis, growth by kept foot and phase, x, y [cm] (|share| >= 0.3 cm):")
    for key in sorted(shares):
        if np.abs(shares[key]).max() >= 0.003:
            print(f"  {key}: {100 * shares[key][0]:.1f}, {100 * shares[key][1]:.1f}")
    total = sum(shares.values(), np.zeros(2))
    print(f"  total: {100 * total[0]:.1f}, {100 * total[1]:.1f}")
    if unloaded_kept_force:
        forces = np.array(unloaded_kept_force)
        print(f"feet kept in the odometry while really unloaded: {len(forces)} foot-ticks, eq. (9) fz median / p90 "
              f"{np.median(forces):.0f} / {np.percentile(forces, 90):.0f} N")
    print("odometry error growth per second, x, y [cm] (|growth| >= 0.3 cm):")
    for second in sorted(windows):
        if np.abs(windows[second]).max() >= 0.003:
            print(f"  {second}-{second + 1} s: {100 * windows[second][0]:.1f}, {100 * windows[second][1]:.1f}")
    print("\n| " + " | ".join(COLUMNS) + " |")
    print("| " + "---|" * len(COLUMNS))
    print(table_row(runner, runner.result(0.0)))


if __name__ == "__main__":
    main()
