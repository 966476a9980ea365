"""How far a leg reaches with its knee bent at least so much, and a swing target moved back into that (ROS-free).

Between the hip-pitch and the ankle-pitch joint only the knee changes the distance (the hip pitch turns about an
axis through its own origin, the knee's axis is parallel to it), so the hip-ankle distance is a function of the knee
bend alone: 0.500 m straight, 0.4997 / 0.4908 / 0.4030 m at 0.1 / 0.4 / 1.30 rad on the nominal CENTAURO leg. With
the foot level (what the controller's tilt task holds) the ankle-pitch joint stands a fixed 0.407 m above the
contact point, so "reached with the knee bent at least k" is "ankle point within span(k) of the hip". A swing target
beyond that is moved back horizontally along the step (lift-off point -> target) to where it is reached: the foot
lands that much short, on time and with the knee bent, instead of arriving high with the knee at the IK's bound
(README, issue 14, "Front knees: the step shortened where the leg is").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import CONTACT_FRAMES, LEG_INDEX, LEG_KEYS, RobotModel, leg_joints

_MIN_STEP_M = 1e-3  # a step shorter than this has no direction: the target is moved towards the hip instead


@dataclass(frozen=True)
class LegSpan:
    """One leg: the frame at its hip-pitch joint, the level foot's ankle-pitch joint above its contact point, and the
    hip-ankle distance with the knee bent the given amount."""

    hip_frame: int
    ankle_above_contact_m: np.ndarray = field(repr=False)  # (3,) world axes, foot level
    span_m: float


def leg_spans(robot: RobotModel, knee_bend_rad: float) -> dict[str, LegSpan]:
    """Per leg, from the nominal model at its standing pose with only the knee set to `knee_bend_rad` [rad]."""
    if not 0.0 <= knee_bend_rad < math.pi:
        raise InputError(f"knee_bend_rad must be in [0, pi), got {knee_bend_rad}")
    model, data = robot.model, robot.model.createData()
    spans = {}
    for leg in LEG_KEYS:
        i = LEG_INDEX[leg]
        hip, ankle = robot.frame_id(f"hip2_{i}"), robot.frame_id(f"ankle1_{i}")
        q = robot.q_standing.copy()
        pin.framesForwardKinematics(model, data, q)
        ankle_above = data.oMf[ankle].translation - data.oMf[robot.frame_id(CONTACT_FRAMES[leg])].translation
        knee = 7 + robot.joint_index(leg_joints(leg)[2])
        q[knee] = math.copysign(knee_bend_rad, q[knee])  # the side the knee bends to
        pin.framesForwardKinematics(model, data, q)
        span = float(np.linalg.norm(data.oMf[ankle].translation - data.oMf[hip].translation))
        spans[leg] = LegSpan(hip, ankle_above.copy(), span)
    return spans


def shortened_target(target_m: np.ndarray, lift_off_m: np.ndarray, hip_m: np.ndarray,
                     span: LegSpan) -> tuple[np.ndarray, float]:
    """The contact point `target_m` (3,, world) moved back horizontally, along the step from `lift_off_m` (3,) to it,
    until the ankle is within `span.span_m` of the hip at `hip_m` (3,), and how far it moved [m] (0: reached as it
    is). A step without direction (or one the hip is ahead of) is shortened towards the hip's vertical instead; a
    target too far below the hip to be reached at any horizontal distance is moved as near as the line allows."""
    target = np.asarray(target_m, dtype=float)
    ankle = target + span.ankle_above_contact_m - np.asarray(hip_m, dtype=float)
    if float(ankle @ ankle) <= span.span_m**2:
        return target.copy(), 0.0
    for direction in (target[:2] - np.asarray(lift_off_m, dtype=float)[:2], ankle[:2]):
        length = float(np.linalg.norm(direction))
        if length < _MIN_STEP_M:
            continue
        u = direction / length
        along = float(ankle[:2] @ u)
        if along <= 0.0:
            continue
        discriminant = along**2 - float(ankle @ ankle) + span.span_m**2  # |ankle - s u| = span, smallest s >= 0
        distance = along - math.sqrt(discriminant) if discriminant >= 0.0 else along
        point = target.copy()
        point[:2] -= distance * u
        return point, distance
    return target.copy(), 0.0
