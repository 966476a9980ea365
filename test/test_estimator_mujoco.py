"""ComEstimator wired to the MuJoCo simulation in one process (no ROS), against the simulator's ground truth."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from centauro_payload_walk.estimator import ComEstimate, ComEstimator, default_config
from centauro_payload_walk.robot_model import LEG_KEYS
from sim_bridge.simulation import GroundTruth, SimConfig, Simulation


@pytest.fixture(scope="module")
def sim() -> Iterator[Simulation]:
    yield Simulation(SimConfig())


def run(sim: Simulation, estimator: ComEstimator, duration_s: float) -> Iterator[tuple[ComEstimate, GroundTruth]]:
    """Hold the standing pose; step the estimator every period (every second 5 ms control tick)."""
    ticks_per_step = round(estimator.config.period_s / sim.config.control_period_s)
    for _ in range(round(duration_s / sim.config.control_period_s)):
        sim.step(None)
        if sim.tick % ticks_per_step == 0:
            yield estimator.step(sim.joint_state(), sim.imu()), sim.ground_truth()


def test_standing_contact_forces_and_cop_match_ground_truth(sim: Simulation) -> None:
    sim.reset()
    sim.set_payload(0.0, 0.0)
    estimator = ComEstimator(default_config(), sim.robot)
    checked = 0
    for estimate, truth in run(sim, estimator, 2.0):
        if truth.stamp_s < 1.0:  # the robot settles onto its soft contacts first
            continue
        fz = np.array([estimate.contact_force_n[leg][2] for leg in LEG_KEYS])
        fz_true = np.array([truth.contact_force_n[leg][2] for leg in LEG_KEYS])
        np.testing.assert_allclose(fz, fz_true, rtol=0.10)
        assert fz.sum() == pytest.approx(fz_true.sum(), rel=0.02)
        assert truth.cop_m is not None
        assert np.linalg.norm(estimate.cop_m[:2] - truth.cop_m[:2]) < 0.01
        assert all(estimate.in_stance.values())
        assert np.linalg.norm(estimate.com_offset_m[:2] - truth.com_offset_m[:2]) < 0.02
        checked += 1
    assert checked >= 99


def test_offset_of_hand_payloads_is_estimated(sim: Simulation) -> None:
    """2 x 10 kg put into the hands while standing: the estimate follows the true offset (true minus nominal CoM)."""
    sim.reset()
    sim.set_payload(0.0, 0.0)
    estimator = ComEstimator(default_config(), sim.robot)
    for _ in run(sim, estimator, 1.0):
        pass
    sim.set_payload(10.0, 10.0)
    errors, true_offsets = [], []
    for estimate, truth in run(sim, estimator, 4.0):
        if truth.stamp_s >= 3.0:  # 2 s after the payload arrived
            errors.append(np.linalg.norm(estimate.com_offset_m[:2] - truth.com_offset_m[:2]))
            true_offsets.append(truth.com_offset_m[0])
    assert min(true_offsets) > 0.04  # the payload really shifts the CoM
    assert max(errors) < 0.02, f"offset error up to {max(errors):.3f} m"
