"""The floating base from what the robot measures: IMU orientation + stance-leg odometry (ROS-free).

One implementation for the CoM estimator (100 Hz) and the whole-body controller (200 Hz, its own instance fed from
its own /joint_states and /imu/data: it has the estimate of the very tick it commands, and keeps it when the
estimator process dies). Per step:
1. world_R_pelvis from the IMU orientation; forward kinematics of the nominal model at the measured joints.
2. Base velocity from the feet that were in stance (their contact points do not move).
3. Contact forces, eq. (9), for all four feet -> stance hysteresis -> forces over the stance feet only.
4. Leg odometry: base position from the contact frames of the feet kept in stance; a foot that touches down is
   anchored where it landed; with `odometry_full_load_n` each kept foot counts by its load and a light one's anchor
   follows the base (`load_weights`, leg_odometry.update_leg_odometry).

Bad input raises InputError before anything changes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError, ModelError
from centauro_payload_walk.estimator.contact_forces import ContactForceSolver, update_stance
from centauro_payload_walk.estimator.leg_odometry import LegOdometryState, update_leg_odometry
from centauro_payload_walk.geometry2d import near_median
from centauro_payload_walk.robot_model import (
    BASE_FRAME,
    CONTACT_FRAMES,
    HAND_FRAMES,
    IMU_FRAME,
    LEG_KEYS,
    RobotModel,
    foot_positions,
)
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample
from centauro_payload_walk.validation import finite_array

# Feet whose planned-minus-measured position differs from the others' median by more than this do not count in a
# frame join (`frame_shift_xy`); stance footholds measured at different landings disagree by up to ~6 cm (drift)
JOIN_AGREEMENT_M = 0.08
# A gap this long between two steps (the estimator or controller paused or starved, its queued joint states
# dropped) can hide a whole step: a foot in stance before and after it may have lifted off and landed elsewhere
# meanwhile (a planner at rest lands the swing in progress; a swing takes t_swing_s, 1 s). After such a gap a foot
# kept in stance anchors the base only if its old anchor agrees with the others' (`feet_still_anchored`)
ODOMETRY_GAP_S = 0.1
_ALL_FEET = np.ones(len(LEG_KEYS), dtype=bool)
_ALL_FEET.setflags(write=False)


@dataclass(frozen=True)
class ContactThresholds:
    """Stance hysteresis and eq. (9)'s base-row weight (the estimator's parameters of the same names)."""

    contact_force_on_n: float
    contact_force_off_n: float
    contact_base_row_weight: float
    max_imu_age_s: float
    odometry_full_load_n: float  # a kept foot counts in the odometry by its load up to this (`load_weights`); 0 = alike


@dataclass(frozen=True)
class BaseState:
    """One step, world frame unless noted; arrays in LEG_KEYS order."""

    stamp_s: float
    pelvis_position_m: np.ndarray = field(repr=False)  # (3,) leg odometry
    world_R_pelvis: np.ndarray = field(repr=False)  # (3, 3) from the IMU
    pelvis_velocity_mps: np.ndarray = field(repr=False)  # (3,) from the stance feet
    angular_velocity_radps: np.ndarray = field(repr=False)  # (3,) gyro, pelvis frame
    foot_position_m: np.ndarray = field(repr=False)  # (4, 3) contact points from the base and the joints
    anchor_m: np.ndarray = field(repr=False)  # (4, 3) where each stance foot's contact frame is anchored, else
    # foot_position_m
    in_stance: np.ndarray = field(repr=False)  # (4,) bool
    contact_force_n: np.ndarray = field(repr=False)  # (4, 3) ground force on each foot, 0 in swing
    com_from_pelvis_m: np.ndarray = field(repr=False)  # (3,) nominal CoM minus pelvis origin, world axes
    com_velocity_mps: np.ndarray = field(repr=False)  # (3,) nominal CoM velocity from the stance feet, world
    imu_from_pelvis_m: np.ndarray = field(repr=False)  # (3,) IMU minus pelvis origin, world axes
    hand_from_pelvis_m: Mapping[str, np.ndarray] = field(repr=False)  # HAND_FRAMES side -> (3,), world axes

    @property
    def pelvis_orientation_xyzw(self) -> np.ndarray:
        return xyzw_from_rotation(self.world_R_pelvis)

    @property
    def world_T_pelvis(self) -> pin.SE3:
        return pin.SE3(self.world_R_pelvis, self.pelvis_position_m)


@dataclass(frozen=True)
class _Memory:
    stamp_s: float
    odometry: LegOdometryState
    in_stance: np.ndarray  # (4,)
    pelvis_velocity_mps: np.ndarray  # (3,)


class BaseStateEstimator:
    """Estimates world_T_pelvis, the stance feet and their forces from joint states and the pelvis IMU."""

    def __init__(self, thresholds: ContactThresholds, robot: RobotModel) -> None:
        self._robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._contact_ids = [robot.frame_id(CONTACT_FRAMES[leg]) for leg in LEG_KEYS]
        self._imu_id = robot.frame_id(IMU_FRAME)
        self._leg_columns = leg_velocity_columns(robot.model, self._contact_ids)  # (4, 5): eq. (9) splits by leg
        self._q = np.zeros(robot.model.nq)  # this step's configuration, base at the origin
        self._hand_ids = {side: robot.frame_id(frame) for side, frame in HAND_FRAMES.items()}
        self._pelvis_R_imu = _imu_mounting(robot)  # (3, 3)
        standing = foot_positions(robot, self._data, robot.q_standing)
        self._standing = LegOdometryState(
            base_position_m=np.array(robot.q_standing[:3]), anchors_m=np.array([standing[leg] for leg in LEG_KEYS])
        )
        self._names: tuple[str, ...] = ()
        self._order = np.arange(robot.n_joints)  # sample index of each robot joint, for `_names`
        self._memory: _Memory | None = None
        self.set_thresholds(thresholds)

    @property
    def pelvis_R_imu(self) -> np.ndarray:
        """(3, 3) the IMU's mounting on the pelvis."""
        return self._pelvis_R_imu

    @property
    def thresholds(self) -> ContactThresholds:
        return self._thresholds

    def set_thresholds(self, thresholds: ContactThresholds) -> None:
        self._forces = ContactForceSolver(thresholds.contact_base_row_weight, self._leg_columns)
        self._thresholds = thresholds

    def reset(self) -> None:
        """Back to the standing pose: all feet in stance, under the standing pelvis as the next joints put them."""
        self._memory = None

    def shift_xy(self, offset_m: np.ndarray) -> None:
        """Move the world frame of the odometry in the plane: base and anchors by `offset_m` (2,) from now on.

        Joins a frame the rest of a running graph already works in (a restarted controller); before the first step
        it does nothing (the next step starts from the standing pose)."""
        shift = np.array([*finite_array("odometry shift", offset_m, (2,)), 0.0])
        memory = self._memory
        if memory is None:
            return
        odometry = LegOdometryState(memory.odometry.base_position_m + shift, memory.odometry.anchors_m + shift)
        self._memory = _Memory(memory.stamp_s, odometry, memory.in_stance, memory.pelvis_velocity_mps)

    def step(self, joints: JointStateSample, imu: ImuSample) -> BaseState:
        previous = self._memory
        if previous is not None and joints.stamp_s <= previous.stamp_s:
            raise InputError(f"joint state at {joints.stamp_s:.4f} s is not newer than the last step")
        age_s = joints.stamp_s - imu.stamp_s
        if abs(age_s) > self._thresholds.max_imu_age_s:
            raise InputError(f"IMU sample is {age_s * 1e3:.1f} ms off the joint state (stale)")
        order = self._joint_order(joints.names)
        position, velocity, torque = (joints.position_rad[order], joints.velocity_radps[order],
                                      joints.effort_nm[order])

        world_R_pelvis = rotation_from_xyzw(imu.orientation_xyzw) @ self._pelvis_R_imu.T
        omega_pelvis = self._pelvis_R_imu @ imu.angular_velocity_radps  # (3,) pelvis frame
        quat_xyzw = xyzw_from_rotation(world_R_pelvis)

        model, data = self._model, self._data
        q = self._q  # base at the origin: offsets, not positions
        q[3:7], q[7:] = quat_xyzw, position
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        com_from_pelvis = np.array(pin.centerOfMass(model, data, pin.POSITION, False))
        offsets = np.array([data.oMf[i].translation for i in self._contact_ids])  # (4, 3) world axes
        t = self._thresholds
        jacobians = np.array(
            [pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in self._contact_ids]
        )  # (4, 3, nv)

        was_stance = previous.in_stance if previous is not None else _ALL_FEET
        omega_world = world_R_pelvis @ omega_pelvis
        stance_count = np.count_nonzero(was_stance)
        if stance_count:  # the stance contact points stand still
            foot_from_joints = jacobians[:, :, 6:] @ velocity  # (4, 3)
            spin = _cross(omega_world, offsets)  # (4, 3) omega x offset
            # = np.mean over the stance feet, bit for bit
            base_velocity = (-spin - foot_from_joints)[was_stance].sum(axis=0) / stance_count
        else:
            base_velocity = previous.pelvis_velocity_mps if previous is not None else np.zeros(3)
        v = np.concatenate([world_R_pelvis.T @ base_velocity, omega_pelvis, velocity])
        h = pin.nonLinearEffects(model, data, q, v)

        forces = self._forces.solve(jacobians, h, torque, _ALL_FEET)
        in_stance = update_stance(was_stance, forces[:, 2], t.contact_force_on_n, t.contact_force_off_n)
        if not in_stance.all():
            forces = self._forces.restrict(forces, jacobians, h, torque, in_stance)

        pin.centerOfMass(model, data, q, v, False)  # base at the origin, level with the IMU: vcom is in world axes
        com_velocity = np.array(data.vcom[0])
        kept_stance = was_stance & in_stance
        start = previous.odometry if previous is not None else self._start(offsets, in_stance)
        if previous is not None and joints.stamp_s - previous.stamp_s > ODOMETRY_GAP_S:
            kept_stance = feet_still_anchored(start, offsets, kept_stance)
        odometry = update_leg_odometry(start, offsets, kept_stance, load_weights(forces[:, 2], t.odometry_full_load_n))
        state = BaseState(
            stamp_s=joints.stamp_s,
            pelvis_position_m=finite_array("base position", odometry.base_position_m, (3,)),
            world_R_pelvis=np.asarray(world_R_pelvis),
            pelvis_velocity_mps=finite_array("base velocity", base_velocity, (3,)),
            angular_velocity_radps=np.asarray(omega_pelvis),
            foot_position_m=finite_array("foot positions", odometry.base_position_m + offsets, (4, 3)),
            anchor_m=finite_array("foot anchors", odometry.anchors_m, (4, 3)),
            in_stance=in_stance,
            contact_force_n=forces,
            com_from_pelvis_m=com_from_pelvis,
            com_velocity_mps=finite_array("CoM velocity", com_velocity, (3,)),
            imu_from_pelvis_m=data.oMf[self._imu_id].translation.copy(),
            hand_from_pelvis_m={side: data.oMf[i].translation.copy() for side, i in self._hand_ids.items()},
        )
        self._memory = _Memory(joints.stamp_s, odometry, in_stance, base_velocity)
        return state

    def _start(self, offsets: np.ndarray, in_stance: np.ndarray) -> LegOdometryState:
        """The first step's odometry: every foot anchored where the measured joints put it, under the standing
        pose's pelvis (x, y), the feet in stance (by their force; all four if none) on the standing feet's ground
        (mean z). At the start of a run the joints are the standing ones; a node restarted mid-walk has its feet
        wherever the gait left them, and anchoring them at the standing footprint would make the base jump at each
        of their lift-offs. A foot in the air is not on the ground: counted in, a restart in mid-swing put the base
        a quarter of that foot's height too low, for good (graph, 2026-12-17: a restarted estimator 2 cm, a
        restarted controller 4.8 cm; the restarted planner's stance footholds then lay 2 cm under the ground it
        knows, and every swing from one of them was raised 0.3 m to clear that ground)."""
        standing = self._standing
        feet = in_stance if in_stance.any() else np.ones(len(offsets), dtype=bool)
        base = standing.base_position_m.copy()
        base[2] = float(np.mean(standing.anchors_m[:, 2]) - np.mean(offsets[feet, 2]))
        return LegOdometryState(base_position_m=base, anchors_m=base + offsets)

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


