"""ComEstimator on synthetic static data from pinocchio: eq. (9) forces, stance, leg odometry, bad input (no ROS).

Measurements are generated from a static equilibrium: joint torques tau = h(q) - J_c^T f for chosen ground forces f
that balance the (possibly payload-carrying) robot, and an IMU at rest reading R^T (0, 0, g).
"""

from __future__ import annotations

import ctypes
import gc
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.estimator import ComEstimate, ComEstimator, default_config
from centauro_payload_walk.estimator.base_state import (
    BaseState,
    BaseStateEstimator,
    ContactThresholds,
    _cross,
    frame_shift_xy,
    leg_velocity_columns,
    load_weights,
    xyzw_from_rotation,
)
from centauro_payload_walk.estimator.contact_forces import (
    ContactForceSolver,
    center_of_pressure,
    update_stance,
    zmp_on_plane,
)
from centauro_payload_walk.estimator.leg_odometry import LegOdometryState, update_leg_odometry
from centauro_payload_walk.robot_model import (
    CONTACT_FRAMES,
    GRAVITY_MPS2,
    HAND_FRAMES,
    LEG_INDEX,
    LEG_KEYS,
    RobotModel,
    leg_joints,
    load_robot_model,
)
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample

TS = 0.01


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_robot_model()


def with_masses(model: pin.Model, masses: list[tuple[str, float, tuple[float, float, float]]]) -> pin.Model:
    """A copy of the model with solid spheres (frame, kg, offset in the frame) the nominal model does not know."""
    loaded = model.copy()
    for frame_name, mass_kg, offset in masses:
        frame = loaded.frames[loaded.getFrameId(frame_name)]
        sphere = pin.SE3(np.eye(3), np.array(offset)).act(pin.Inertia.FromSphere(mass_kg, 0.08))
        loaded.inertias[frame.parentJoint] = loaded.inertias[frame.parentJoint] + frame.placement.act(sphere)
    return loaded


def with_hand_payloads(model: pin.Model, mass_kg: float) -> pin.Model:
    return with_masses(model, [(frame, mass_kg, (0.0, 0.0, 0.0)) for frame in HAND_FRAMES.values()])


