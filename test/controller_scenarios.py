"""Shared by the controller's closed-loop tests: standing references (optionally a CoM sway) and an arm pose."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.robot_model import HAND_FRAMES, LEG_KEYS, RobotModel, foot_positions, load_robot_model

# Paper test-2 style pose change: both hands pulled up and in towards the trunk (mirror-symmetric), within limits.
ARM_POSE_2 = {
    "torso_yaw": 0.0,
    "j_arm1_1": 0.12, "j_arm1_2": 0.52, "j_arm1_3": 0.275, "j_arm1_4": -1.64, "j_arm1_5": 0.05, "j_arm1_6": -0.48,
    "j_arm2_1": 0.12, "j_arm2_2": -0.52, "j_arm2_3": -0.275, "j_arm2_4": -1.64, "j_arm2_5": -0.05, "j_arm2_6": -0.48,
}  # fmt: skip


def standing_reference(
    t: float, com_sway_m: float = 0.0, sway_hz: float = 0.2, sway_start_s: float = 0.0
) -> ControllerReference:
    """All feet at their standing points, pelvis level, CoM at its standing value + a lateral sinusoid."""
    robot = load_robot_model()
    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, robot.q_standing)
    feet = foot_positions(robot, data, robot.q_standing)
    omega = 2.0 * math.pi * sway_hz
    phase = max(t - sway_start_s, 0.0)
    moving = t >= sway_start_s
    return ControllerReference(
        stamp_s=t,
        com_position_m=com + np.array([0.0, com_sway_m * math.sin(omega * phase), 0.0]),
        com_velocity_mps=np.array([0.0, com_sway_m * omega * math.cos(omega * phase) if moving else 0.0, 0.0]),
        pelvis_orientation_xyzw=np.array([0.0, 0.0, 0.0, 1.0]),
        pelvis_angular_velocity_radps=np.zeros(3),
        foot_position_m=feet,
        foot_velocity_mps={leg: np.zeros(3) for leg in LEG_KEYS},
        in_contact=dict.fromkeys(LEG_KEYS, True),
    )


def hand_positions_in_pelvis(robot: RobotModel, joint_positions: np.ndarray) -> dict[str, np.ndarray]:
    """Hand centres in the pelvis frame from joint angles (39,) (forward kinematics of the nominal model)."""
    data = robot.model.createData()
    q = robot.q_from_joints(pin.SE3.Identity(), joint_positions)
    pin.framesForwardKinematics(robot.model, data, q)
    return {side: data.oMf[robot.frame_id(frame)].translation.copy() for side, frame in HAND_FRAMES.items()}
