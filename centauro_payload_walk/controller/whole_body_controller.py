"""Hierarchical whole-body velocity IK of CENTAURO (paper Sec. III-C, eq. (10), Table II), ROS-free.

Level 1: CoM tracking (w 1.0) + pelvis orientation (w 0.1). Level 2: the four legs (1.0), both hands (1.0) and
the upper-body posture (0.1), subject to J_1 dq_2 = J_1 dq_1*. Both levels: joint position limits as velocity
bounds over one control period, joint velocity limits, damping lambda |dq|^2. The wheels are not QP variables:
they keep the angle they had at reset (walking, not driving).

Floating base: the controller integrates its own solution (open-loop IK on the nominal model, as OpenSoT does
on the real CENTAURO). The model starts at robot_model's standing base pose with the measured (or standing)
joint angles when the controller is created or reset; every tick q_model <- integrate(q_model, dq * dt). Why
not the measured base: the joints are position-controlled by stiff PD, so the robot follows the model, and the
stance feet do not slip, so the model's world frame stays the one the simulator, planner and estimator share
(all start at q_standing). Feeding back an estimated base would close a second loop through the estimator's
noise and drift (IMU tilt, leg odometry) into every joint reference, and the payload, which the nominal model
does not know, would show up as a base error that the IK would "correct" by moving the real CoM. Measured
signals only initialise the posture. Ground truth is never used.

A leg task is the foot's contact point plus its tilt (the direction of the foot frame's z axis, latched with
the hold targets): the simulator's feet are spheres (locked wheels), so a foot that tilts rolls away from its point
even though the contact frame of the nominal model stays put. Position (3) + tilt (2) uses all five leg joints.
Stance feet hold the point where they touched down (the planner's foot position at the first stance tick);
swing feet follow the planner. Without a reference, or with one older than `reference_timeout_s`, the
controller holds: CoM, pelvis orientation and feet keep the model's values of the moment the hold began
(the arms still go to their commanded target).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from centauro_payload_walk.controller.arm_target import ArmTarget
from centauro_payload_walk.controller.config import ControllerConfig
from centauro_payload_walk.controller.kinematics import Kinematics
from centauro_payload_walk.controller.qp import build_problem, level_solver
from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.controller.tasks import (
    ComTask,
    FrameAxisTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
    RelativePoseTask,
)
from centauro_payload_walk.errors import ConfigError, InputError
from centauro_payload_walk.qp_solver import QpResult
from centauro_payload_walk.robot_model import (
    ARM_JOINTS,
    BASE_FRAME,
    CONTACT_FRAMES,
    HAND_FRAMES,
    IMU_FRAME,
    LEG_KEYS,
    UPPER_BODY_JOINTS,
    WHEEL_JOINTS,
    RobotModel,
)
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand

ARM_TARGET_JOINTS = ("torso_yaw", *ARM_JOINTS)  # what ~/arm_reference may set (the hands' kinematic chains)
_ACTIVE_TOLERANCE = 1e-7  # rad/s: a variable this close to a bound counts as an active limit


@dataclass(frozen=True)
class ControllerStats:
    """The last cycle, for /diagnostics."""

    stamp_s: float
    cycle_time_s: float  # kinematics + both QPs + integration
    tracking: bool  # False while holding (no or stale reference)
    level1_status: str
    level2_status: str
    level1_iterations: int
    level2_iterations: int
    active_position_limits: int  # joints whose velocity bound comes from a position limit and is reached
    active_velocity_limits: int  # joints at their velocity limit
    com_error_m: float  # |c_ref - c| of the model before the step
    hierarchy_residual: float  # max |J_1 dq_2 - J_1 dq_1*|


@dataclass(frozen=True)
class HierarchySolution:
    """One tick's two levels: QP results and velocities over nv (wheels zero)."""

    level1: QpResult
    level2: QpResult
    dq1: np.ndarray = field(repr=False)  # (nv,) dq_1*
    dq2: np.ndarray = field(repr=False)  # (nv,) dq_2, the velocity that is integrated and commanded
    j1: np.ndarray = field(repr=False)  # (6, nv) level-1 Jacobian [CoM; pelvis angular velocity]
    com_error_m: float  # |c_ref - c| of the model before the step
    active_position_limits: int
    active_velocity_limits: int


