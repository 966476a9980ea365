"""leg_span: the hip-ankle distance a knee bend leaves, and a swing target moved back into it (tier 1)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.controller.leg_span import LegSpan, leg_spans, shortened_target
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import LEG_INDEX, LEG_KEYS, load_robot_model

ROBOT = load_robot_model()
SPANS = leg_spans(ROBOT, 0.4)


def _bent_leg(leg: str, knee_bend_rad: float, hip_pitch_change_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(hip, contact point of the level foot under the ankle) of the standing model with `leg`'s knee at the bend
    and its hip pitch changed."""
    q = ROBOT.q_standing.copy()
    i = LEG_INDEX[leg]
    knee, hip_pitch = (7 + ROBOT.joint_index(f"{name}_{i}") for name in ("knee_pitch", "hip_pitch"))
    q[knee] = np.copysign(knee_bend_rad, q[knee])
    q[hip_pitch] += hip_pitch_change_rad
    data = ROBOT.model.createData()
    pin.framesForwardKinematics(ROBOT.model, data, q)
    ankle = data.oMf[ROBOT.frame_id(f"ankle1_{i}")].translation
    return data.oMf[ROBOT.frame_id(f"hip2_{i}")].translation.copy(), ankle - SPANS[leg].ankle_above_contact_m


def test_the_span_shrinks_as_the_knee_bends_the_same_for_every_leg() -> None:
    spans = {bend: leg_spans(ROBOT, bend) for bend in (0.1, 0.4, 1.3)}
    for leg in LEG_KEYS:
        assert spans[0.1][leg].span_m > spans[0.4][leg].span_m > spans[1.3][leg].span_m
    assert spans[0.4]["lf"].span_m == pytest.approx(0.4908, abs=1e-4)  # README issue 14's table: r(0) - r(0.4) 1 cm
    assert spans[0.4]["lf"].ankle_above_contact_m[2] == pytest.approx(0.407, abs=1e-3)  # the level foot's ankle
    with pytest.raises(InputError):
        leg_spans(ROBOT, -0.1)


@pytest.mark.parametrize("leg", ["lf", "rh"])
def test_a_target_beyond_the_bend_is_moved_back_along_the_step_to_where_the_leg_has_that_bend(leg: str) -> None:
    span = SPANS[leg]
    hip, reached = _bent_leg(leg, 0.4, -0.3)  # foot swung ahead with the knee at 0.4 rad
    assert np.linalg.norm(reached + span.ankle_above_contact_m - hip) == pytest.approx(span.span_m, abs=1e-4)
    ahead = reached - hip
    forward = np.array([ahead[0], ahead[1], 0.0]) / np.linalg.norm(ahead[:2])
    # the step runs from behind along the line through the reached point: 6 cm too far, it comes back onto it
    point, moved = shortened_target(reached + 0.06 * forward, reached - 0.3 * forward, hip, span)
    assert moved == pytest.approx(0.06, abs=1e-4)
    np.testing.assert_allclose(point, reached, atol=1e-4)
    # a target the leg reaches bent more stays where it is
    _, bent = _bent_leg(leg, 1.0, -0.3)
    point, moved = shortened_target(bent, bent - 0.3 * forward, hip, span)
    assert moved == 0.0 and np.array_equal(point, bent)


def test_shortening_keeps_the_step_direction_and_falls_back_to_the_hip_without_one() -> None:
    span = LegSpan(hip_frame=0, ankle_above_contact_m=np.array([0.0, 0.0, 0.4]), span_m=0.5)
    hip = np.zeros(3)
    target = np.array([0.5, 0.1, -0.4])  # ankle at (0.5, 0.1, 0): 0.51 m from the hip
    point, moved = shortened_target(target, target - np.array([0.3, 0.0, 0.0]), hip, span)
    assert point[1] == target[1] and point[2] == target[2]  # back along the step (x) only
    assert np.linalg.norm(point + span.ankle_above_contact_m - hip) == pytest.approx(0.5)
    assert moved == pytest.approx(target[0] - point[0])
    point, moved = shortened_target(target, target, hip, span)  # no step: towards the hip's vertical
    assert np.linalg.norm(point + span.ankle_above_contact_m - hip) == pytest.approx(0.5)
    assert point[0] * target[1] - point[1] * target[0] == pytest.approx(0.0, abs=1e-12)  # on the line to the hip
    assert moved > 0.0
