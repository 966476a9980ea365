"""The analyzer's payload-identification metrics from a synthetic bag with known answers (bag reader path)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_analysis_bag import STORE, T, _header, _msg, _vec

from centauro_payload_walk.cli.payload_walk import main as payload_walk
from centauro_payload_walk.contract import topic
from centauro_payload_walk.recording.bag_writer import BagWriter
from centauro_payload_walk.recording.topic_info import RecordedTopic

CHANGE_S = 4.0
TRUE_LOCATION = np.array([0.75, 0.0833, -0.07])


def _array(labels: str, values: tuple[float, ...]) -> object:
    dim = T["std_msgs/msg/MultiArrayDimension"](label=labels, size=len(values), stride=len(values))
    layout = T["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0)
    return T["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.asarray(values, dtype=np.float64))


def _mass(stamp_s: float, mass_kg: float, location: np.ndarray) -> object:
    zero = 0.0
    inertia = T["geometry_msgs/msg/Inertia"](m=mass_kg, com=_vec("Vector3", location), ixx=zero, ixy=zero, ixz=zero,
                                              iyy=zero, iyz=zero, izz=zero)
    return T["geometry_msgs/msg/InertiaStamped"](header=_header(stamp_s), inertia=inertia)


def write_payload_bag(path: Path) -> None:
    """10 s at 100 Hz: no payload, then (10, 5) kg from 4 s; the estimate is right 1 s (mass, hands) and 2 s
    (location) after the change; confident before the change and from 6 s on."""
    keys = ("clock", "gt_payload_mass", "gt_payload_location", "est_payload_mass", "est_payload_hands",
            "est_payload_confidence")
    specs = {key: topic(key) for key in keys}
    with BagWriter(path, chunk_size_bytes=16 * 1024) as writer:
        for spec in specs.values():
            writer.add_topic(RecordedTopic(name=spec.name, type=spec.type, type_description_hash=""))

        def put(key: str, stamp_s: float, message: object) -> None:
            writer.write(specs[key].name, int(round(stamp_s * 1e9)), bytes(STORE.serialize_cdr(message,
                                                                                                specs[key].type)))

        for k in range(1000):
            t = 0.01 * k
            changed = t >= CHANGE_S - 1e-9
            truth = (10.0, 5.0) if changed else (0.0, 0.0)
            location = TRUE_LOCATION if changed else np.array([0.75, 0.0, -0.07])
            if not changed:
                mass, hands, where, confidence = 0.3, (0.2, 0.1), location, (0.9, 0.0)
            elif t < CHANGE_S + 1.0 - 1e-9:
                mass, hands, where, confidence = 7.0, (3.5, 3.5), location + np.array([0.3, 0.0, 0.0]), (0.0, 0.0)
            else:
                error = 0.3 if t < CHANGE_S + 2.0 - 1e-9 else 0.05
                mass, hands, where = 15.5, (10.0, 5.5), location + np.array([error, 0.0, 0.0])
                confidence = (0.8, 0.4) if t >= CHANGE_S + 2.0 - 1e-9 else (0.2, 0.0)
            put("clock", t, _msg("clock", t, None))
            put("gt_payload_mass", t, _array("left,right", truth))
            put("gt_payload_location", t, _msg("gt_payload_location", t, location))
            put("est_payload_mass", t, _mass(t, mass, where))
            put("est_payload_hands", t, _array("left,right", hands))
            put("est_payload_confidence", t, _array("mass,location", confidence))


def test_payload_identification_metrics_from_a_bag(tmp_path: Path) -> None:
    write_payload_bag(tmp_path / "payload")
    assert payload_walk(["analyze", str(tmp_path / "payload"), "--out", str(tmp_path / "out"), "--quiet",
                         "--no-plots"]) == 0
    (run,) = json.loads((tmp_path / "out" / "metrics.json").read_text())["runs"]
    payload = run["payload_identification"]
    assert payload["available"], payload
    empty, loaded = payload["segments"]
    assert empty["true_hand_kg"] == [0.0, 0.0] and "location" not in empty  # nothing to locate
    assert empty["mass"]["settling_s"] == pytest.approx(0.0) and empty["mass"]["error_max"] == pytest.approx(0.3)
    assert loaded["start_s"] == pytest.approx(CHANGE_S) and loaded["true_hand_kg"] == [10.0, 5.0]
    assert loaded["mass"]["settling_s"] == pytest.approx(1.0)
    assert loaded["mass"]["error_mean"] == pytest.approx(0.5) and loaded["mass"]["error_max"] == pytest.approx(0.5)
    assert loaded["hands"]["settling_s"] == pytest.approx(1.0) and loaded["hands"]["error_max"] == pytest.approx(0.5)
    assert loaded["location"]["settling_s"] == pytest.approx(2.0)
    assert loaded["mass"]["error_median_after_3s"] == pytest.approx(0.5)
    assert loaded["mass"]["within_share_after_3s"] == 1.0 and loaded["location"]["within_share_after_3s"] == 1.0
    assert loaded["location"]["error_max"] == pytest.approx(0.05, abs=1e-6)
    assert loaded["confident_share"] == pytest.approx(4.0 / 6.0, abs=0.01)
    assert loaded["first_confident_s"] == pytest.approx(2.0) and loaded["confident_mass_error_max_kg"] == 0.5
    assert payload["mass_settling_max_s"] == pytest.approx(1.0) and payload["mass_never_settled"] == 0
    assert payload["location_error_after_settling_max"] == pytest.approx(0.05, abs=1e-6)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "| payload mass: slowest settling [s] / largest error after [kg] | 1.00 / 0.50 |" in report
