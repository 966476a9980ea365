"""How far a leg reaches: position IK of one leg of the nominal model with the foot level (ROS-free).

With the foot level (what the controller's tilt task holds), the ankle-pitch joint sits a fixed offset above the
contact point, so whether a contact point is reachable is a 3-joint position problem: hip yaw, hip pitch and knee
place the ankle-pitch joint. The knee is the limit that matters when walking: a front foot placed too far ahead
straightens it, and a straight knee can neither push nor absorb (the controller's IK is singular there; measured:
every front touchdown of test-1 at 0.05 m/s landed with the knee at 0.00 rad and 5-7 cm short). So a contact point
counts as reachable when the IK converges with the knee bent by at least a margin.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import CONTACT_FRAMES, LEG_INDEX, LEG_KEYS, RobotModel

_ITERATIONS = 12  # Newton steps; a reachable point converges in 3-5 from the standing angles
_TOLERANCE_M = 1e-4  # ankle-pitch joint position residual of a converged solution
_DAMPING = 1e-6


class LegReach:
    """Knee bend at which a leg of the nominal model puts its (level) foot's contact point on a given point."""

    def __init__(self, robot: RobotModel) -> None:
        self._robot = robot
        self._data = robot.model.createData()
        self._q = robot.q_standing.copy()  # (nq,) the base is set per query, the other legs stay standing
        pin.framesForwardKinematics(robot.model, self._data, self._q)
        self._legs: dict[str, tuple[np.ndarray, np.ndarray, int, float]] = {}
        for leg in LEG_KEYS:
            i = LEG_INDEX[leg]
            joints = [robot.joint_index(f"{name}_{i}") for name in ("hip_yaw", "hip_pitch", "knee_pitch")]
            ankle = robot.frame_id(f"ankle1_{i}")
            contact = robot.frame_id(CONTACT_FRAMES[leg])
            offset = self._data.oMf[ankle].translation - self._data.oMf[contact].translation  # level foot, world
            knee_sign = float(np.sign(robot.q_standing[7 + joints[2]]))  # the side the knee bends to
            self._legs[leg] = (np.array(joints), offset.copy(), ankle, knee_sign)
        self._lower = robot.joint_lower_rad
        self._upper = robot.joint_upper_rad

    def knee_bend_rad(self, leg: str, world_T_pelvis: pin.SE3, contact_point_m: np.ndarray) -> float:
        """|knee angle| [rad] with the contact point of `leg` at `contact_point_m` (3,), world, and the pelvis at
        `world_T_pelvis`; 0.0 if the point is out of reach (the knee would have to straighten or overextend)."""
        if leg not in self._legs:
            raise InputError(f"unknown leg '{leg}'; expected one of {LEG_KEYS}")
        point = np.asarray(contact_point_m, dtype=float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise InputError("contact_point_m must be 3 finite numbers")
        joints, offset, ankle, knee_sign = self._legs[leg]
        model, data, q = self._robot.model, self._data, self._q
        q[:7] = pin.SE3ToXYZQUAT(world_T_pelvis)
        q[7 + joints] = self._robot.q_standing[7 + joints]
        target = point + offset
        columns = 6 + joints
        for _ in range(_ITERATIONS):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            error = target - data.oMf[ankle].translation
            if float(np.linalg.norm(error)) < _TOLERANCE_M:
                break
            jacobian = pin.getFrameJacobian(model, data, ankle, pin.LOCAL_WORLD_ALIGNED)[:3, columns]  # (3, 3)
            step = np.linalg.solve(jacobian.T @ jacobian + _DAMPING * np.eye(3), jacobian.T @ error)
            angles = np.clip(q[7 + joints] + step, self._lower[joints], self._upper[joints])
            # the knee stays on its side: crossing straight would be the other (unreachable in practice) branch
            angles[2] = knee_sign * max(knee_sign * angles[2], 0.0)
            q[7 + joints] = angles
        else:
            return 0.0
        return abs(float(q[7 + joints[2]]))
