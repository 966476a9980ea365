"""Step time of the CoM estimator: Kalman filter, contact forces (eq. 9) and the whole 100 Hz step.

Inputs are recorded from the MuJoCo simulation standing with 2 x 10 kg in the hands. Prints a table (p50 / p99 /
max in microseconds); the estimator's budget is its period, 10 ms. `--against main:/work/main/.venv/bin`: before /
after in one run (bench/ab_runs.py).

    .venv/bin/python bench/bench_estimator.py [--steps 5000] [--against NAME:BIN]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from ab_runs import add_arguments, alternate, print_json

from centauro_payload_walk.estimator import ComEstimator, default_config
from centauro_payload_walk.estimator.contact_forces import ContactForceSolver
from centauro_payload_walk.estimator.kalman import OffsetKalmanFilter
from centauro_payload_walk.robot_model import CONTACT_FRAMES, GRAVITY_MPS2, LEG_KEYS
from sim_bridge.simulation import SimConfig, Simulation


def timed(label: str, calls: int, call: Callable[[int], object]) -> tuple[str, np.ndarray, np.ndarray]:
    durations, cpu = np.empty(calls), np.empty(calls)
    for k in range(calls):
        started, cpu_started = time.perf_counter(), time.thread_time()
        call(k)
        durations[k], cpu[k] = time.perf_counter() - started, time.thread_time() - cpu_started
    return label, 1e6 * durations, 1e6 * cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="timed calls per row")
    add_arguments(parser)
    args = parser.parse_args()
    if args.against:
        alternate(__file__, ["--steps", str(args.steps)], args.against, args.rounds)
        return

    sim = Simulation(SimConfig(payload_mass_left_kg=10.0, payload_mass_right_kg=10.0))
    samples = []
    for _ in range(400):  # 2 s at the 5 ms control period, one estimator sample every 10 ms
        sim.step(None)
        if sim.tick % 2 == 0:
            samples.append((sim.joint_state(), sim.imu()))
    config = default_config()
    robot = sim.robot
    model, data = robot.model, robot.model.createData()

    # Inputs of the contact-force solve at one recorded configuration.
    joints, imu = samples[-1]
    q = np.concatenate([np.zeros(3), imu.orientation_xyzw, joints.position_rad])  # imu_link is aligned with pelvis
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jacobians = np.array([
        pin.getFrameJacobian(model, data, robot.frame_id(CONTACT_FRAMES[leg]), pin.LOCAL_WORLD_ALIGNED)[:3]
        for leg in LEG_KEYS
    ])
    h = pin.nonLinearEffects(model, data, q, np.concatenate([np.zeros(6), joints.velocity_radps]))
    all_feet, three_feet = np.ones(4, dtype=bool), np.array([False, True, True, True])
    leg_rows, literal = ContactForceSolver(0.0), ContactForceSolver(1.0)

    kf = OffsetKalmanFilter(np.sqrt(GRAVITY_MPS2 / config.com_height_m), config.period_s,
                            config.process_noise_diag, config.measurement_noise_diag)
    rng = np.random.default_rng(0)
    ys, us = rng.normal(size=(args.steps, 4)) * 1e-2, rng.normal(size=(args.steps, 2)) * 1e-2
    state = kf.initial_state(np.zeros(2), (1e-3, 1e-3, 0.05, 0.05, 0.15, 0.15))

    def kalman_step(k: int) -> None:
        nonlocal state
        state = kf.update(kf.predict(state, us[k - 1]), ys[k], us[k])

    estimator = ComEstimator(config, robot)

    def estimator_step(k: int) -> None:
        joints, imu = samples[k % len(samples)]
        stamp = 0.01 * (k + 1)
        estimator.step(
            type(joints)(stamp, joints.names, joints.position_rad, joints.velocity_radps, joints.effort_nm),
            type(imu)(stamp, imu.orientation_xyzw, imu.angular_velocity_radps, imu.linear_acceleration_mps2),
        )

    def kinematics_and_dynamics(k: int) -> None:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.nonLinearEffects(model, data, q, np.zeros(model.nv))

    rows = [
        timed("Kalman predict + update (eq. 8)", args.steps, kalman_step),
        timed("contact forces eq. (9) solve, 4 feet, leg rows", args.steps,
              lambda k: leg_rows.solve(jacobians, h, joints.effort_nm, all_feet)),
        timed("contact forces eq. (9) solve, 3 feet, leg rows", args.steps,
              lambda k: leg_rows.solve(jacobians, h, joints.effort_nm, three_feet)),
        timed("contact forces eq. (9) solve, 4 feet, as printed", args.steps,
              lambda k: literal.solve(jacobians, h, joints.effort_nm, all_feet)),
        timed("pinocchio Jacobians + h(q, v)", args.steps, kinematics_and_dynamics),
        timed("ComEstimator.step (whole 100 Hz step)", args.steps, estimator_step),
    ]
    if args.json:
        print_json([(label, *np.percentile(d, [50, 99]).tolist(), float(c.mean())) for label, d, c in rows])
        return
    print(f"CoM estimator step times, {args.steps} calls each, budget {1e3 * config.period_s:.0f} ms")
    print(f"{'what':52s} {'p50 [us]':>9s} {'p99 [us]':>9s} {'max [us]':>9s}")
    for label, durations_us, _ in rows:
        p50, p99 = np.percentile(durations_us, [50, 99])
        print(f"{label:52s} {p50:9.1f} {p99:9.1f} {durations_us.max():9.1f}")


if __name__ == "__main__":
    main()
