"""One forward-kinematics pass per configuration of the nominal model, shared by every task (ROS-free)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError, ModelError
from centauro_payload_walk.robot_model import RobotModel


class Kinematics:
    """Placements, frame Jacobians and the CoM Jacobian of the nominal model at configuration `q`.

    Jacobians follow pinocchio's velocity convention (base twist in the pelvis frame, then joint rates), the
    same convention as pin.integrate, so J @ dq is the task velocity of the integrated motion.

    `update` only takes the configuration; the pass runs at the first query after it, so a configuration that is
    replaced before anyone looks at it (the controller moves its model twice per tick) costs nothing, and each
    frame's Jacobian is built once per pass however many tasks ask for it. `with_com=False` skips the CoM
    Jacobian for a model only asked for frames (the controller's arm-target model).
    """

    def __init__(self, robot: RobotModel, with_com: bool = True) -> None:
        self.robot = robot
        self._with_com = with_com
        self._data = robot.model.createData()
        self._frame_jacobians: dict[int, np.ndarray] = {}
        self.update(robot.q_standing)

    def update(self, q: np.ndarray) -> None:
        q = np.array(q, dtype=float)  # a copy: the caller keeps changing its own
        if q.shape != (self.robot.nq,) or not np.isfinite(q).all():
            raise InputError(f"configuration must be a finite ({self.robot.nq},) vector")
        self.q = q  # (nq,)
        self._stale = True

    def _compute(self) -> None:
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, self.q)  # also runs forward kinematics
        pin.updateFramePlacements(model, data)
        if self._with_com:
            self._com_jacobian = pin.jacobianCenterOfMass(model, data, False).copy()  # (3, nv); uses the FK above
            self._com_m = data.com[0].copy()
        self._frame_jacobians.clear()
        self._stale = False

    @property
    def com_m(self) -> np.ndarray:  # (3,) world
        self._require_com()
        return self._com_m

    @property
    def com_jacobian(self) -> np.ndarray:  # (3, nv)
        self._require_com()
        return self._com_jacobian

    def _require_com(self) -> None:
        if not self._with_com:
            raise ModelError("this Kinematics was made with with_com=False: it has no CoM")
        if self._stale:
            self._compute()

    def placement(self, frame_id: int) -> pin.SE3:
        """world_T_frame."""
        if self._stale:
            self._compute()
        return self._data.oMf[frame_id]

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """(6, nv), read-only: [linear velocity of the frame origin; angular velocity], both in world axes."""
        if self._stale:
            self._compute()
        jacobian = self._frame_jacobians.get(frame_id)
        if jacobian is None:
            jacobian = pin.getFrameJacobian(self.robot.model, self._data, frame_id, pin.LOCAL_WORLD_ALIGNED)
            jacobian.setflags(write=False)
            self._frame_jacobians[frame_id] = jacobian
        return jacobian
