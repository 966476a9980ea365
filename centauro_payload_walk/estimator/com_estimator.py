"""The CoM estimator of paper Sec. III-B: measurements, contact forces, leg odometry and the Kalman filter (ROS-free).

One `step` per estimator period T_s (0.01 s). Per step:
1.-4. The base state (estimator.base_state, shared with the controller): IMU orientation, base velocity, contact
   forces of eq. (9) with stance hysteresis, leg odometry; the nominal CoM c = model CoM at that pose.
5. CoP = force-weighted mean of the stance contact points; the LIPM's u_c = the stance forces' ZMP on the plane at
   the CoP's height (contact_forces.zmp_on_plane: the CoP on one height, not across a step);
   c'' = world_R_imu * f_imu - g + lever term (below).
6. Kalman predict (with the previous u_c) and update with y = [c, c''].

The IMU measures the pelvis, not the CoM: c'' = a_imu + d^2/dt^2 (c - p_imu), the second difference over the last
three steps of the CoM-from-IMU vector (world axes, nominal model at the measured joints and orientation). The paper
takes a_imu as c''; the two differ while the trunk moves over still feet or rocks (alpha x r at the IMU). Measured
in test-1 (50 ms means): pelvis 1.1-1.3x the CoM acceleration in weight shifts, up to 0.5 m/s^2 apart.

Bad input raises InputError and leaves the estimator exactly as it was (the base state checks it first).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.estimator.base_state import BaseState, BaseStateEstimator, ContactThresholds
from centauro_payload_walk.estimator.config import EstimatorConfig
from centauro_payload_walk.estimator.contact_forces import center_of_pressure, zmp_on_plane
from centauro_payload_walk.estimator.estimate import ComEstimate
from centauro_payload_walk.estimator.kalman import FilterState, OffsetKalmanFilter
from centauro_payload_walk.robot_model import GRAVITY_MPS2, LEG_KEYS, RobotModel
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample

_GRAVITY_WORLD = np.array([0.0, 0.0, -GRAVITY_MPS2])
_INITIAL_VELOCITY_STD_MPS = 0.05  # the robot starts (and is reset) at rest


@dataclass(frozen=True)
class _State:
    stamp_s: float
    filter: FilterState
    cop_m: np.ndarray = field(repr=False)  # (3,) last defined CoP (held while airborne)
    pivot_m: np.ndarray = field(repr=False)  # (3,) last defined ZMP of the stance forces (zmp_on_plane): u_c
    lever_m: tuple[tuple[float, np.ndarray], ...] = ()  # last <= 2 (stamp, CoM - IMU (3,) world axes), newest last


def contact_thresholds(config: EstimatorConfig) -> ContactThresholds:
    """The base-state settings of an estimator configuration; its leg odometry keeps every stance foot, weighted by
    load with odometry_full_load_n (one value with the controller's, config/shared.yaml: the planner's frame and the
    controller's model weighted alike; docs/tracking_history.md, "stance feet by their load")."""
    return ContactThresholds(config.contact_force_on_n, config.contact_force_off_n, config.contact_base_row_weight,
                             config.max_imu_age_s, config.odometry_full_load_n)


class ComEstimator:
    """Estimates the nominal CoM, its velocity and the CoM offset c_e from joint states and the pelvis IMU."""

    def __init__(self, config: EstimatorConfig, robot: RobotModel) -> None:
        self._base = BaseStateEstimator(contact_thresholds(config), robot)
        self._state: _State | None = None
        self.set_config(config)

    @property
    def config(self) -> EstimatorConfig:
        return self._config

    @property
    def base_state(self) -> BaseState | None:
        """The base state of the last step (None before the first)."""
        return self._base_state if self._state is not None else None

    def set_config(self, config: EstimatorConfig) -> None:
        """Swap noise, LIPM height and thresholds; the filter keeps its state and covariance."""
        omega = float(np.sqrt(GRAVITY_MPS2 / config.com_height_m))
        self._filter = OffsetKalmanFilter(
            omega, config.period_s, config.process_noise_diag, config.measurement_noise_diag
        )
        self._base.set_thresholds(contact_thresholds(config))
        self._config = config

    def reset(self) -> None:
        """Back to the start state: filter re-initialised at the next step, feet at their standing positions."""
        self._state = None
        self._base.reset()

    def shift_xy(self, offset_m: np.ndarray) -> None:
        """Move the world frame in the plane by `offset_m` (2,) (join a running graph's frame after a restart):
        the odometry moves, the filter starts over at the next step from it (c_e again from the force balance)."""
        self._base.shift_xy(offset_m)
        self._state = None

    def step(self, joints: JointStateSample, imu: ImuSample) -> ComEstimate:
        """One estimator period. Raises InputError (state unchanged) for stale, out-of-order or incomplete input."""
        previous = self._state
        base = self._base.step(joints, imu)  # validates the input before anything changes
        in_stance = base.in_stance
        com_nominal = base.pelvis_position_m + base.com_from_pelvis_m
        cop = center_of_pressure(base.foot_position_m, base.contact_force_n[:, 2], in_stance)
        if cop is None:
            cop = previous.cop_m if previous is not None else np.append(com_nominal[:2], 0.0)
            pivot = previous.pivot_m if previous is not None else cop
        else:
            pivot = zmp_on_plane(cop, base.foot_position_m, base.contact_force_n, in_stance)
        lever = base.com_from_pelvis_m - base.imu_from_pelvis_m
        lever_history = (*(previous.lever_m if previous is not None else ()), (joints.stamp_s, lever))
        world_R_imu = base.world_R_pelvis @ self._base.pelvis_R_imu
        accel_world = world_R_imu @ imu.linear_acceleration_mps2 + _GRAVITY_WORLD + _second_difference(lever_history)
        y_measured = np.concatenate([com_nominal[:2], accel_world[:2]])

        if previous is None:
            r, offset_std = self._config.measurement_noise_diag, self._config.initial_offset_std_m
            velocity_std = _INITIAL_VELOCITY_STD_MPS
            std = (np.sqrt(r[0]), np.sqrt(r[1]), velocity_std, velocity_std, offset_std, offset_std)
            offset = np.zeros(2)
            if self._config.initial_offset_from_forces and in_stance.sum() >= 3:
                # quasi-static: the contact forces' ZMP is the true CoM's ground projection
                offset = pivot[:2] - com_nominal[:2]
            prior = OffsetKalmanFilter.initial_state(com_nominal[:2], std, offset)
        else:
            prior = self._filter.predict(previous.filter, previous.pivot_m[:2])
        posterior = self._filter.update(prior, y_measured, pivot[:2])

        estimate = ComEstimate(
            stamp_s=joints.stamp_s,
            com_m=np.append(posterior.com_xy_m + posterior.offset_xy_m, com_nominal[2]),
            com_nominal_m=np.append(posterior.com_xy_m, com_nominal[2]),
            com_offset_m=np.append(posterior.offset_xy_m, 0.0),
            com_velocity_mps=np.append(posterior.com_velocity_xy_mps, 0.0),
            com_acceleration_mps2=accel_world,
            cop_m=cop,
            contact_force_n={leg: base.contact_force_n[i] for i, leg in enumerate(LEG_KEYS)},
            in_stance={leg: bool(in_stance[i]) for i, leg in enumerate(LEG_KEYS)},
            pelvis_position_m=base.pelvis_position_m,
            pelvis_orientation_xyzw=base.pelvis_orientation_xyzw,
            base_linear_velocity_mps=base.pelvis_velocity_mps,
            base_angular_velocity_radps=base.angular_velocity_radps,
            covariance_trace=float(np.trace(posterior.p)),
            hand_position_m=base.hand_from_pelvis_m,
        )  # validates finiteness
        self._base_state = base
        self._state = _State(
            stamp_s=joints.stamp_s,
            filter=posterior,
            cop_m=estimate.cop_m,
            pivot_m=pivot,
            lever_m=lever_history[-2:],
        )
        return estimate


def _second_difference(history: tuple[tuple[float, np.ndarray], ...]) -> np.ndarray:
    """d^2/dt^2 (3,) of the newest three (stamp, vector) samples (zero until three exist)."""
    if len(history) < 3:
        return np.zeros(3)
    (t0, r0), (t1, r1), (t2, r2) = history[-3:]
    return 2.0 * ((r2 - r1) / (t2 - t1) - (r1 - r0) / (t1 - t0)) / (t2 - t0)