def load_weights(normal_force_n: np.ndarray, full_load_n: float) -> np.ndarray | None:
    """(4,) how firmly each stance foot stands in the leg odometry: its eq. (9) normal force over `full_load_n`, in
    [0, 1]; None (every kept foot fixed, all alike) for full_load_n <= 0. A foot holds the ground by friction in
    proportion to its load, so a light one (lifting, landing, unloaded by the body's tilt) is the one that slides:
    it counts in the base by its weight and its anchor follows the base by the rest, each step
    (`update_leg_odometry`; at the controller's 200 Hz a foot at 0.9 is re-anchored with a time constant of ~0.05 s).
    In test-3 eq. (9) reads 125 N (median, p90 204 N) on feet that really carry nothing: the hind feet lifting onto
    the step, which dragged the odometry (docs/tracking_history.md, "The model gap: stance feet by their load")."""
    if full_load_n <= 0.0:
        return None
    return (np.asarray(normal_force_n, dtype=float) / full_load_n).clip(0.0, 1.0)  # = np.clip, less wrapping


def feet_still_anchored(odometry: LegOdometryState, foot_offsets_m: np.ndarray, kept_stance: np.ndarray) -> np.ndarray:
    """(4,) bool: of the feet in stance before and after a gap in the steps, those whose old anchor still puts the
    base (anchor - offset, in the plane) within JOIN_AGREEMENT_M of the median of them all; fewer than two such
    feet: none (the base is held, every foot anchored anew). A foot that stepped while nobody looked puts the base
    its step length behind: the mean over the kept feet took a quarter of it (a 1.4 s estimator pause in the graph:
    rh stepped meanwhile, the estimated pelvis jumped 7 cm back at the return, in 6 of 6 recorded runs; README,
    Faults)."""
    legs = np.flatnonzero(kept_stance)
    if len(legs) < 2:
        return np.asarray(kept_stance, dtype=bool)
    bases = odometry.anchors_m[legs, :2] - foot_offsets_m[legs, :2]
    agreeing = near_median(bases, JOIN_AGREEMENT_M)
    still = np.zeros(len(kept_stance), dtype=bool)
    if agreeing.sum() >= 2:
        still[legs[agreeing]] = True
    return still