def balancing_forces(truth: pin.Model, q: np.ndarray, stance: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Ground forces on the `stance` feet that hold `truth` still at q (the min-norm solution); zero elsewhere."""
    data = truth.createData()
    jac = np.vstack([_contact_jacobian(truth, data, q, leg) for leg in stance])  # (3 k, nv)
    h = pin.nonLinearEffects(truth, data, q, np.zeros(truth.nv))
    solution = np.linalg.pinv(jac[:, :6].T) @ h[:6]
    forces = {leg: np.zeros(3) for leg in LEG_KEYS}
    forces.update({leg: solution[3 * i:3 * i + 3] for i, leg in enumerate(stance)})
    return forces


def measurement(
    robot: RobotModel, truth: pin.Model, q: np.ndarray, forces: dict[str, np.ndarray]
) -> tuple[JointStateSample, ImuSample]:
    """Joint state (tau = h(q) - sum J_i^T f_i) and IMU at rest of `truth` at q with ground forces `forces`."""
    data = truth.createData()
    h = pin.nonLinearEffects(truth, data, q, np.zeros(truth.nv))
    tau = (h - sum(_contact_jacobian(truth, data, q, leg).T @ f for leg, f in forces.items()))[6:]
    world_R_pelvis = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()  # imu_link is aligned with pelvis
    joints = JointStateSample(0.0, robot.joint_names, q[7:], np.zeros(robot.n_joints), tau)
    imu = ImuSample(0.0, q[3:7].copy(), np.zeros(3), world_R_pelvis.T @ np.array([0.0, 0.0, GRAVITY_MPS2]))
    return joints, imu


def static_measurement(
    robot: RobotModel, truth: pin.Model, q: np.ndarray, stance: tuple[str, ...] = LEG_KEYS
) -> tuple[JointStateSample, ImuSample, dict[str, np.ndarray]]:
    forces = balancing_forces(truth, q, stance)
    return (*measurement(robot, truth, q, forces), forces)


def _contact_jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, leg: str) -> np.ndarray:
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return pin.getFrameJacobian(model, data, model.getFrameId(CONTACT_FRAMES[leg]), pin.LOCAL_WORLD_ALIGNED)[:3]


def run_static(estimator: ComEstimator, joints: JointStateSample, imu: ImuSample, steps: int, t0: float = 0.0):
    estimate = None
    for k in range(1, steps + 1):
        stamp = t0 + k * TS
        estimate = estimator.step(replace(joints, stamp_s=stamp), replace(imu, stamp_s=stamp))
    assert isinstance(estimate, ComEstimate)
    return estimate


def tilted(robot: RobotModel, rpy: tuple[float, float, float]) -> np.ndarray:
    q = robot.q_standing.copy()
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs()
    return q


def wheel_joint(robot: RobotModel, leg: str) -> int:
    return robot.model.getJointId(f"j_wheel_{LEG_INDEX[leg]}")


def feet_world(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array([data.oMf[robot.frame_id(CONTACT_FRAMES[leg])].translation for leg in LEG_KEYS])


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.05, -0.04, 0.3)])
def test_standing_forces_cop_and_zero_offset(robot: RobotModel, rpy: tuple[float, float, float]) -> None:
    """Forces of eq. (9) reproduce the true ones; with the nominal robot the offset stays zero, also tilted/yawed."""
    q = tilted(robot, rpy)
    joints, imu, true_forces = static_measurement(robot, robot.model, q)
    estimate = run_static(ComEstimator(default_config(), robot), joints, imu, 100)
    for leg in LEG_KEYS:
        np.testing.assert_allclose(estimate.contact_force_n[leg], true_forces[leg], atol=1e-6)
        assert estimate.in_stance[leg]
    fz = np.array([true_forces[leg][2] for leg in LEG_KEYS])
    feet = feet_world(robot, q)
    expected_cop_shift = fz @ feet / fz.sum() - pin.centerOfMass(robot.model, robot.model.createData(), q)
    np.testing.assert_allclose(estimate.cop_m[:2] - estimate.com_nominal_m[:2], expected_cop_shift[:2], atol=1e-6)
    # Tilted, the feet are at different heights, so the tangential forces move the CoP off the CoM by ~0.2 mm.
    np.testing.assert_allclose(estimate.com_offset_m, 0.0, atol=1e-3)
    np.testing.assert_allclose(estimate.com_velocity_mps, 0.0, atol=1e-4)
    np.testing.assert_allclose(estimate.base_linear_velocity_mps, 0.0, atol=1e-12)
    if rpy == (0.0, 0.0, 0.0):  # the world frame is the standing pose's
        np.testing.assert_allclose(estimate.pelvis_position_m, robot.q_standing[:3], atol=1e-9)
        np.testing.assert_allclose(estimate.com_m, pin.centerOfMass(robot.model, robot.model.createData(), q),
                                   atol=1e-4)
    rotation = pin.Quaternion(*np.roll(estimate.pelvis_orientation_xyzw, 1)).toRotationMatrix()
    np.testing.assert_allclose(rotation, pin.rpy.rpyToMatrix(*rpy), atol=1e-9)


def test_payload_offset_is_recovered_from_leg_torques(robot: RobotModel) -> None:
    """2 x 10 kg unknown to the model: the forces and the offset (true minus nominal CoM) are still recovered.

    Eq. (9) as printed (base rows at full weight) trusts the nominal model's weight and moment and so
    underestimates the offset; that is why contact_base_row_weight defaults to 0.
    """
    truth = with_hand_payloads(robot.model, 10.0)
    q = robot.q_standing
    true_offset = pin.centerOfMass(truth, truth.createData(), q) - pin.centerOfMass(
        robot.model, robot.model.createData(), q
    )
    assert true_offset[0] > 0.04
    joints, imu, true_forces = static_measurement(robot, truth, q)
    estimate = run_static(ComEstimator(default_config(), robot), joints, imu, 300)
    for leg in LEG_KEYS:
        np.testing.assert_allclose(estimate.contact_force_n[leg], true_forces[leg], atol=1e-6)
    np.testing.assert_allclose(estimate.com_offset_m[:2], true_offset[:2], atol=2e-3)
    np.testing.assert_allclose(estimate.com_m[:2], estimate.com_nominal_m[:2] + true_offset[:2], atol=2e-3)

    literal = ComEstimator(replace(default_config(), contact_base_row_weight=1.0), robot)
    biased = run_static(literal, joints, imu, 300)
    assert true_offset[0] - biased.com_offset_m[0] > 0.5 * true_offset[0]


def test_literal_eq9_is_exact_without_payload(robot: RobotModel) -> None:
    joints, imu, true_forces = static_measurement(robot, robot.model, robot.q_standing)
    estimator = ComEstimator(replace(default_config(), contact_base_row_weight=1.0), robot)
    estimate = run_static(estimator, joints, imu, 3)
    for leg in LEG_KEYS:
        np.testing.assert_allclose(estimate.contact_force_n[leg], true_forces[leg], atol=1e-6)


def lifted_lf(robot: RobotModel) -> np.ndarray:
    q = robot.q_standing.copy()
    q[7 + robot.joint_index("knee_pitch_1")] += 0.3
    q[7 + robot.joint_index("hip_pitch_1")] -= 0.2
    return q


def test_swing_foot_detected_with_hysteresis_and_base_held(robot: RobotModel) -> None:
    """LF lifts (3-foot stance): it leaves stance, carries zero force, the CoP uses the other three feet and
    leg odometry keeps the base where the stance feet say. When its load returns it re-enters stance."""
    # The nominal CoM lies on the RF-LH diagonal; 30 kg at the back right of the pelvis (unknown to the
    # estimator) puts it inside the RF-LH-RH triangle, so the robot can stand with LF lifted.
    truth = with_masses(robot.model, [("pelvis", 30.0, (-0.2, -0.3, 0.0))])
    config = default_config()
    estimator = ComEstimator(config, robot)
    standing = run_static(estimator, *static_measurement(robot, truth, robot.q_standing)[:2], 20)
    q_swing = lifted_lf(robot)
    three_legs = ("rf", "lh", "rh")
    joints, imu, true_forces = static_measurement(robot, truth, q_swing, three_legs)
    assert min(true_forces[leg][2] for leg in three_legs) > config.contact_force_on_n
    swing = run_static(estimator, joints, imu, 5, t0=0.2)
    assert not swing.in_stance["lf"] and all(swing.in_stance[leg] for leg in three_legs)
    np.testing.assert_array_equal(swing.contact_force_n["lf"], 0.0)
    for leg in three_legs:
        np.testing.assert_allclose(swing.contact_force_n[leg], true_forces[leg], atol=1e-6)
    np.testing.assert_allclose(swing.pelvis_position_m, standing.pelvis_position_m, atol=1e-9)
    feet = feet_world(robot, q_swing)[1:]
    fz = np.array([true_forces[leg][2] for leg in three_legs])
    np.testing.assert_allclose(swing.cop_m, fz @ feet / fz.sum(), atol=1e-6)

    def lf_loaded_with(lf_force_n: float) -> tuple[JointStateSample, ImuSample]:
        weight_n = pin.computeTotalMass(truth) * GRAVITY_MPS2
        forces = {leg: np.array([0.0, 0.0, (weight_n - lf_force_n) / 3.0]) for leg in three_legs}
        return measurement(robot, truth, robot.q_standing, forces | {"lf": np.array([0.0, 0.0, lf_force_n])})

    # Back down but loaded only between the two thresholds: LF stays in swing (hysteresis) ...
    middle = 0.5 * (config.contact_force_on_n + config.contact_force_off_n)
    between = run_static(estimator, *lf_loaded_with(middle), 3, t0=0.3)
    assert not between.in_stance["lf"]
    # ... and enters stance once loaded above contact_force_on_n.
    loaded = run_static(estimator, *lf_loaded_with(config.contact_force_on_n + 20.0), 1, t0=0.4)
    assert loaded.in_stance["lf"]
    assert loaded.contact_force_n["lf"][2] == pytest.approx(config.contact_force_on_n + 20.0, abs=1e-6)
    # ... and leaves it again only below contact_force_off_n.
    assert run_static(estimator, *lf_loaded_with(middle), 1, t0=0.5).in_stance["lf"]
    assert not run_static(estimator, *lf_loaded_with(config.contact_force_off_n - 5.0), 1, t0=0.6).in_stance["lf"]


def test_joint_order_does_not_matter(robot: RobotModel) -> None:
    joints, imu, _ = static_measurement(robot, with_hand_payloads(robot.model, 5.0), robot.q_standing)
    permutation = np.random.default_rng(0).permutation(robot.n_joints)
    shuffled = JointStateSample(
        0.0,
        tuple(joints.names[i] for i in permutation),
        joints.position_rad[permutation],
        joints.velocity_radps[permutation],
        joints.effort_nm[permutation],
    )
    a = run_static(ComEstimator(default_config(), robot), joints, imu, 10)
    b = run_static(ComEstimator(default_config(), robot), shuffled, imu, 10)
    np.testing.assert_array_equal(a.com_m, b.com_m)
    np.testing.assert_array_equal(a.contact_force_n["rh"], b.contact_force_n["rh"])


def test_bad_input_is_rejected_and_leaves_the_state_unchanged(robot: RobotModel) -> None:
    joints, imu, _ = static_measurement(robot, with_hand_payloads(robot.model, 10.0), robot.q_standing)
    clean, dirty = ComEstimator(default_config(), robot), ComEstimator(default_config(), robot)
    run_static(clean, joints, imu, 10)
    run_static(dirty, joints, imu, 10)
    t = 0.11
    stale_imu = replace(imu, stamp_s=t - 0.03)
    with pytest.raises(InputError, match="stale"):
        dirty.step(replace(joints, stamp_s=t), stale_imu)
    with pytest.raises(InputError, match="not newer"):
        dirty.step(replace(joints, stamp_s=0.10), replace(imu, stamp_s=0.10))
    incomplete = JointStateSample(t, joints.names[1:], joints.position_rad[1:], joints.velocity_radps[1:],
                                  joints.effort_nm[1:])
    with pytest.raises(InputError, match="lacks"):
        dirty.step(incomplete, replace(imu, stamp_s=t))
    a = clean.step(replace(joints, stamp_s=t), replace(imu, stamp_s=t))
    b = dirty.step(replace(joints, stamp_s=t), replace(imu, stamp_s=t))
    np.testing.assert_array_equal(a.com_m, b.com_m)
    assert a.covariance_trace == b.covariance_trace


def test_reset_and_set_config(robot: RobotModel) -> None:
    joints, imu, _ = static_measurement(robot, with_hand_payloads(robot.model, 10.0), robot.q_standing)
    estimator = ComEstimator(default_config(), robot)
    settled = run_static(estimator, joints, imu, 200)
    # A new noise preset keeps the estimate (no jump) but changes the covariance the filter converges to.
    estimator.set_config(replace(default_config(), preset="param-2"))
    assert estimator.config.preset == "param-2"
    after = run_static(estimator, joints, imu, 200, t0=2.0)
    np.testing.assert_allclose(after.com_offset_m, settled.com_offset_m, atol=2e-3)
    assert after.covariance_trace != pytest.approx(settled.covariance_trace, rel=1e-3)
    # reset: the next step behaves exactly like the first step of a fresh estimator (time may restart).
    estimator.reset()
    first_again = estimator.step(replace(joints, stamp_s=0.01), replace(imu, stamp_s=0.01))
    fresh = ComEstimator(replace(default_config(), preset="param-2"), robot)
    first = fresh.step(replace(joints, stamp_s=0.01), replace(imu, stamp_s=0.01))
    np.testing.assert_array_equal(first_again.com_offset_m, first.com_offset_m)
    np.testing.assert_array_equal(first_again.pelvis_position_m, first.pelvis_position_m)


def stacked_eq9(jacobians: np.ndarray, h: np.ndarray, tau_nm: np.ndarray, in_contact: np.ndarray,
                base_row_weight: float) -> np.ndarray:
    """eq. (9) as written: the weighted least squares over the stacked contacts (np.linalg.lstsq), zero elsewhere."""
    forces = np.zeros((len(jacobians), 3))
    if not in_contact.any():
        return forces
    weight = np.concatenate([np.full(6, base_row_weight), np.ones(len(h) - 6)])
    jc_t = np.vstack([jacobians[i] for i in np.flatnonzero(in_contact)]).T * weight[:, None]
    forces[in_contact] = np.linalg.lstsq(jc_t, weight * (h - np.concatenate([np.zeros(6), tau_nm])),
                                         rcond=None)[0].reshape(-1, 3)
    return forces


def test_each_contact_moves_only_its_own_legs_joints(robot: RobotModel) -> None:
    ids = [robot.frame_id(CONTACT_FRAMES[leg]) for leg in LEG_KEYS]
    columns = leg_velocity_columns(robot.model, ids)
    assert columns is not None
    for leg, leg_columns in zip(LEG_KEYS, columns, strict=True):  # hip yaw to ankle yaw; the wheel does not move it
        expected = [6 + robot.joint_index(name) for name in leg_joints(leg)[:5]]
        np.testing.assert_array_equal(leg_columns, expected)
    assert leg_velocity_columns(robot.model, ids[:1] + ids[:1]) is None  # a joint in two chains: no split


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_eq9_split_by_leg_is_the_stacked_least_squares(robot: RobotModel, seed: int) -> None:
    """With base_row_weight 0 each foot's force is its own leg's least squares: within 1e-12 of the largest force of
    the stacked solve for every set of contacts, at random poses within 0.1 rad of standing (leg condition numbers
    up to ~16; walking test-1: 4-11) and 0.3 rad (legs near singular, condition numbers up to ~1e3: those go to the
    stacked solve), random velocities and torques; `restrict` of the all-feet forces is the subset's solve. With
    weight > 0 the stacked solve is kept, bit for bit."""
    rng = np.random.default_rng(seed)
    model, data = robot.model, robot.model.createData()
    columns = leg_velocity_columns(model, [robot.frame_id(CONTACT_FRAMES[leg]) for leg in LEG_KEYS])
    assert columns is not None
    split, stacked = ContactForceSolver(0.0, columns), ContactForceSolver(0.0)
    for noise_rad in [0.1] * 10 + [0.3] * 10:
        q = robot.q_standing.copy()
        q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.uniform(-0.2, 0.2, 3))).coeffs()
        q[7:] += rng.uniform(-noise_rad, noise_rad, robot.n_joints)
        v = rng.normal(size=model.nv)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jacobians = np.array([pin.getFrameJacobian(model, data, robot.frame_id(CONTACT_FRAMES[leg]),
                                                   pin.LOCAL_WORLD_ALIGNED)[:3] for leg in LEG_KEYS])
        h = pin.nonLinearEffects(model, data, q, v)
        tau = rng.normal(scale=50.0, size=model.nv - 6)
        every = split.solve(jacobians, h, tau, np.ones(4, dtype=bool))
        for mask in (np.array(m, dtype=bool) for m in np.ndindex(2, 2, 2, 2)):
            expected = stacked_eq9(jacobians, h, tau, mask, 0.0)
            scale = max(np.abs(expected).max(), 1.0)
            assert np.abs(split.solve(jacobians, h, tau, mask) - expected).max() <= 1e-12 * scale
            assert np.abs(split.restrict(every, jacobians, h, tau, mask) - expected).max() <= 1e-12 * scale
            np.testing.assert_array_equal(stacked.solve(jacobians, h, tau, mask), expected)
            np.testing.assert_array_equal(ContactForceSolver(0.5, columns).solve(jacobians, h, tau, mask),
                                          stacked_eq9(jacobians, h, tau, mask, 0.5))


def test_eq9_split_by_leg_falls_back_to_the_stacked_solve_for_a_singular_leg() -> None:
    """A leg whose Jacobian lost rank: its normal equations are singular, so the stacked least squares (its
    minimum-norm solution) answers, as it did before the split."""
    rng = np.random.default_rng(3)
    columns = np.array([[6, 7, 8], [9, 10, 11]])
    jacobians = np.zeros((2, 3, 12))
    for i, leg_columns in enumerate(columns):
        jacobians[i][:, leg_columns] = rng.normal(size=(3, 3))
        jacobians[i][:, :6] = rng.normal(size=(3, 6))
    jacobians[1][:, 11] = jacobians[1][:, 10]  # the second leg's Jacobian of rank 2
    h, tau = rng.normal(size=12), rng.normal(size=6)
    for mask in (np.array([True, True]), np.array([False, True])):
        np.testing.assert_array_equal(ContactForceSolver(0.0, columns).solve(jacobians, h, tau, mask),
                                      ContactForceSolver(0.0).solve(jacobians, h, tau, mask))


def test_leg_odometry_is_its_straightforward_formulation_bit_for_bit() -> None:
    """update_leg_odometry against the plain formulation of its docstring (np.mean, np.clip), for every set of kept
    feet, with and without weights, every weight in and out of [0, 1]: the same bits."""
    rng = np.random.default_rng(4)

    def plain(state: LegOdometryState, offsets: np.ndarray, kept: np.ndarray, weights: np.ndarray | None):
        kept_weights = None if weights is None else weights[kept]
        if kept.any() and kept_weights is not None and kept_weights.sum() > 0.0:
            base = kept_weights @ (state.anchors_m[kept] - offsets[kept]) / kept_weights.sum()
        elif kept.any():
            base = np.mean(state.anchors_m[kept] - offsets[kept], axis=0)
        else:
            base = state.base_position_m
        anchors = np.where(kept[:, None], state.anchors_m, base + offsets)
        if weights is not None:
            loose = np.where(kept, 1.0 - np.clip(weights, 0.0, 1.0), 0.0)[:, None]
            anchors = anchors + loose * (base + offsets - anchors)
        return base, anchors

    for _ in range(10):
        state = LegOdometryState(rng.normal(size=3), rng.normal(size=(4, 3)))
        offsets = rng.normal(size=(4, 3))
        for kept in (np.array(m, dtype=bool) for m in np.ndindex(2, 2, 2, 2)):
            for weights in (None, rng.uniform(0.0, 1.0, 4), rng.uniform(-0.5, 1.5, 4), np.zeros(4)):
                base, anchors = plain(state, offsets, kept, weights)
                odometry = update_leg_odometry(state, offsets, kept, weights)
                np.testing.assert_array_equal(odometry.base_position_m, base)
                np.testing.assert_array_equal(odometry.anchors_m, anchors)


def test_cross_is_np_cross_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=(4, 3))
        np.testing.assert_array_equal(_cross(a, b), np.cross(a, b))


def test_stance_hysteresis() -> None:
    previous = np.array([True, True, False, False])
    force = np.array([70.0, 50.0, 100.0, 130.0])
    np.testing.assert_array_equal(update_stance(previous, force, 120.0, 60.0), [True, False, False, True])


def test_the_pivot_across_a_step_is_under_the_com_at_rest() -> None:
    """Front feet 15 cm up, the legs pushing against each other (front braked, hind pushed, 60 N): at rest the
    resultant passes through the CoM, so its ZMP is under it; the force-weighted mean is not (by ~1.3 cm)."""
    com = np.array([0.3, 0.05, 0.9])
    feet = np.array([[0.65, 0.3, 0.15], [0.65, -0.3, 0.15], [-0.1, 0.3, 0.0], [-0.1, -0.3, 0.0]])
    horizontal = np.array([[-60.0, -20.0], [-60.0, 20.0], [60.0, -30.0], [60.0, 30.0]])  # sums to zero
    lever = feet - com
    # fz so that sum fz = weight and the moment about the CoM vanishes (min-norm of the underdetermined rest)
    rows = np.array([np.ones(4), lever[:, 0], lever[:, 1]])
    rhs = np.array([1400.0, lever[:, 2] @ horizontal[:, 0], lever[:, 2] @ horizontal[:, 1]])
    fz = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    forces = np.column_stack([horizontal, fz])
    assert fz.min() > 100.0
    np.testing.assert_allclose(forces.sum(axis=0), [0.0, 0.0, 1400.0], atol=1e-9)
    np.testing.assert_allclose(np.cross(lever, forces).sum(axis=0), 0.0, atol=1e-9)
    stance = np.ones(4, dtype=bool)
    cop = center_of_pressure(feet, fz, stance)
    assert cop is not None and np.linalg.norm(cop[:2] - com[:2]) > 0.01
    pivot = zmp_on_plane(cop, feet, forces, stance)
    np.testing.assert_allclose(pivot[:2], com[:2], atol=1e-9)
    assert pivot[2] == cop[2]
    assert np.linalg.norm(cop[:2] - com[:2]) > 0.01  # the CoP it started from is left as it was
    level = feet.copy()
    level[:, 2] = 0.0  # one height: the pivot is the CoP, whatever the horizontal forces
    level_cop = center_of_pressure(level, fz, stance)
    assert level_cop is not None
    np.testing.assert_allclose(zmp_on_plane(level_cop, level, forces, stance), level_cop)


def test_cop_is_undefined_when_nothing_is_loaded() -> None:
    feet = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert center_of_pressure(feet, np.array([0.2, 0.3]), np.array([True, True])) is None
    np.testing.assert_allclose(center_of_pressure(feet, np.array([100.0, -5.0]), np.array([True, True])), feet[0])
    np.testing.assert_allclose(center_of_pressure(feet, np.array([100.0, 300.0]), np.array([False, True])), feet[1])


def test_leg_odometry_anchors_stance_feet() -> None:
    anchors = np.array([[0.5, 0.3, 0.0], [0.5, -0.3, 0.0], [-0.2, 0.3, 0.0], [-0.2, -0.3, 0.0]])
    base = np.array([0.0, 0.0, 0.8])
    state = LegOdometryState(base_position_m=base, anchors_m=anchors)
    all_feet = np.ones(4, dtype=bool)
    # The base moves 5 cm forward over fixed feet: the feet appear 5 cm further back relative to the base.
    forward = np.array([0.05, 0.0, 0.0])
    moved = update_leg_odometry(state, anchors - base - forward, all_feet)
    np.testing.assert_allclose(moved.base_position_m, base + forward)
    np.testing.assert_allclose(moved.anchors_m, anchors)
    # LF swings forward 20 cm: the base follows the three stance feet only, LF's anchor follows the foot.
    offsets = anchors - moved.base_position_m
    offsets[0, 0] += 0.2
    swing = update_leg_odometry(moved, offsets, np.array([False, True, True, True]))
    np.testing.assert_allclose(swing.base_position_m, moved.base_position_m)
    np.testing.assert_allclose(swing.anchors_m[0], anchors[0] + [0.2, 0.0, 0.0], atol=1e-12)
    # Nothing kept in stance: the base is held.
    held = update_leg_odometry(swing, offsets + 1.0, np.zeros(4, dtype=bool))
    np.testing.assert_allclose(held.base_position_m, swing.base_position_m)


def test_leg_odometry_weighs_stance_feet_by_their_load() -> None:
    """rh, lightly loaded, slides 4 cm back under the base (its offset 4 cm further back) while the other three stand:
    counted alike the base moves a quarter of it forward and every anchor stays; weighted (rh at a quarter of full
    load) the base moves 0.25 / 3.25 of it and rh's anchor three quarters of the way to where the new base puts it, so
    once it is loaded again it votes from there; unloaded rh (weight 0) leaves the base on the other three and is
    re-anchored as a swing foot. Zero weights for every kept foot count them alike."""
    anchors = np.array([[0.5, 0.3, 0.0], [0.5, -0.3, 0.0], [-0.2, 0.3, 0.0], [-0.2, -0.3, 0.0]])
    base = np.array([0.0, 0.0, 0.8])
    state = LegOdometryState(base_position_m=base, anchors_m=anchors)
    offsets = anchors - base
    offsets[3, 0] -= 0.04
    all_feet = np.ones(4, dtype=bool)
    alike = update_leg_odometry(state, offsets, all_feet)
    np.testing.assert_allclose(alike.base_position_m - base, [0.01, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(alike.anchors_m, anchors)
    np.testing.assert_allclose(update_leg_odometry(state, offsets, all_feet, np.zeros(4)).base_position_m,
                               alike.base_position_m, atol=1e-12)
    weighted = update_leg_odometry(state, offsets, all_feet, np.array([1.0, 1.0, 1.0, 0.25]))
    np.testing.assert_allclose(weighted.base_position_m - base, [0.04 * 0.25 / 3.25, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(weighted.anchors_m[:3], anchors[:3])
    put = weighted.base_position_m + offsets[3]
    np.testing.assert_allclose(weighted.anchors_m[3], anchors[3] + 0.75 * (put - anchors[3]), atol=1e-12)
    unloaded = update_leg_odometry(state, offsets, all_feet, np.array([1.0, 1.0, 1.0, 0.0]))
    np.testing.assert_allclose(unloaded.base_position_m, base, atol=1e-12)
    np.testing.assert_allclose(unloaded.anchors_m[3], base + offsets[3], atol=1e-12)
    # a foot not kept counts for nothing, whatever its weight
    swing = update_leg_odometry(state, offsets, np.array([True, True, True, False]), np.array([0.0, 1.0, 1.0, 1.0]))
    np.testing.assert_allclose(swing.base_position_m, base, atol=1e-12)


def test_load_weights_are_the_normal_force_over_full_load_clipped() -> None:
    assert load_weights(np.array([100.0, 300.0, -20.0, 600.0]), 0.0) is None
    np.testing.assert_allclose(load_weights(np.array([100.0, 300.0, -20.0, 600.0]), 400.0), [0.25, 0.75, 0.0, 1.0])


def stepped_foot(robot: RobotModel, leg: str, step_m: np.ndarray) -> np.ndarray:
    """q_standing with `leg`'s joints moved so that its wheel is `step_m` (3,) from where it stands, not turned."""
    q = robot.q_standing.copy()
    joint = wheel_joint(robot, leg)
    columns = [6 + robot.joint_index(name) for name in leg_joints(leg)]
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    target = pin.SE3(data.oMi[joint].rotation, data.oMi[joint].translation + step_m)
    for _ in range(50):  # Gauss-Newton on the leg's joints: the wheel's position and orientation
        pin.computeJointJacobians(robot.model, data, q)
        error = pin.log6(data.oMi[joint].actInv(target)).vector  # local frame
        jacobian = pin.getJointJacobian(robot.model, data, joint, pin.LOCAL)[:, columns]
        q[[c + 1 for c in columns]] += np.linalg.lstsq(jacobian, error, rcond=None)[0]
    pin.forwardKinematics(robot.model, data, q)
    assert np.linalg.norm(pin.log6(data.oMi[joint].actInv(target)).vector) < 1e-9
    return q


def test_a_foot_that_stepped_during_a_gap_does_not_move_the_base(robot: RobotModel) -> None:
    """The estimator away for 1.4 s (paused) while rh stepped 15 cm forward, in stance before and after: its old
    anchor would put the base 15 cm back, the mean over four feet 3.75 cm (the graph: 7 cm back at the return,
    for good). After a gap it is anchored anew and the base stays over the three feet that did not move; between
    two steps of the normal period nothing changes (no foot steps in 10 ms: moved joints are a moved body)."""
    thresholds = ContactThresholds(120.0, 60.0, 0.0, 0.02, 0.0)
    joints, imu, _ = static_measurement(robot, robot.model, robot.q_standing)
    stepped = stepped_foot(robot, "rh", np.array([0.15, 0.0, 0.0]))
    joints_after, imu_after, forces = static_measurement(robot, robot.model, stepped)
    assert min(force[2] for force in forces.values()) > thresholds.contact_force_on_n  # four feet in stance

    def base_after(gap_s: float) -> tuple[BaseState, BaseState]:
        base = BaseStateEstimator(thresholds, robot)
        before = [base.step(replace(joints, stamp_s=t), replace(imu, stamp_s=t)) for t in (0.01, 0.02, 0.03)][-1]
        t = 0.03 + gap_s
        return before, base.step(replace(joints_after, stamp_s=t), replace(imu_after, stamp_s=t))

    before, after = base_after(1.4)
    assert after.in_stance.all()
    np.testing.assert_allclose(after.pelvis_position_m, before.pelvis_position_m, atol=1e-9)
    rh = LEG_KEYS.index("rh")
    np.testing.assert_allclose(after.anchor_m[rh] - before.anchor_m[rh], [0.15, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(np.delete(after.anchor_m, rh, axis=0), np.delete(before.anchor_m, rh, axis=0))
    before, after = base_after(TS)
    np.testing.assert_allclose(after.pelvis_position_m - before.pelvis_position_m, [-0.0375, 0.0, 0.0], atol=1e-6)


def test_a_base_state_started_with_a_foot_in_the_air_puts_the_stance_feet_on_the_ground(robot: RobotModel) -> None:
    """A node restarted while rh swings 12 cm up: the three stance feet (by their force) are on the standing
    ground, so the base is at its true height; with rh counted in it was 3 cm low, and stayed so."""
    thresholds = ContactThresholds(120.0, 60.0, 0.0, 0.02, 0.0)
    truth = with_masses(robot.model, [("pelvis", 30.0, (0.2, 0.3, 0.0))])  # the CoM over the lf-rf-lh triangle
    swinging = stepped_foot(robot, "rh", np.array([0.0, 0.0, 0.12]))
    three_legs = ("lf", "rf", "lh")
    joints, imu, forces = static_measurement(robot, truth, swinging, three_legs)
    assert min(forces[leg][2] for leg in three_legs) > thresholds.contact_force_on_n
    state = BaseStateEstimator(thresholds, robot).step(replace(joints, stamp_s=20.0), replace(imu, stamp_s=20.0))
    assert list(state.in_stance) == [leg in three_legs for leg in LEG_KEYS]
    assert state.pelvis_position_m[2] == pytest.approx(robot.q_standing[2], abs=1e-9)
    np.testing.assert_allclose(state.foot_position_m[:3, 2], feet_world(robot, robot.q_standing)[:3, 2], atol=1e-9)
    standing, imu_standing, _ = static_measurement(robot, truth, robot.q_standing)  # unchanged on four feet
    first = BaseStateEstimator(thresholds, robot).step(replace(standing, stamp_s=0.01),
                                                       replace(imu_standing, stamp_s=0.01))
    np.testing.assert_allclose(first.pelvis_position_m, robot.q_standing[:3], atol=1e-9)


def test_lever_second_difference_is_exact_for_uneven_stamps() -> None:
    from centauro_payload_walk.estimator.com_estimator import _second_difference

    accel = np.array([0.3, -1.2, 0.5])
    samples = tuple((t, 0.5 * accel * t**2 + np.array([0.1, 0.2, 0.3]) * t) for t in (1.0, 1.01, 1.025))
    np.testing.assert_allclose(_second_difference(samples), accel, atol=1e-9)
    np.testing.assert_allclose(_second_difference(samples[1:]), np.zeros(3))  # no history yet: no correction


def test_a_restart_under_a_payload_starts_from_the_force_balance(robot: RobotModel) -> None:
    """An estimator (re)started under 2 x 10 kg starts at the force balance's offset (CoP - nominal CoM), not at
    0. Standing still the first update would find it from c'' = 0 anyway; with an untrusted accelerometer (walking:
    c'' is noisy) a zero prior stays near 0 for the first step, the force-balance prior does not."""
    truth = with_hand_payloads(robot.model, 10.0)
    q = robot.q_standing
    true_offset = pin.centerOfMass(truth, truth.createData(), q) - pin.centerOfMass(
        robot.model, robot.model.createData(), q
    )
    joints, imu, _ = static_measurement(robot, truth, q)
    noisy_accelerometer = replace(default_config(), preset="custom", r_diag=(1e-6, 1e-6, 1e3, 1e3))
    first = run_static(ComEstimator(noisy_accelerometer, robot), joints, imu, 1, t0=30.0)
    np.testing.assert_allclose(first.com_offset_m[:2], true_offset[:2], atol=2e-3)
    paper = run_static(ComEstimator(replace(noisy_accelerometer, initial_offset_from_forces=False), robot), joints,
                       imu, 1, t0=30.0)
    assert abs(paper.com_offset_m[0]) < 0.5 * true_offset[0]


def test_a_restarted_estimator_joins_the_planners_frame(robot: RobotModel) -> None:
    """Started at the standing pose while the planner plans 0.6 m ahead: the shift from the stance footholds moves
    the odometry (pelvis, feet), the filter starts over there (CoM with it, c_e from the force balance again)."""
    truth = with_hand_payloads(robot.model, 10.0)
    joints, imu, _ = static_measurement(robot, truth, robot.q_standing)
    estimator = ComEstimator(default_config(), robot)
    before = run_static(estimator, joints, imu, 3, t0=30.0)
    base = estimator.base_state
    assert base is not None
    planned = {leg: base.anchor_m[i] + np.array([0.6, -0.02, 0.0]) for i, leg in enumerate(LEG_KEYS)}
    shift = frame_shift_xy(base, planned, dict.fromkeys(LEG_KEYS, True))
    assert shift is not None
    np.testing.assert_allclose(shift, [0.6, -0.02], atol=1e-12)
    assert frame_shift_xy(base, planned, {leg: leg == "lf" for leg in LEG_KEYS}) is None  # one shared foot: no frame
    # a foot the plan has 0.27 m ahead of where it is (landed in the plan, held in the air): not counted
    astray = {**planned, "rf": planned["rf"] + np.array([0.27, 0.01, 0.0])}
    np.testing.assert_allclose(frame_shift_xy(base, astray, dict.fromkeys(LEG_KEYS, True)), [0.6, -0.02], atol=1e-12)
    assert frame_shift_xy(base, astray, {leg: leg in ("lf", "rf") for leg in LEG_KEYS}) is None  # two that disagree
    estimator.shift_xy(shift)
    after = run_static(estimator, joints, imu, 3, t0=30.03)
    np.testing.assert_allclose(after.pelvis_position_m[:2] - before.pelvis_position_m[:2], shift, atol=1e-6)
    np.testing.assert_allclose(after.com_m[:2] - before.com_m[:2], shift, atol=1e-3)
    np.testing.assert_allclose(after.com_offset_m, before.com_offset_m, atol=1e-3)
    with pytest.raises(InputError):
        estimator.shift_xy(np.array([np.nan, 0.0]))


def test_base_state_com_velocity_is_the_nominal_models(robot: RobotModel) -> None:
    """Stance legs still, an arm moving: the base stands still and the CoM moves with the arm (J_com dq, world)."""
    joints, imu, _ = static_measurement(robot, robot.model, tilted(robot, (0.0, 0.0, 0.4)))
    velocity = np.zeros(robot.n_joints)
    arm = robot.joint_index("j_arm1_1")
    velocity[arm] = 0.8
    state = BaseStateEstimator(ContactThresholds(120.0, 60.0, 0.0, 0.02, 0.0), robot).step(
        replace(joints, velocity_radps=velocity), imu)
    np.testing.assert_allclose(state.pelvis_velocity_mps, np.zeros(3), atol=1e-12)
    data = robot.model.createData()
    expected = pin.jacobianCenterOfMass(robot.model, data, tilted(robot, (0.0, 0.0, 0.4)))[:, 6 + arm] * 0.8
    assert np.linalg.norm(expected[:2]) > 1e-3  # the arm moves the CoM sideways or forward, not only up
    np.testing.assert_allclose(state.com_velocity_mps, expected, atol=1e-9)


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                      "fsmblks", "uordblks", "fordblks", "keepcost")]


def malloc_in_use_bytes() -> int:
    """Bytes the C heap (glibc malloc) has handed out and not got back: where a C extension's leak shows, which
    tracemalloc does not see."""
    try:
        mallinfo2 = ctypes.CDLL("libc.so.6").mallinfo2
    except (OSError, AttributeError):
        pytest.skip("needs glibc >= 2.33 (mallinfo2)")
    mallinfo2.restype = _MallInfo2
    gc.collect()
    info = mallinfo2()
    return int(info.uordblks + info.hblkhd)


def test_estimator_steps_hold_no_memory(robot: RobotModel) -> None:
    """The estimator keeps no history: 3000 steps (30 s) leave the C heap as it was. With eigenpy's Quaternion(R)
    on a row-major matrix (80 bytes never freed a call, two calls a step) it grew 480 kB (base_state
    .xyzw_from_rotation; the graph's estimator grew 16 kB per sim s: docs/faults_history.md, soak)."""
    joints, imu, _ = static_measurement(robot, robot.model, tilted(robot, (0.05, -0.04, 0.3)))
    estimator = ComEstimator(default_config(), robot)
    run_static(estimator, joints, imu, 200)  # warm: first allocations, caches
    before = malloc_in_use_bytes()
    estimate = run_static(estimator, joints, imu, 3000, t0=200 * TS)
    grown = malloc_in_use_bytes() - before
    assert grown < 48_000, f"the C heap grew {grown} bytes in 3000 steps"
    expected_xyzw = pin.Quaternion(pin.rpy.rpyToMatrix(0.05, -0.04, 0.3)).coeffs()
    assert np.allclose(np.abs(expected_xyzw @ estimate.pelvis_orientation_xyzw), 1.0)


def test_quaternion_of_a_rotation_is_pinocchios_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        rotation = pin.exp3(rng.normal(size=3))
        for layout in (np.ascontiguousarray(rotation), np.asfortranarray(rotation)):
            assert np.array_equal(xyzw_from_rotation(layout), pin.Quaternion(rotation).normalized().coeffs())
