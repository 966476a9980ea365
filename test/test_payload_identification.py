"""Payload identification core (tier 1): synthetic estimator outputs with a known payload, no simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.estimator.config import default_parameters
from centauro_payload_walk.estimator.estimate import ComEstimate
from centauro_payload_walk.estimator.payload_identification import PayloadIdConfig, PayloadIdentifier
from centauro_payload_walk.robot_model import GRAVITY_MPS2, LEG_KEYS

M = 117.1  # nominal mass [kg] of these synthetic estimates
HANDS = {"left": np.array([0.75, 0.25, -0.07]), "right": np.array([0.75, -0.25, -0.07])}  # pelvis frame
COM = np.array([0.08, 0.0, -0.05])  # nominal CoM minus pelvis origin, pelvis frame
CONFIG = PayloadIdConfig.from_parameters(default_parameters())


def _yaw(angle: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([0.0, 0.0, math.sin(angle / 2),
                                                                             math.cos(angle / 2)])


def estimate(t: float, left_kg: float, right_kg: float, yaw: float = 0.6, force_noise_n: float = 0.0,
             rng: np.random.Generator | None = None, vertical_accel_mps2: float = 0.0) -> ComEstimate:
    """What an exact estimator would output with point payloads at the hands, pelvis yawed by `yaw`."""
    rotation, quat = _yaw(yaw)
    total = left_kg + right_kg
    offset = (left_kg * (HANDS["left"] - COM) + right_kg * (HANDS["right"] - COM)) / (M + total)
    offset[2] = 0.0
    pelvis = np.array([1.0, -2.0, 0.8])
    noise = rng.normal(0.0, force_noise_n, 4) if rng is not None else np.zeros(4)
    fz = (M + total) * (GRAVITY_MPS2 + vertical_accel_mps2) / 4 + noise
    zero = np.zeros(3)
    return ComEstimate(
        stamp_s=t, com_m=pelvis + rotation @ (COM + offset), com_nominal_m=pelvis + rotation @ COM,
        com_offset_m=rotation @ offset, com_velocity_mps=zero,
        com_acceleration_mps2=np.array([0.0, 0.0, vertical_accel_mps2]), cop_m=zero,
        contact_force_n={leg: np.array([0.0, 0.0, fz[i]]) for i, leg in enumerate(LEG_KEYS)},
        in_stance=dict.fromkeys(LEG_KEYS, True), pelvis_position_m=pelvis, pelvis_orientation_xyzw=quat,
        base_linear_velocity_mps=zero, base_angular_velocity_radps=zero, covariance_trace=0.0,
        hand_position_m={side: rotation @ h for side, h in HANDS.items()},
    )


def feed(identifier: PayloadIdentifier, start_s: float, stop_s: float, left: float, right: float, **kwargs):  # type: ignore[no-untyped-def]
    out = []
    for t in np.arange(start_s, stop_s, 0.01):
        out.append(identifier.step(estimate(float(t), left, right, **kwargs)))
    return out


def test_a_still_asymmetric_payload_is_weighed_split_and_located_with_full_confidence() -> None:
    identifier = PayloadIdentifier(CONFIG, M)
    last = feed(identifier, 0.0, 4.0, 10.0, 5.0)[-1]
    assert last.mass_kg == pytest.approx(15.0, abs=1e-6)
    assert last.hand_mass_kg["left"] == pytest.approx(10.0, abs=1e-3)
    assert last.hand_mass_kg["right"] == pytest.approx(5.0, abs=1e-3)
    true_centre = (10.0 * HANDS["left"] + 5.0 * HANDS["right"]) / 15.0
    np.testing.assert_allclose(last.location_m, true_centre, atol=1e-3)  # in the pelvis frame despite the yaw
    assert last.mass_confidence == pytest.approx(1.0) and last.location_confidence > 0.3
    assert last.last_change_s is None


def test_the_force_sum_is_weighed_with_the_vertical_acceleration_of_the_com() -> None:
    # The CoM bobs as with the controller's front-swing lowering, the window not spanning whole periods: the forces
    # then carry (M + m)(g + c_z''), whose window mean is not (M + m) g
    identifier = PayloadIdentifier(CONFIG, M)
    stamps = np.arange(0.0, 4.0, 0.01)
    accel = 0.6 * np.sin(2.0 * np.pi * stamps / 3.2)
    outputs = [identifier.step(estimate(float(t), 10.0, 5.0, vertical_accel_mps2=float(a)))
               for t, a in zip(stamps, accel)]
    window = stamps > stamps[-1] - CONFIG.window_s
    weighed_with_g = float(np.mean((M + 15.0) * (GRAVITY_MPS2 + accel[window]) / GRAVITY_MPS2 - M))
    assert abs(weighed_with_g - 15.0) > 0.5  # what sum f_z / g would read
    last = outputs[-1]
    assert last.mass_kg == pytest.approx(15.0, abs=1e-6)
    assert last.hand_mass_kg["left"] == pytest.approx(10.0, abs=1e-3)
    assert last.hand_mass_kg["right"] == pytest.approx(5.0, abs=1e-3)


def test_confidence_is_low_at_start_and_rises_as_the_window_fills() -> None:
    identifier = PayloadIdentifier(CONFIG, M)
    outputs = feed(identifier, 0.0, 4.0, 10.0, 10.0)
    confidence = np.array([o.mass_confidence for o in outputs])
    assert confidence[5] < 0.05 and confidence[150] == pytest.approx(0.5, abs=0.02)  # 1.5 s of a 3 s window
    assert np.all(np.diff(confidence) >= -1e-12) and confidence[-1] == pytest.approx(1.0)


def test_a_pick_up_is_detected_the_confidence_drops_then_the_new_mass_is_found() -> None:
    identifier = PayloadIdentifier(CONFIG, M)
    feed(identifier, 0.0, 5.0, 0.0, 0.0)
    after = feed(identifier, 5.0, 12.0, 10.0, 10.0)
    change = next(i for i, o in enumerate(after) if o.last_change_s is not None)
    assert change * 0.01 < 1.0  # detected within a second
    assert min(o.mass_confidence for o in after[: change + 50]) < 0.05  # not usable just after the change
    assert after[-1].mass_kg == pytest.approx(20.0, abs=1e-6) and after[-1].mass_confidence == pytest.approx(1.0)
    assert after[-1].hand_mass_kg["left"] == pytest.approx(10.0, abs=1e-3)


def test_a_drop_of_one_hand_is_found_in_the_split() -> None:
    identifier = PayloadIdentifier(CONFIG, M)
    feed(identifier, 0.0, 5.0, 10.0, 10.0)
    last = feed(identifier, 5.0, 12.0, 10.0, 0.0)[-1]
    assert last.last_change_s is not None and 5.0 < last.last_change_s < 6.0
    assert last.mass_kg == pytest.approx(10.0, abs=1e-6)
    assert last.hand_mass_kg["right"] == pytest.approx(0.0, abs=1e-3) and last.hand_mass_kg["left"] > 9.9


def test_noisy_forces_lower_the_confidence_but_not_the_mean() -> None:
    quiet, noisy = PayloadIdentifier(CONFIG, M), PayloadIdentifier(CONFIG, M)
    rng = np.random.default_rng(3)
    q = feed(quiet, 0.0, 6.0, 10.0, 10.0)[-1]
    n = feed(noisy, 0.0, 6.0, 10.0, 10.0, force_noise_n=60.0, rng=rng)[-1]
    assert n.mass_kg == pytest.approx(20.0, abs=1.5)
    assert n.mass_std_kg > 10 * q.mass_std_kg and n.mass_confidence < 0.9 * q.mass_confidence


def test_no_payload_is_not_located() -> None:
    identifier = PayloadIdentifier(CONFIG, M)
    last = feed(identifier, 0.0, 4.0, 0.0, 0.0)[-1]
    assert last.mass_kg == pytest.approx(0.0, abs=1e-6) and last.location_confidence == 0.0
    np.testing.assert_allclose(last.location_m, (HANDS["left"] + HANDS["right"]) / 2, atol=1e-6)


def test_an_unloaded_sample_is_skipped_and_reset_forgets_everything() -> None:
    identifier = PayloadIdentifier(CONFIG, M)
    feed(identifier, 0.0, 4.0, 10.0, 10.0)
    airborne = estimate(4.0, 10.0, 10.0)
    airborne = ComEstimate(**{**airborne.__dict__, "contact_force_n": dict.fromkeys(LEG_KEYS, np.zeros(3))})
    held = identifier.step(airborne)
    assert held is not None and held.mass_kg == pytest.approx(20.0, abs=1e-6) and held.mass_confidence == 0.0
    identifier.reset()
    assert identifier.step(airborne) is None


@pytest.mark.parametrize(("name", "value"), [("payload_window_s", 0.0), ("payload_change_threshold_kg", -1.0),
                                             ("payload_change_window_s", 5.0), ("payload_min_mass_kg", math.nan)])
def test_bad_parameters_are_rejected_naming_the_parameter(name: str, value: float) -> None:
    with pytest.raises(ConfigError) as error:
        PayloadIdConfig.from_parameters({**default_parameters(), name: value})
    assert error.value.field == name
