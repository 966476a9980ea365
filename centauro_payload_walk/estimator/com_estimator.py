"""The CoM estimator of paper Sec. III-B: measurements, contact forces, leg odometry and the Kalman filter (ROS-free).

One `step` per estimator period T_s (0.01 s). Per step:
1. world_R_pelvis from the IMU orientation; forward kinematics of the nominal model at the measured joints.
2. Base velocity from the feet that were in stance (their contact points do not move).
3. Contact forces, eq. (9), for all four feet -> stance hysteresis -> forces over the stance feet only.
4. Leg odometry: base position from the feet kept in stance; the nominal CoM c = model CoM at that pose.
5. CoP u_c = force-weighted mean of the stance contact points; c'' = world_R_imu * f_imu - g + lever term (below).
6. Kalman predict (with the previous u_c) and update with y = [c, c''].

The IMU measures the pelvis, not the CoM: c'' = a_imu + d^2/dt^2 (c - p_imu), the second difference over the last
three steps of the CoM-from-IMU vector (world axes, nominal model at the measured joints and orientation). The paper
takes a_imu as c''; the two differ while the trunk moves over still feet or rocks (alpha x r at the IMU). Measured
in test-1 (50 ms means): pelvis 1.1-1.3x the CoM acceleration in weight shifts, up to 0.5 m/s^2 apart.

A step is computed on copies of the state and committed only when it produced a finite estimate, so bad input
raises InputError and leaves the estimator exactly as it was.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError, ModelError
from centauro_payload_walk.estimator.config import EstimatorConfig
from centauro_payload_walk.estimator.contact_forces import ContactForceSolver, center_of_pressure, update_stance
from centauro_payload_walk.estimator.estimate import ComEstimate
from centauro_payload_walk.estimator.kalman import FilterState, OffsetKalmanFilter
from centauro_payload_walk.estimator.leg_odometry import LegOdometryState, update_leg_odometry
from centauro_payload_walk.robot_model import (
    BASE_FRAME,
    CONTACT_FRAMES,
    GRAVITY_MPS2,
    HAND_FRAMES,
    IMU_FRAME,
    LEG_KEYS,
    RobotModel,
    foot_positions,
)
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample

_GRAVITY_WORLD = np.array([0.0, 0.0, -GRAVITY_MPS2])
_INITIAL_VELOCITY_STD_MPS = 0.05  # the robot starts (and is reset) at rest


@dataclass(frozen=True)
class _State:
    stamp_s: float
    filter: FilterState
    odometry: LegOdometryState
    in_stance: np.ndarray = field(repr=False)  # (4,) bool, LEG_KEYS order
    cop_m: np.ndarray = field(repr=False)  # (3,) last defined CoP (held while airborne)
    base_velocity_mps: np.ndarray = field(repr=False)  # (3,) world
    lever_m: tuple[tuple[float, np.ndarray], ...] = ()  # last <= 2 (stamp, CoM - IMU (3,) world axes), newest last


class ComEstimator:
    """Estimates the nominal CoM, its velocity and the CoM offset c_e from joint states and the pelvis IMU."""

    def __init__(self, config: EstimatorConfig, robot: RobotModel) -> None:
        self._robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._contact_ids = [robot.frame_id(CONTACT_FRAMES[leg]) for leg in LEG_KEYS]
        self._imu_id = robot.frame_id(IMU_FRAME)
        self._hand_ids = {side: robot.frame_id(frame) for side, frame in HAND_FRAMES.items()}
        self._pelvis_R_imu = self._imu_mounting(robot)  # (3, 3)
        standing = foot_positions(robot, self._data, robot.q_standing)
        self._standing_anchors_m = np.array([standing[leg] for leg in LEG_KEYS])  # (4, 3)
        self._standing_base_m = np.array(robot.q_standing[:3])
        self._names: tuple[str, ...] = ()
        self._order = np.arange(robot.n_joints)  # sample index of each robot joint, for `_names`
        self._state: _State | None = None
        self.set_config(config)

    @property
    def config(self) -> EstimatorConfig:
        return self._config

    def set_config(self, config: EstimatorConfig) -> None:
        """Swap noise, LIPM height and thresholds; the filter keeps its state and covariance."""
        omega = float(np.sqrt(GRAVITY_MPS2 / config.com_height_m))
        self._filter = OffsetKalmanFilter(
            omega, config.period_s, config.process_noise_diag, config.measurement_noise_diag
        )
        self._forces = ContactForceSolver(config.contact_base_row_weight)
        self._config = config

    def reset(self) -> None:
        """Back to the start state: filter re-initialised at the next step, feet at their standing positions."""
        self._state = None

    def step(self, joints: JointStateSample, imu: ImuSample) -> ComEstimate:
        """One estimator period. Raises InputError (state unchanged) for stale, out-of-order or incomplete input."""
        previous = self._state
        if previous is not None and joints.stamp_s <= previous.stamp_s:
            raise InputError(f"joint state at {joints.stamp_s:.4f} s is not newer than the last step")
        age_s = joints.stamp_s - imu.stamp_s
        if abs(age_s) > self._config.max_imu_age_s:
            raise InputError(f"IMU sample is {age_s * 1e3:.1f} ms off the joint state (stale)")
        order = self._joint_order(joints.names)
        position = joints.position_rad[order]
        velocity = joints.velocity_radps[order]
        torque = joints.effort_nm[order]

        world_R_imu = rotation_from_xyzw(imu.orientation_xyzw)
        world_R_pelvis = world_R_imu @ self._pelvis_R_imu.T
        omega_pelvis = self._pelvis_R_imu @ imu.angular_velocity_radps  # (3,) pelvis frame
        quat_xyzw = pin.Quaternion(world_R_pelvis).normalized().coeffs().copy()

        model, data = self._model, self._data
        q = np.concatenate([np.zeros(3), quat_xyzw, position])  # base at the origin: offsets, not positions
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        com_from_base = pin.centerOfMass(model, data, pin.POSITION, False).copy()
        offsets = np.array([data.oMf[i].translation for i in self._contact_ids])  # (4, 3) world axes
        jacobians = np.array(
            [pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in self._contact_ids]
        )  # (4, 3, nv)

        was_stance = previous.in_stance if previous is not None else np.ones(4, dtype=bool)
        omega_world = world_R_pelvis @ omega_pelvis
        base_velocity = self._base_velocity(previous, was_stance, offsets, jacobians, velocity, omega_world)
        v = np.concatenate([world_R_pelvis.T @ base_velocity, omega_pelvis, velocity])
        h = pin.nonLinearEffects(model, data, q, v)

        forces = self._forces.solve(jacobians, h, torque, np.ones(4, dtype=bool))
        in_stance = update_stance(
            was_stance, forces[:, 2], self._config.contact_force_on_n, self._config.contact_force_off_n
        )
        if not in_stance.all():
            forces = self._forces.solve(jacobians, h, torque, in_stance)

        odometry_before = (
            previous.odometry
            if previous is not None
            else LegOdometryState(base_position_m=self._standing_base_m, anchors_m=self._standing_anchors_m)
        )
        odometry = update_leg_odometry(odometry_before, offsets, was_stance & in_stance)
        feet_m = odometry.base_position_m + offsets
        com_nominal = odometry.base_position_m + com_from_base
        cop = center_of_pressure(feet_m, forces[:, 2], in_stance)
        if cop is None:
            cop = previous.cop_m if previous is not None else np.append(com_nominal[:2], 0.0)
        lever = com_from_base - data.oMf[self._imu_id].translation
        lever_history = (*(previous.lever_m if previous is not None else ()), (joints.stamp_s, lever))
        accel_world = world_R_imu @ imu.linear_acceleration_mps2 + _GRAVITY_WORLD + _second_difference(lever_history)
        y = np.concatenate([com_nominal[:2], accel_world[:2]])

        if previous is None:
            r, offset_std = self._config.measurement_noise_diag, self._config.initial_offset_std_m
            velocity_std = _INITIAL_VELOCITY_STD_MPS
            std = (np.sqrt(r[0]), np.sqrt(r[1]), velocity_std, velocity_std, offset_std, offset_std)
            offset = np.zeros(2)
            if self._config.initial_offset_from_forces and in_stance.sum() >= 3:
                # quasi-static: the CoP of the contact forces is the true CoM's ground projection
                offset = cop[:2] - com_nominal[:2]
            prior = OffsetKalmanFilter.initial_state(com_nominal[:2], std, offset)
        else:
            prior = self._filter.predict(previous.filter, previous.cop_m[:2])
        posterior = self._filter.update(prior, y, cop[:2])

        estimate = ComEstimate(
            stamp_s=joints.stamp_s,
            com_m=np.append(posterior.com_xy_m + posterior.offset_xy_m, com_nominal[2]),
            com_nominal_m=np.append(posterior.com_xy_m, com_nominal[2]),
            com_offset_m=np.append(posterior.offset_xy_m, 0.0),
            com_velocity_mps=np.append(posterior.com_velocity_xy_mps, 0.0),
            cop_m=cop,
            contact_force_n={leg: forces[i] for i, leg in enumerate(LEG_KEYS)},
            in_stance={leg: bool(in_stance[i]) for i, leg in enumerate(LEG_KEYS)},
            pelvis_position_m=odometry.base_position_m,
            pelvis_orientation_xyzw=quat_xyzw,
            base_linear_velocity_mps=base_velocity,
            base_angular_velocity_radps=omega_pelvis,
            covariance_trace=float(np.trace(posterior.p)),
            hand_position_m={side: data.oMf[i].translation for side, i in self._hand_ids.items()},
        )  # validates finiteness before anything is committed
        self._state = _State(
            stamp_s=joints.stamp_s,
            filter=posterior,
            odometry=odometry,
            in_stance=in_stance,
            cop_m=estimate.cop_m,
            base_velocity_mps=base_velocity,
            lever_m=lever_history[-2:],
        )
        return estimate

    @staticmethod
    def _base_velocity(
        previous: _State | None,
        stance: np.ndarray,
        offsets: np.ndarray,
        jacobians: np.ndarray,
        joint_velocity: np.ndarray,
        omega_world: np.ndarray,
    ) -> np.ndarray:
        """Pelvis velocity (3,) world, such that the stance contact points stand still (mean over stance feet)."""
        if not stance.any():
            return previous.base_velocity_mps if previous is not None else np.zeros(3)
        foot_from_joints = jacobians[stance][:, :, 6:] @ joint_velocity  # (m, 3)
        return np.mean(-np.cross(omega_world, offsets[stance]) - foot_from_joints, axis=0)

    def _joint_order(self, names: tuple[str, ...]) -> np.ndarray:
        """Index into the sample of each robot joint (cached for the last name list seen)."""
        if names != self._names:
            lookup = {name: i for i, name in enumerate(names)}
            missing = [n for n in self._robot.joint_names if n not in lookup]
            if missing:
                raise InputError(f"joint state lacks {len(missing)} joints, e.g. {missing[:3]}")
            self._order = np.array([lookup[n] for n in self._robot.joint_names])
            self._names = names
        return self._order

    @staticmethod
    def _imu_mounting(robot: RobotModel) -> np.ndarray:
        """pelvis_R_imu (3, 3): the IMU frame must be rigidly attached to the pelvis (free-flyer) body."""
        imu = robot.model.frames[robot.frame_id(IMU_FRAME)]
        pelvis = robot.model.frames[robot.frame_id(BASE_FRAME)]
        if imu.parentJoint != pelvis.parentJoint:
            raise ModelError(f"{IMU_FRAME} is not on the {BASE_FRAME} body")
        return np.asarray(pelvis.placement.rotation.T @ imu.placement.rotation)


def _second_difference(history: tuple[tuple[float, np.ndarray], ...]) -> np.ndarray:
    """d^2/dt^2 (3,) of the newest three (stamp, vector) samples (zero until three exist)."""
    if len(history) < 3:
        return np.zeros(3)
    (t0, r0), (t1, r1), (t2, r2) = history[-3:]
    return 2.0 * ((r2 - r1) / (t2 - t1) - (r1 - r0) / (t1 - t0)) / (t2 - t0)


def rotation_from_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """world_R_body (3, 3) of a quaternion (x, y, z, w), normalised."""
    x, y, z, w = (float(v) for v in quat_xyzw)
    return np.asarray(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())
