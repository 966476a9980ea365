"""The two-level HQP of eq. (10): strict priority of level 1, and joint limits that always hold."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.controller.config import default_config
from centauro_payload_walk.controller.qp import StackedLevel, level_solver
from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.controller.whole_body_controller import WholeBodyController
from centauro_payload_walk.robot_model import BASE_FRAME, LEG_KEYS, WHEEL_JOINTS, foot_positions, load_robot_model

DT = 0.005


def random_reference(rng: np.random.Generator, stamp_s: float, spread: float) -> ControllerReference:
    """CoM, pelvis and feet targets scattered around the standing pose by `spread` (m, rad)."""
    robot = load_robot_model()
    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, robot.q_standing)
    feet = foot_positions(robot, data, robot.q_standing)
    rotation = pin.exp3(rng.normal(scale=spread, size=3))
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return ControllerReference(
        stamp_s=stamp_s,
        com_position_m=com + rng.normal(scale=spread, size=3),
        com_velocity_mps=rng.normal(scale=spread, size=3),
        pelvis_orientation_xyzw=np.array([x, y, z, w]),
        pelvis_angular_velocity_radps=rng.normal(scale=spread, size=3),
        foot_position_m={leg: feet[leg] + rng.normal(scale=spread, size=3) for leg in LEG_KEYS},
        foot_velocity_mps={leg: rng.normal(scale=spread, size=3) for leg in LEG_KEYS},
        in_contact={leg: bool(rng.integers(2)) for leg in LEG_KEYS},
    )


def level1_jacobian(q: np.ndarray) -> np.ndarray:
    """(6, nv) [CoM; pelvis angular velocity], computed here independently of the controller."""
    robot = load_robot_model()
    data = robot.model.createData()
    com_jacobian = pin.jacobianCenterOfMass(robot.model, data, q)
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    frame = robot.frame_id(BASE_FRAME)
    angular = pin.getFrameJacobian(robot.model, data, frame, pin.LOCAL_WORLD_ALIGNED)[3:]
    return np.vstack([com_jacobian, angular])


def random_joints(rng: np.random.Generator) -> np.ndarray:
    robot = load_robot_model()
    joints = robot.q_standing[7:].copy()
    limited = robot.has_position_limits
    span = robot.joint_upper_rad - robot.joint_lower_rad
    joints[limited] += rng.uniform(-0.15, 0.15, limited.sum()) * span[limited]
    return np.clip(joints, robot.joint_lower_rad, robot.joint_upper_rad, where=limited, out=joints)


@pytest.mark.parametrize("seed", range(6))
def test_level_two_keeps_level_one_velocity(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = load_robot_model()
    controller = WholeBodyController(default_config(), robot)
    joints = random_joints(rng)
    controller.reset(joints)
    arm = [robot.joint_index(name) for name in ("j_arm1_2", "j_arm2_4", "torso_yaw")]
    goal = np.clip(joints[arm] + rng.uniform(-0.3, 0.3, 3), robot.joint_lower_rad[arm], robot.joint_upper_rad[arm])
    controller.set_arm_target(["j_arm1_2", "j_arm2_4", "torso_yaw"], goal)
    reference = random_reference(rng, 0.0, spread=0.05)
    changed_level2 = 0
    for k in range(20):
        q_before = controller.model_configuration
        controller.step(k * DT, reference if k < 10 else random_reference(rng, k * DT, spread=0.05))
        solution = controller.last_solution
        assert solution is not None and solution.level1.solved and solution.level2.solved
        j1 = level1_jacobian(q_before)
        assert np.abs(j1 @ solution.dq2 - j1 @ solution.dq1).max() < 1e-8
        changed_level2 += np.abs(solution.dq2 - solution.dq1).max() > 1e-3
    assert changed_level2 > 0  # level 2 did change the motion, within level 1's null space


def test_limits_hold_for_targets_far_beyond_them() -> None:
    robot = load_robot_model()
    config = replace(default_config(), velocity_limit_scale=0.3)
    controller = WholeBodyController(config, robot)
    rng = np.random.default_rng(7)
    far = random_reference(rng, 0.0, spread=0.0)
    far = ControllerReference(
        stamp_s=0.0,
        com_position_m=far.com_position_m + np.array([1.5, -1.0, -0.6]),
        com_velocity_mps=np.array([3.0, 0.0, -2.0]),
        pelvis_orientation_xyzw=np.array([0.0, np.sin(0.8), 0.0, np.cos(0.8)]),
        pelvis_angular_velocity_radps=np.zeros(3),
        foot_position_m={leg: far.foot_position_m[leg] + np.array([0.0, 0.0, 3.0]) for leg in LEG_KEYS},
        foot_velocity_mps=far.foot_velocity_mps,
        in_contact={"lf": False, "rf": True, "lh": True, "rh": False},
    )
    lower, upper = robot.joint_lower_rad, robot.joint_upper_rad
    limited = robot.has_position_limits
    v_max = config.velocity_limit_scale * robot.joint_velocity_limit
    wheels = [robot.joint_index(name) for name in WHEEL_JOINTS]
    wheel_start = controller.model_configuration[7:][wheels]
    positions_at_limit = velocities_at_limit = 0
    for k in range(400):
        command = controller.step(k * DT, replace(far, stamp_s=k * DT))
        assert np.all(np.isfinite(command.position_rad)) and np.all(np.isfinite(command.velocity_radps))
        assert np.all(command.position_rad[limited] >= lower[limited])
        assert np.all(command.position_rad[limited] <= upper[limited])
        assert np.all(np.abs(command.velocity_radps) <= v_max + 1e-9)
        assert np.all(command.position_rad[wheels] == wheel_start)
        positions_at_limit = max(positions_at_limit, controller.stats.active_position_limits)
        velocities_at_limit = max(velocities_at_limit, controller.stats.active_velocity_limits)
    assert positions_at_limit > 0 and velocities_at_limit > 0  # both kinds of bounds were exercised


def test_qp_level_matches_an_independent_bounded_least_squares() -> None:
    """StackedLevel + level_solver against scipy's lsq_linear on sum_i w_i |J_i x - v_i|^2 + lambda |x|^2."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(11)
    n, damping = 12, 1e-3
    terms = [(rng.normal(size=(m, n + 2)), rng.normal(size=m), w) for m, w in [(4, 1.0), (5, 0.1), (3, 0.0)]]
    columns = np.arange(1, n + 1)  # a column subset, as the controller drops the wheels
    lower, upper = -0.3 * np.ones(n), 0.4 * np.ones(n)
    solver = level_solver(n, 0)
    level = StackedLevel([len(velocity) for _, velocity, _ in terms], n + 2, columns)
    for _ in range(3):  # warm starts and rebuilding the stack in place must not change the answer
        for i, (jacobian, velocity, weight) in enumerate(terms):
            level.jacobian_rows(i)[...] = jacobian
            level.weigh(i, weight, velocity)
        solution = solver.solve(level.problem(damping, lower, upper))
        assert solution.solved
    rows = [np.sqrt(w) * jacobian[:, columns] for jacobian, _, w in terms] + [np.sqrt(damping) * np.eye(n)]
    rhs = [np.sqrt(w) * velocity for _, velocity, w in terms] + [np.zeros(n)]
    reference = lsq_linear(np.vstack(rows), np.concatenate(rhs), bounds=(lower, upper), tol=1e-12).x
    np.testing.assert_allclose(solution.x, reference, atol=1e-6)
    assert np.any(np.isclose(reference, upper)) or np.any(np.isclose(reference, lower))  # bounds were active
