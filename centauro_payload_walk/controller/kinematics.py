"""One forward-kinematics pass per tick of the nominal model, shared by every task (ROS-free)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import RobotModel


class Kinematics:
    """Placements, frame Jacobians and the CoM Jacobian of the nominal model at configuration `q`.

    Jacobians follow pinocchio's velocity convention (base twist in the pelvis frame, then joint rates), the
    same convention as pin.integrate, so J @ dq is the task velocity of the integrated motion.
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self._data = robot.model.createData()
        self.q = robot.q_standing.copy()  # (nq,)
        self.update(self.q)

    def update(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise InputError(f"configuration must be a finite ({self.robot.nq},) vector")
        self.q = q.copy()
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, self.q)  # also runs forward kinematics
        pin.updateFramePlacements(model, data)
        self._com_jacobian = pin.jacobianCenterOfMass(model, data, False).copy()  # (3, nv); uses the FK above
        self._com_m = data.com[0].copy()

    @property
    def com_m(self) -> np.ndarray:  # (3,) world
        return self._com_m

    @property
    def com_jacobian(self) -> np.ndarray:  # (3, nv)
        return self._com_jacobian

    def placement(self, frame_id: int) -> pin.SE3:
        """world_T_frame."""
        return self._data.oMf[frame_id]

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """(6, nv): [linear velocity of the frame origin; angular velocity], both in world axes."""
        return pin.getFrameJacobian(self.robot.model, self._data, frame_id, pin.LOCAL_WORLD_ALIGNED)