class WholeBodyController:
    """Call `step` once per control period with the latest planner reference; it returns the joint command."""

    def __init__(self, config: ControllerConfig, robot: RobotModel) -> None:
        self._robot = robot
        self._config = self._checked_config(config)
        self._kin = Kinematics(robot)
        self._reference_kin = Kinematics(robot)  # FK of the arm target, for the hand references
        wheels = {robot.joint_index(name) for name in WHEEL_JOINTS}
        joints = [i for i in range(robot.n_joints) if i not in wheels]
        self._joint_indices = np.array(joints)  # actuated joints that are QP variables
        self._columns = np.concatenate([np.arange(6), 6 + self._joint_indices])  # QP variables within nv
        limited = robot.has_position_limits[self._joint_indices]
        self._q_lower = np.where(limited, robot.joint_lower_rad[self._joint_indices], -np.inf)
        self._q_upper = np.where(limited, robot.joint_upper_rad[self._joint_indices], np.inf)
        self._v_max = robot.joint_velocity_limit[self._joint_indices]

        base = robot.frame_id(BASE_FRAME)
        self._imu_frame = robot.frame_id(IMU_FRAME)
        self._com_task = ComTask()
        self._pelvis_task = FrameOrientationTask("pelvis_orientation", base)
        self._foot_tasks = {
            leg: FramePositionTask(f"foot_{leg}", robot.frame_id(CONTACT_FRAMES[leg])) for leg in LEG_KEYS
        }
        self._tilt_tasks = {
            leg: FrameAxisTask(f"foot_tilt_{leg}", robot.frame_id(CONTACT_FRAMES[leg])) for leg in LEG_KEYS
        }
        self._hand_tasks = {
            side: RelativePoseTask(f"hand_{side}", robot.frame_id(frame), base) for side, frame in HAND_FRAMES.items()
        }
        self._arm_indices = np.array([robot.joint_index(name) for name in ARM_TARGET_JOINTS])
        self._posture_indices = np.array([robot.joint_index(name) for name in UPPER_BODY_JOINTS])
        self._posture_task = PostureTask("upper_body", tuple(int(i) for i in self._posture_indices), robot.nv)

        self._tracking = False
        self._stance_point_m: dict[str, np.ndarray | None] = {}  # latched stance target; None while swinging
        self._realignments = 0
        n = len(self._columns)
        self._level1 = level_solver(n, 0)
        self._level2 = level_solver(n, self._com_task.size + self._pelvis_task.size)
        self.reset()

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @property
    def stats(self) -> ControllerStats:
        return self._stats

    @property
    def last_solution(self) -> HierarchySolution | None:
        return self._last_solution

    @property
    def model_configuration(self) -> np.ndarray:
        """(nq,) the controller's integrated model state."""
        return self._q.copy()

    @property
    def qp_sizes(self) -> dict[str, int]:
        return {
            "variables": len(self._columns),
            "level1_task_rows": self._com_task.size + self._pelvis_task.size,
            "level2_task_rows": 6 * len(self._foot_tasks) + 6 * len(self._hand_tasks) + self._posture_task.size,
            "level2_equalities": self._level2.n_equalities,
            "bounds_per_level": len(self._columns),
        }

    def orientation_discrepancy_rad(self, imu: ImuSample) -> float:
        """Angle between the measured IMU orientation and the model's: how far the robot is from the model."""
        x, y, z, w = imu.orientation_xyzw
        measured = pin.Quaternion(w, x, y, z).toRotationMatrix()
        model = self._kin.placement(self._imu_frame).rotation
        return float(np.linalg.norm(pin.log3(model.T @ measured)))

    def set_config(self, config: ControllerConfig) -> None:
        self._config = self._checked_config(config)

    def reset(self, joint_positions: np.ndarray | None = None) -> None:
        """Model back to the standing base pose with `joint_positions` (39,), or the standing joints if None."""
        q = self._robot.q_standing.copy()
        if joint_positions is not None:
            joints = np.asarray(joint_positions, dtype=float)
            if joints.shape != (self._robot.n_joints,) or not np.all(np.isfinite(joints)):
                raise InputError(f"joint_positions must be a finite ({self._robot.n_joints},) vector")
            q[7:] = joints
            active = 7 + self._joint_indices
            q[active] = np.clip(q[active], self._q_lower, self._q_upper)
        self._q = q
        self._kin.update(q)
        self._arm_target = ArmTarget(
            ARM_TARGET_JOINTS,
            self._robot.joint_lower_rad[self._arm_indices],
            self._robot.joint_upper_rad[self._arm_indices],
            q[7 + self._arm_indices],
        )
        self._head_rad = q[7 + self._posture_indices[len(ARM_TARGET_JOINTS) :]].copy()
        self._enter_hold()
        self._level1.reset()
        self._level2.reset()
        self._stats = ControllerStats(0.0, 0.0, False, "not run", "not run", 0, 0, 0, 0, 0.0, 0.0)
        self._last_solution: HierarchySolution | None = None

    def set_arm_target(self, names: Sequence[str], positions_rad: Sequence[float] | np.ndarray) -> None:
        """Goal pose of (a subset of) torso_yaw + arm joints; raises InputError (nothing changes) if invalid."""
        self._arm_target.set_goal(names, positions_rad)

    def step(self, time_s: float, reference: ControllerReference | None) -> JointCommand:
        """One control period: the command (all 39 joints) for the tick at `time_s` [s, sim time]."""
        start = time.perf_counter()
        if not np.isfinite(time_s):
            raise InputError("time_s is NaN or inf")
        cfg = self._config
        tracking = reference is not None and abs(time_s - reference.stamp_s) <= cfg.reference_timeout_s
        if reference is not None and tracking:
            self._set_reference_targets(reference)
        elif self._tracking:
            self._enter_hold()
        self._tracking = tracking
        self._arm_target.advance(cfg.control_period_s, cfg.arm_velocity_cap_radps)
        self._set_upper_body_targets()

        solution = self._solve()
        self._last_solution = solution
        self._q = pin.integrate(self._robot.model, self._q, solution.dq2 * cfg.control_period_s)
        active = 7 + self._joint_indices
        self._q[active] = np.clip(self._q[active], self._q_lower, self._q_upper)  # round-off only
        self._kin.update(self._q)
        self._stats = ControllerStats(
            stamp_s=float(time_s),
            cycle_time_s=time.perf_counter() - start,
            tracking=tracking,
            level1_status=solution.level1.status,
            level2_status=solution.level2.status,
            level1_iterations=solution.level1.iterations,
            level2_iterations=solution.level2.iterations,
            active_position_limits=solution.active_position_limits,
            active_velocity_limits=solution.active_velocity_limits,
            com_error_m=solution.com_error_m,
            hierarchy_residual=float(np.max(np.abs(solution.j1 @ (solution.dq2 - solution.dq1)))),
        )
        return JointCommand(
            stamp_s=float(time_s),
            names=self._robot.joint_names,
            position_rad=self._q[7:].copy(),
            velocity_radps=solution.dq2[6:].copy(),
        )

    def _solve(self) -> HierarchySolution:
        """Level 1, then level 2 under J_1 dq_2 = J_1 dq_1*; a failed level falls back to the one above (or 0)."""
        cfg = self._config
        kin = self._kin
        com = self._com_task.term(kin, cfg.weight_com, cfg.gain_com)
        pelvis = self._pelvis_task.term(kin, cfg.weight_pelvis_orientation, cfg.gain_pelvis_orientation)
        leg_tasks = [*self._foot_tasks.values(), *self._tilt_tasks.values()]
        level2_terms = [task.term(kin, cfg.weight_legs, cfg.gain_legs) for task in leg_tasks]
        level2_terms += [task.term(kin, cfg.weight_arms, cfg.gain_arms) for task in self._hand_tasks.values()]
        level2_terms.append(self._posture_task.term(kin, cfg.weight_upper_body, cfg.gain_upper_body))

        lower, upper, from_position_low, from_position_high = self._velocity_bounds()
        first = self._level1.solve(build_problem([com, pelvis], self._columns, cfg.damping, lower, upper))
        dq1 = np.clip(first.x if first.solved else np.zeros_like(lower), lower, upper)
        j1 = np.vstack([com.jacobian, pelvis.jacobian])  # (6, nv)
        j1_qp = j1[:, self._columns]
        second = self._level2.solve(
            build_problem(level2_terms, self._columns, cfg.damping, lower, upper, j1_qp, j1_qp @ dq1)
        )
        dq2 = np.clip(second.x, lower, upper) if second.solved else dq1

        joint_dq = dq2[6:]
        at_low = joint_dq <= lower[6:] + _ACTIVE_TOLERANCE
        at_high = joint_dq >= upper[6:] - _ACTIVE_TOLERANCE
        dq1_full, dq2_full = np.zeros(self._robot.nv), np.zeros(self._robot.nv)  # wheels stay at zero
        dq1_full[self._columns] = dq1
        dq2_full[self._columns] = dq2
        return HierarchySolution(
            level1=first,
            level2=second,
            dq1=dq1_full,
            dq2=dq2_full,
            j1=j1,
            com_error_m=float(np.linalg.norm(com.error)),
            active_position_limits=int(np.sum(at_low & from_position_low) + np.sum(at_high & from_position_high)),
            active_velocity_limits=int(np.sum(at_low & ~from_position_low) + np.sum(at_high & ~from_position_high)),
        )

    def _checked_config(self, config: ControllerConfig) -> ControllerConfig:
        if not isinstance(config, ControllerConfig):
            raise ConfigError("config", f"expected a ControllerConfig, got {type(config).__name__}")
        return config

    def _velocity_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """QP bounds (n,) (free-flyer unbounded) and, per joint, whether a position limit set the lower/upper bound."""
        cfg = self._config
        v_max = cfg.velocity_limit_scale * self._v_max
        q = self._q[7 + self._joint_indices]
        from_lower = (self._q_lower - q) / cfg.control_period_s
        from_upper = (self._q_upper - q) / cfg.control_period_s
        # clipping to +-v_max keeps lower <= upper even if a joint starts outside its range: it is pulled back in
        joint_lower = np.clip(from_lower, -v_max, v_max)
        joint_upper = np.clip(from_upper, -v_max, v_max)
        lower = np.concatenate([np.full(6, -np.inf), joint_lower])
        upper = np.concatenate([np.full(6, np.inf), joint_upper])
        return lower, upper, from_lower > -v_max, from_upper < v_max

    def _enter_hold(self) -> None:
        """Targets = the model now: CoM, pelvis orientation, every foot (point and tilt) latched where it is."""
        self._tracking = False
        kin = self._kin
        self._com_task.set_target(kin.com_m, np.zeros(3))
        self._pelvis_task.set_target(kin.placement(self._robot.frame_id(BASE_FRAME)).rotation, np.zeros(3))
        for leg, task in self._foot_tasks.items():
            point = task.position_m(kin)
            self._stance_point_m[leg] = point
            task.set_target(point, np.zeros(3))
            self._tilt_tasks[leg].set_target(self._tilt_tasks[leg].direction(kin), np.zeros(3))

    @property
    def realignments(self) -> int:
        """How often the model was shifted onto a reference's frame (see `_realign`)."""
        return self._realignments

    def _realign(self, reference: ControllerReference) -> None:
        """A planner that (re)started from the measured stance plans in a frame of its own: its stance footholds
        are where the feet are, shifted by how far the old frame had drifted. Dragging the held stance feet there
        would push the robot over; the floating base of the model (and what it holds) is shifted instead, by the
        mean difference of the stance feet both hold. The joints, hence the command, do not move."""
        held = {leg: point for leg, point in self._stance_point_m.items()
                if point is not None and reference.in_contact[leg]}
        if len(held) < 2:
            return
        shift = np.mean([reference.foot_position_m[leg] - point for leg, point in held.items()], axis=0)
        if float(np.linalg.norm(shift)) <= self._config.realign_threshold_m:
            return
        self._q[:3] += shift
        self._kin.update(self._q)
        for leg, point in held.items():
            self._stance_point_m[leg] = point + shift
        self._realignments += 1

    def _set_reference_targets(self, reference: ControllerReference) -> None:
        self._realign(reference)
        self._com_task.set_target(reference.com_position_m, reference.com_velocity_mps)
        x, y, z, w = reference.pelvis_orientation_xyzw
        rotation = pin.Quaternion(w, x, y, z).toRotationMatrix()
        self._pelvis_task.set_target(rotation, reference.pelvis_angular_velocity_radps)
        for leg, task in self._foot_tasks.items():
            if reference.in_contact[leg]:
                point = self._stance_point_m[leg]
                if point is None:  # touchdown: hold the planner's foothold from now on
                    point = reference.foot_position_m[leg].copy()
                    self._stance_point_m[leg] = point
                task.set_target(point, np.zeros(3))
            else:
                self._stance_point_m[leg] = None
                task.set_target(reference.foot_position_m[leg], reference.foot_velocity_mps[leg])

    def _set_upper_body_targets(self) -> None:
        arm = self._arm_target
        self._posture_task.set_target(
            np.concatenate([arm.position_rad, self._head_rad]),
            np.concatenate([arm.velocity_radps, np.zeros_like(self._head_rad)]),
        )
        q_ref = self._q.copy()
        q_ref[7 + self._arm_indices] = arm.position_rad
        self._reference_kin.update(q_ref)
        arm_columns = 6 + self._arm_indices
        for task in self._hand_tasks.values():
            placement = task.relative_placement(self._reference_kin)
            hand_velocity = task.jacobian(self._reference_kin)[:, arm_columns] @ arm.velocity_radps
            task.set_target(placement, hand_velocity)