def frame_shift_xy(
    measured: BaseState, foot_position_m: Mapping[str, np.ndarray], in_contact: Mapping[str, bool]
) -> np.ndarray | None:
    """(2,) how far a plan's world frame is from this base state's: over the feet in stance in both, planned
    foothold minus measured anchor in the plane (the IMU's yaw is common to both), the mean of those within
    JOIN_AGREEMENT_M of their median; None with fewer than two such feet. A node that (re)starts in a running graph
    starts its odometry at the standing pose, the planner plans where the robot is: `BaseStateEstimator.shift_xy`
    by this joins the planner's frame. The median keeps out a foot that is not where the plan has it: a swing that
    landed in the plan while the controller was dead and the robot held it in the air (its planned foothold 0.27 m
    ahead put a restarted controller 7 cm off the planner's frame, measured: docs/faults_history.md)."""
    legs = [i for i, leg in enumerate(LEG_KEYS) if measured.in_stance[i] and in_contact[leg]]
    if len(legs) < 2:
        return None
    residuals = np.array([np.asarray(foot_position_m[LEG_KEYS[i]])[:2] - measured.anchor_m[i, :2] for i in legs])
    agreeing = residuals[near_median(residuals, JOIN_AGREEMENT_M)]
    if len(agreeing) < 2:
        return None
    return np.asarray(agreeing.mean(axis=0))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m, 3) a x b_i of a (3,) and b (m, 3): np.cross's own products and differences in its order, bit for bit,
    without its axis handling (a tenth of its time at this size)."""
    a0, a1, a2 = a
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    product = np.empty(b.shape)  # filled by column: np.stack's own copies cost as much as the products
    product[:, 0], product[:, 1], product[:, 2] = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return product


def xyzw_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w), normalised, of a rotation matrix (3, 3).

    The matrix goes to pinocchio in column-major order: eigenpy 3.13's Quaternion(R) never frees the column-major
    copy it makes of a row-major matrix (numpy's default), 80 bytes a call; at one or two calls a tick the estimator
    grew 16 kB and the controller 11 kB per sim second (docs/faults_history.md: soak). Same numbers, bit for bit."""
    return np.asarray(pin.Quaternion(np.asfortranarray(rotation)).normalized().coeffs())


