"""What the planner needs from the nominal (payload-free) model: initial stance and the CoM-to-pelvis vector d."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import RobotModel, foot_positions


class NominalKinematics:
    """Forward kinematics of the nominal model, with the base at the standing pose or at identity."""

    def __init__(self, robot: RobotModel) -> None:
        self._robot = robot
        self._data = robot.model.createData()
        self._world_T_pelvis_standing = pin.XYZQUATToSE3(np.asarray(robot.q_standing[:7]))

    def standing_joints(self) -> np.ndarray:  # (39,)
        return np.array(self._robot.q_standing[7:])

    def initial_stance(
        self, joint_positions: np.ndarray, world_T_pelvis: pin.SE3 | None = None
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Contact points {leg: (3,)} and CoM (3,) at the measured joints with the pelvis at `world_T_pelvis`.

        None: the standing pose, where the controller's model, the estimator's leg odometry and the simulator start,
        so the planner's world frame is theirs. A planner that (re)starts in a running graph passes the estimated
        pelvis instead: it then plans in the frame the others already work in.
        """
        pose = self._world_T_pelvis_standing if world_T_pelvis is None else world_T_pelvis
        q = self._configuration(pose, joint_positions)
        feet = foot_positions(self._robot, self._data, q)
        com = np.array(pin.centerOfMass(self._robot.model, self._data, q))
        return feet, com

    def foot_positions(self, world_T_pelvis: pin.SE3, joint_positions: np.ndarray) -> dict[str, np.ndarray]:
        """Contact points {leg: (3,)} in the world with the pelvis at `world_T_pelvis`."""
        return foot_positions(self._robot, self._data, self._configuration(world_T_pelvis, joint_positions))

    def pelvis_from_com_in_pelvis_frame(self, joint_positions: np.ndarray) -> np.ndarray:
        """d (3,): pelvis origin minus CoM, in the pelvis frame (the pelvis origin is the centre of the 4 hips)."""
        q = self._configuration(pin.SE3.Identity(), joint_positions)
        return -np.array(pin.centerOfMass(self._robot.model, self._data, q))

    def _configuration(self, world_T_pelvis: pin.SE3, joint_positions: np.ndarray) -> np.ndarray:
        joints = np.asarray(joint_positions, dtype=float)
        if joints.shape != (self._robot.n_joints,):
            raise InputError(f"expected {self._robot.n_joints} joint positions, got shape {joints.shape}")
        return self._robot.q_from_joints(world_T_pelvis, joints)
