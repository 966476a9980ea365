"""Payload identification in the closed loop (tier 3, headless runner): 2 x 10 kg picked up while walking."""

from __future__ import annotations

import numpy as np
import pytest

from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

pytestmark = pytest.mark.scenario


def test_a_payload_picked_up_while_walking_is_weighed_split_and_located() -> None:
    # payload-pickup up to 25 s: walking from 4 s, 2 x 10 kg picked up at 16 s
    result = HeadlessRunner(RunConfig(scenario=load_scenario("payload-pickup"), duration_s=25.0)).run()
    assert not result.fell
    payload = result.metrics["payload_identification"]
    empty, loaded = payload["segments"]
    assert empty["true_hand_kg"] == [0.0, 0.0] and loaded["true_hand_kg"] == [10.0, 10.0]
    assert empty["mass"]["settling_s"] is not None and empty["mass"]["error_mean"] < 1.0  # within 2 kg, mean 1
    assert loaded["mass"]["settling_s"] is not None and loaded["mass"]["settling_s"] < 6.0, loaded["mass"]
    assert loaded["mass"]["error_mean"] < 1.0
    # The left/right split is c_e times (M + m) / m: with issue 14's gait it stays near the 3 kg band's edge
    # (settling 8.8 s in 25 s, 11.8 s in 28 s), so judge its level, not when it last entered the band.
    assert loaded["hands"]["error_median_after_3s"] < 2.0, loaded["hands"]
    assert loaded["hands"]["within_share_after_3s"] > 0.7, loaded["hands"]

    traces = result.analysis.traces
    t, confidence = traces["payload_mass_confidence"].t_s, traces["payload_mass_confidence"].values
    just_after = (t > 16.3) & (t < 17.5)
    assert confidence[just_after].max() < 0.5  # "not usable yet" right after the pick-up
    walking = (t > 8.0) & (t < 16.0)
    assert 0.1 < np.median(confidence[walking]) < 0.8  # walking: usable but not as sure as standing
    standing = (t > 3.0) & (t < 4.0)
    assert np.median(confidence[standing]) > np.median(confidence[walking])

    location = result.analysis.run.series["est_payload_mass"]
    late = location.stamp_s > 22.0
    true = result.analysis.run.series["gt_payload_location"]
    true_late = true.values[true.stamp_s > 22.0].mean(axis=0)
    error_xy = np.linalg.norm(location.values[late, 1:3] - true_late[:2], axis=1)
    assert np.median(error_xy) < 0.08, np.median(error_xy)  # the hands are 0.73 m ahead of the pelvis