def rotation_from_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """world_R_body (3, 3) of a quaternion (x, y, z, w), normalised."""
    x, y, z, w = np.asarray(quat_xyzw, dtype=float).tolist()
    return np.asarray(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())


def leg_velocity_columns(model: pin.Model, contact_ids: list[int]) -> np.ndarray | None:
    """(k, n) the velocity indices of the joints that move each contact frame (those between the floating base and
    it), or None if the legs differ in length or share a joint: then eq. (9)'s least squares does not split by leg."""
    chains = []
    for frame in contact_ids:
        joints = [model.joints[j] for j in model.supports[model.frames[frame].parentJoint]]
        chains.append([v for joint in joints for v in range(joint.idx_v, joint.idx_v + joint.nv) if v >= 6])
    flat = [v for chain in chains for v in chain]
    if len({len(chain) for chain in chains}) != 1 or len(set(flat)) != len(flat):
        return None
    return np.array(chains)


def _imu_mounting(robot: RobotModel) -> np.ndarray:
    """pelvis_R_imu (3, 3): the IMU frame must be rigidly attached to the pelvis (free-flyer) body."""
    imu = robot.model.frames[robot.frame_id(IMU_FRAME)]
    pelvis = robot.model.frames[robot.frame_id(BASE_FRAME)]
    if imu.parentJoint != pelvis.parentJoint:
        raise ModelError(f"{IMU_FRAME} is not on the {BASE_FRAME} body")
    return np.asarray(pelvis.placement.rotation.T @ imu.placement.rotation)
