"""controller.zmp_feedback: the CoP's lead over the plan's ZMP, high-passed, moves the CoM reference (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from centauro_payload_walk.controller.zmp_feedback import GRAVITY_MPS2, ZmpFeedback
from centauro_payload_walk.errors import InputError

DT = 0.005
# a 0.8 m x 0.6 m stance rectangle (lf, rf, lh, rh) on the ground
ANCHORS = np.array([[0.4, 0.3, 0.0], [0.4, -0.3, 0.0], [-0.4, 0.3, 0.0], [-0.4, -0.3, 0.0]])
ALL = np.ones(4, dtype=bool)
COM = np.array([0.0, 0.0, 0.8])


def forces(normal_n: list[float]) -> np.ndarray:
    result = np.zeros((4, 3))
    result[:, 2] = normal_n
    return result


def leaning(lead_m: float) -> np.ndarray:
    """Forces whose CoP is `lead_m` ahead of the rectangle's centre (500 N per pair): x = 0.8 (f_front - 250) / 500."""
    front = 250.0 + 500.0 * lead_m / 0.8
    return forces([front, front, 500.0 - front, 500.0 - front])


def test_a_cop_running_ahead_of_the_plan_moves_the_com_reference_after_it_then_the_offset_leaks_away() -> None:
    feedback = ZmpFeedback(2.0, 0.5, DT)
    offset, rate = feedback.step(0.0, COM, np.zeros(3), ANCHORS, leaning(0.0), ALL)  # CoP under the plan's ZMP
    np.testing.assert_allclose([offset, rate], 0.0, atol=1e-12)
    offset, rate = feedback.step(DT, COM, np.zeros(3), ANCHORS, leaning(0.16), ALL)
    lead = 0.16 * (1.0 - DT / 0.5)  # the high-passed error of its first tick
    np.testing.assert_allclose(rate, [2.0 * lead, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(offset, rate * DT, atol=1e-12)
    peak = offset[0]
    for k in range(2, 2000):  # the CoP stays there 10 s: a payload offset, not fed back; the offset leaks away
        offset, rate = feedback.step(k * DT, COM, np.zeros(3), ANCHORS, leaning(0.16), ALL)
        peak = max(peak, offset[0])
    assert 0.02 < peak < 0.16 * 2.0 * 0.5  # at most gain x error x the time constant
    assert abs(offset[0]) < 1e-4 and offset[1] == 0.0 and offset[2] == 0.0 and rate[2] == 0.0


def test_the_planned_zmp_has_the_references_acceleration() -> None:
    """The reference is a staircase of 10 ms planner steps: the acceleration is the change of its velocity."""
    feedback = ZmpFeedback(1.0, 0.5, DT)
    feedback.planned_zmp_xy_m(0.0, COM, np.zeros(3), 0.0)
    zmp = feedback.planned_zmp_xy_m(0.01, COM, np.array([0.01, -0.02, 0.0]), 0.0)  # c'' = (1, -2) m/s^2
    np.testing.assert_allclose(zmp, [-0.8 / GRAVITY_MPS2, 1.6 / GRAVITY_MPS2], atol=1e-12)
    # the second tick of the same planner step keeps that acceleration
    np.testing.assert_allclose(feedback.planned_zmp_xy_m(0.01, COM, np.array([0.01, -0.02, 0.0]), 0.0), zmp)


def test_a_sway_of_the_cop_moves_the_reference_a_quarter_period_behind_it() -> None:
    """A 3 Hz sway of +-4 cm (the tip of test-2) about a steady 5 cm lead: the offset is the sway's integral
    (gain x 4 cm / (2 pi 3 Hz), lagging it by ~90 deg: a damping of the sway), the steady lead not in it."""
    feedback = ZmpFeedback(1.5, 0.5, DT)
    offsets, sways = [], []
    for k in range(800):
        sway = 0.04 * np.sin(2 * np.pi * 3.0 * k * DT)
        offset, _ = feedback.step(k * DT, COM, np.zeros(3), ANCHORS, leaning(0.05 + sway), ALL)
        offsets.append(offset[0])
        sways.append(sway)
    late, sway = np.array(offsets[600:]), np.array(sways[600:])
    amplitude = 1.5 * 0.04 / (2 * np.pi * 3.0)
    assert 0.9 * amplitude < late.max() < 1.1 * amplitude and abs(late.mean()) < 0.1 * amplitude
    # within 20 deg of quadrature with the sway (the leak and the high-pass each turn it ~6 deg at 3 Hz)
    assert abs(np.corrcoef(late, sway)[0, 1]) < np.sin(np.radians(20.0))


def test_unloaded_feet_and_bad_input_change_nothing() -> None:
    feedback = ZmpFeedback(1.0, 0.5, DT)
    feedback.step(0.0, COM, np.zeros(3), ANCHORS, leaning(0.0), ALL)
    feedback.step(DT, COM, np.zeros(3), ANCHORS, leaning(0.1), ALL)
    before, offset_before = feedback.error_m, feedback.offset_m
    offset, rate = feedback.step(2 * DT, COM, np.zeros(3), ANCHORS, forces([0.0] * 4), ALL)  # airborne: it leaks
    np.testing.assert_allclose(rate, -offset_before / 0.5)
    np.testing.assert_array_equal(feedback.error_m, before)
    for bad in (np.full((4, 3), np.nan), np.zeros((3, 3))):
        with pytest.raises(InputError):
            feedback.step(3 * DT, COM, np.zeros(3), ANCHORS, bad, ALL)
    with pytest.raises(InputError):
        feedback.step(3 * DT, COM, np.zeros(3), ANCHORS, leaning(0.0), np.ones(3, dtype=bool))
    np.testing.assert_array_equal(feedback.offset_m, offset)
    with pytest.raises(InputError):
        ZmpFeedback(1.0, 0.001, DT)  # a high-pass faster than the control tick
