"""The robot's link transforms as robot_state_publisher gives them to tf (ROS-free; converted in ros/to_msg.py).

Every URDF joint becomes one parent-link -> child-link transform. Fixed joints never move: they are computed once
(for /tf_static). A revolute joint's transform is parent_T_child(q) = A * Rot(axis, q) with A the joint's constant
origin, both taken from the nominal pinocchio model, so one tick is 39 quaternion products, no full kinematics.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError, ModelError
from centauro_payload_walk.robot_model import BASE_FRAME, RobotModel


@dataclass(frozen=True)
class FrameTransforms:
    """n transforms parent_frames[i] -> child_frames[i] (pose of the child in the parent frame)."""

    parent_frames: tuple[str, ...]
    child_frames: tuple[str, ...]
    translation_m: np.ndarray = field(repr=False)  # (n, 3)
    rotation_xyzw: np.ndarray = field(repr=False)  # (n, 4) unit quaternions

    def __len__(self) -> int:
        return len(self.child_frames)


@dataclass(frozen=True)
class _UrdfJoint:
    name: str
    kind: str  # "revolute", "continuous", "fixed", ...
    parent_link: str
    child_link: str


def urdf_joints(urdf_path: Path) -> tuple[_UrdfJoint, ...]:
    root = ET.parse(urdf_path).getroot()
    joints = []
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise ModelError(f"{urdf_path}: joint '{joint.get('name')}' lacks a parent or child link")
        joints.append(_UrdfJoint(str(joint.get("name")), str(joint.get("type")), str(parent.get("link")),
                                 str(child.get("link"))))
    return tuple(joints)


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a * b of (..., 4) xyzw quaternions."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


class RobotTransforms:
    """Link transforms of the nominal model from joint angles in robot_model joint order."""

    def __init__(self, robot: RobotModel) -> None:
        model = robot.model
        data = model.createData()
        pin.framesForwardKinematics(model, data, robot.q_standing)
        joints = urdf_joints(robot.urdf_path)
        moving = [j for j in joints if j.kind != "fixed"]
        by_name = {j.name: j for j in moving}
        if set(by_name) != set(robot.joint_names):
            raise ModelError(f"URDF moving joints {sorted(by_name)} differ from the model's {robot.joint_names}")
        ordered = [by_name[name] for name in robot.joint_names]

        def link_pose(link: str) -> pin.SE3:
            if not model.existFrame(link, pin.FrameType.BODY):
                raise ModelError(f"URDF link '{link}' is not a frame of the pinocchio model")
            return data.oMf[model.getFrameId(link, pin.FrameType.BODY)]

        fixed = [j for j in joints if j.kind == "fixed"]
        self.static = _transforms([
            (j.parent_link, j.child_link, link_pose(j.parent_link).actInv(link_pose(j.child_link))) for j in fixed
        ])
        # parent_T_child(q) = parent_T_child(q0) * Rot(axis, q - q0); the axis is the joint's, in the child frame.
        origins, axes = [], []
        for index, joint in enumerate(ordered):
            joint_id = model.getJointId(joint.name)
            axis = _joint_axis(model, joint_id)
            q0 = float(robot.q_standing[7 + index])
            at_q0 = link_pose(joint.parent_link).actInv(link_pose(joint.child_link))
            origins.append(at_q0 * pin.SE3(pin.exp3(-q0 * axis), np.zeros(3)))
            axes.append(axis)
        self._joints = _transforms([(j.parent_link, j.child_link, origin) for j, origin in zip(ordered, origins)])
        self._axes = np.array(axes)  # (39, 3)
        self.n_joints = len(ordered)
        self.base_frame = BASE_FRAME

    def moving(self, joint_positions_rad: np.ndarray) -> FrameTransforms:
        """parent link -> child link of every revolute joint at the given angles (39,)."""
        q = np.asarray(joint_positions_rad, dtype=float)
        if q.shape != (self.n_joints,) or not np.all(np.isfinite(q)):
            raise InputError(f"joint positions must be {self.n_joints} finite angles, got shape {q.shape}")
        half = 0.5 * q[:, None]
        rotation = np.concatenate([np.sin(half) * self._axes, np.cos(half)], axis=1)  # (39, 4)
        return FrameTransforms(
            parent_frames=self._joints.parent_frames,
            child_frames=self._joints.child_frames,
            translation_m=self._joints.translation_m,
            rotation_xyzw=quaternion_multiply(self._joints.rotation_xyzw, rotation),
        )


def _joint_axis(model: pin.Model, joint_id: int) -> np.ndarray:
    """Unit rotation axis of a 1-dof revolute joint, in its own frame (from the joint model's motion)."""
    data = model.createData()
    q = pin.neutral(model)
    q[model.idx_qs[joint_id]] += 1.0
    pin.forwardKinematics(model, data, q)
    motion = model.jointPlacements[joint_id].actInv(data.liMi[joint_id])
    axis = pin.log3(motion.rotation)
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > 1e-9 or np.linalg.norm(motion.translation) > 1e-9:
        raise ModelError(f"joint '{model.names[joint_id]}' is not a 1-dof revolute joint")
    return axis / norm


def _transforms(items: list[tuple[str, str, pin.SE3]]) -> FrameTransforms:
    translation = np.array([pose.translation for _, _, pose in items], dtype=float).reshape(-1, 3)
    rotation = np.array([pin.Quaternion(pose.rotation).coeffs() for _, _, pose in items], dtype=float).reshape(-1, 4)
    for array in (translation, rotation):
        array.setflags(write=False)
    return FrameTransforms(
        parent_frames=tuple(p for p, _, _ in items),
        child_frames=tuple(c for _, c, _ in items),
        translation_m=translation,
        rotation_xyzw=rotation,
    )
