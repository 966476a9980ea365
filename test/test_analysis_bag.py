"""`payload_walk analyze` on synthetic bags built here: known answers, comparison, missing topics, bad files."""

from __future__ import annotations

import json
import os
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from centauro_payload_walk.analysis.bag_reader import raw_messages, read_bag
from centauro_payload_walk.analysis.run_data import load_run
from centauro_payload_walk.cli.payload_walk import main as payload_walk
from centauro_payload_walk.contract import FOOT_KEYS, topic
from centauro_payload_walk.recording.bag_writer import BagWriter
from centauro_payload_walk.recording.topic_info import RecordedTopic
from centauro_payload_walk.robot_model import GRAVITY_MPS2, load_robot_model

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
HALF_WIDTH_M, HALF_LENGTH_M = 0.25, 0.3  # support rectangle around the pelvis; 0.25 is exact in float32 (Point32)
PAYLOAD_KG = (10.0, 10.0)


@dataclass
class SyntheticRun:
    """What the bag was built from: the known answers."""

    stamps_s: np.ndarray
    cop_outside_m: list[float] = field(default_factory=list)
    zmp_outside_m: list[float] = field(default_factory=list)
    offset_errors_m: list[float] = field(default_factory=list)
    forward_m: float = 0.0
    fall_time_s: float | None = None
    loop_max_ms: float = 0.0
    on_two_feet: int = 0  # samples with a two-vertex support polygon (the plan has four feet then)
    zmp_outside_on_two_feet: int = 0
    contact_changes: int = 0  # planned lift-offs and touchdowns


def _time(stamp_s: float):  # type: ignore[no-untyped-def]
    ns = int(round(stamp_s * 1e9))
    return T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(stamp_s: float):  # type: ignore[no-untyped-def]
    return T["std_msgs/msg/Header"](stamp=_time(stamp_s), frame_id="world")


def _vec(kind: str, xyz) -> object:  # type: ignore[no-untyped-def]
    return T[f"geometry_msgs/msg/{kind}"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def _msg(key: str, stamp_s: float, value) -> object:  # type: ignore[no-untyped-def]
    kind = topic(key).type
    if kind == "geometry_msgs/msg/PointStamped":
        return T[kind](header=_header(stamp_s), point=_vec("Point", value))
    if kind == "geometry_msgs/msg/Vector3Stamped":
        return T[kind](header=_header(stamp_s), vector=_vec("Vector3", value))
    if kind == "geometry_msgs/msg/WrenchStamped":
        wrench = T["geometry_msgs/msg/Wrench"](force=_vec("Vector3", value), torque=_vec("Vector3", (0, 0, 0)))
        return T[kind](header=_header(stamp_s), wrench=wrench)
    if kind == "geometry_msgs/msg/PolygonStamped":
        points = [T["geometry_msgs/msg/Point32"](x=float(x), y=float(y), z=float(z)) for x, y, z in value]
        return T[kind](header=_header(stamp_s), polygon=T["geometry_msgs/msg/Polygon"](points=points))
    if kind == "nav_msgs/msg/Odometry":
        zero = (0.0, 0.0, 0.0)
        pose = T["geometry_msgs/msg/Pose"](position=_vec("Point", value), orientation=T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=0.0, w=1.0))
        odom = T[kind](
            header=_header(stamp_s),
            child_frame_id="pelvis",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=_vec("Vector3", zero), angular=_vec("Vector3", zero)),
                covariance=np.zeros(36),
            ),
        )
        return odom
    if kind == "std_msgs/msg/UInt32":
        return T[kind](data=int(value))
    if kind == "std_msgs/msg/Float64MultiArray":
        layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        return T[kind](layout=layout, data=np.asarray(value, dtype=np.float64))
    if kind == "std_msgs/msg/UInt8MultiArray":
        layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        return T[kind](layout=layout, data=np.asarray(value, dtype=np.uint8))
    if kind == "geometry_msgs/msg/Twist":
        return T[kind](linear=_vec("Vector3", (value[0], value[1], 0.0)), angular=_vec("Vector3", (0.0, 0.0, value[2])))
    if kind == "rosgraph_msgs/msg/Clock":
        return T[kind](clock=_time(stamp_s))
    raise AssertionError(kind)


def _diagnostics(stamp_s: float, values: dict[str, float]) -> object:
    pairs = [T["diagnostic_msgs/msg/KeyValue"](key=k, value=f"{v:.6g}") for k, v in values.items()]
    pairs.append(T["diagnostic_msgs/msg/KeyValue"](key="solver", value="ok"))  # non-numeric: ignored
    status = T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0, name="/com_estimator", message="ok", hardware_id="sim", values=pairs
    )
    return T["diagnostic_msgs/msg/DiagnosticArray"](header=_header(stamp_s), status=[status])


def write_synthetic_bag(
    path: Path,
    samples: int = 1000,
    period_s: float = 0.01,
    start_s: float = 2.0,
    skip: tuple[str, ...] = (),
    fall_at_sample: int | None = None,
    wall_clock_offset_s: float | None = None,
) -> SyntheticRun:
    """A walk at 0.1 m/s as commanded; the true CoP is outside the support rectangle in every 4th sample, the ZMP in
    every 10th; samples 300-309 stand on two feet (the plan has four; the CoP and ZMP are on their line unless
    outside); the plan swings lf over samples 600-699.

    wall_clock_offset_s: log times on a wall clock running at twice the sim rate from this offset (recorder without
    use_sim_time); otherwise log time = stamp.
    """
    stamps = start_s + period_s * np.arange(samples)
    known = SyntheticRun(stamps_s=stamps)
    nominal = load_robot_model().total_mass_kg
    weight_n = (nominal + sum(PAYLOAD_KG)) * GRAVITY_MPS2
    specs = {key: topic(key) for key in (
        "clock", "gt_cop", "gt_zmp", "gt_support_polygon", "gt_odom", "gt_com", "gt_com_offset", "est_com",
        "est_com_offset", "gt_non_foot_contacts", "gt_payload_mass", "diagnostics", "cmd_vel", "planner_contacts",
        *(f"gt_contact_force_{f}" for f in FOOT_KEYS), *(f"est_contact_force_{f}" for f in FOOT_KEYS),
    ) if key not in skip}
    with BagWriter(path, chunk_size_bytes=16 * 1024) as writer:
        for spec in specs.values():
            writer.add_topic(RecordedTopic(name=spec.name, type=spec.type, type_description_hash=""))

        def put(key: str, stamp_s: float, message: object) -> None:
            if key in specs:
                log_s = stamp_s if wall_clock_offset_s is None else wall_clock_offset_s + 2.0 * stamp_s
                data = bytes(STORE.serialize_cdr(message, specs[key].type))
                writer.write(specs[key].name, int(round(log_s * 1e9)), data)

        true_offset = np.array([0.10, -0.01, 0.0])
        for k, stamp in enumerate(stamps):
            x = 0.1 * (stamp - start_s)
            pelvis_z = 0.79 if fall_at_sample is None or k < fall_at_sample else 0.30
            if fall_at_sample is not None and k == fall_at_sample:
                known.fall_time_s = stamp - start_s
            put("clock", stamp, _msg("clock", stamp, None))
            put("gt_odom", stamp, _msg("gt_odom", stamp, (x, 0.0, pelvis_z)))
            # climbing a 15 cm step: the front feet are up from sample 500, the hind ones from 800
            front_z, hind_z = 0.15 * (k >= 500), 0.15 * (k >= 800)
            square = [(x - HALF_LENGTH_M, -HALF_WIDTH_M, hind_z), (x + HALF_LENGTH_M, -HALF_WIDTH_M, front_z),
                      (x + HALF_LENGTH_M, HALF_WIDTH_M, front_z), (x - HALF_LENGTH_M, HALF_WIDTH_M, hind_z)]
            two_feet = 300 <= k < 310
            put("gt_support_polygon", stamp, _msg("gt_support_polygon", stamp, square[:2] if two_feet else square))
            put("cmd_vel", stamp, _msg("cmd_vel", stamp, (0.1, 0.0, 0.0)))
            put("planner_contacts", stamp, _msg("planner_contacts", stamp, (0 if 600 <= k < 700 else 1, 1, 1, 1)))
            known.on_two_feet += two_feet
            if k % 4 == 0:
                outside = 0.01 * (1 + (k // 4) % 5)
                known.cop_outside_m.append(outside)
                cop_y = -HALF_WIDTH_M - outside if two_feet else HALF_WIDTH_M + outside
            else:
                cop_y = -HALF_WIDTH_M if two_feet else 0.5 * HALF_WIDTH_M * np.sin(k)  # anywhere inside
            put("gt_cop", stamp, _msg("gt_cop", stamp, (x + 0.05, cop_y, 0.0)))
            if k % 10 == 5:
                outside = 0.002 * (1 + (k // 10) % 3)
                known.zmp_outside_m.append(outside)
                known.zmp_outside_on_two_feet += two_feet
                zmp_y = -HALF_WIDTH_M - outside
            else:
                zmp_y = -HALF_WIDTH_M if two_feet else 0.9 * HALF_WIDTH_M * np.cos(k)  # on the two feet's line
            put("gt_zmp", stamp, _msg("gt_zmp", stamp, (x - 0.05, zmp_y, 0.0)))
            put("gt_com_offset", stamp, _msg("gt_com_offset", stamp, true_offset))
            put("gt_com", stamp, _msg("gt_com", stamp, (x + 0.1, -0.01, 0.7)))
            for foot in FOOT_KEYS:
                put(f"gt_contact_force_{foot}", stamp, _msg(f"gt_contact_force_{foot}", stamp, (0, 0, weight_n / 4)))
            put("gt_non_foot_contacts", stamp, _msg("gt_non_foot_contacts", stamp, 0 if pelvis_z > 0.5 else 2))
            put("gt_payload_mass", stamp, _msg("gt_payload_mass", stamp, PAYLOAD_KG))
            if k % 2 == 0:  # the estimator runs at half the rate
                error = 0.01 if k % 4 == 0 else 0.04
                known.offset_errors_m.append(error)
                put("est_com_offset", stamp, _msg("est_com_offset", stamp, true_offset + np.array([error, 0.0, 0.0])))
                put("est_com", stamp, _msg("est_com", stamp, (x + 0.1 + error, -0.01, 0.7)))
                for foot in FOOT_KEYS:
                    put(f"est_contact_force_{foot}", stamp,
                        _msg(f"est_contact_force_{foot}", stamp, (1.0, -1.0, 1.01 * weight_n / 4)))
            if k % 100 == 0:
                loop_max = 2.0 + k / 100
                known.loop_max_ms = max(known.loop_max_ms, loop_max)
                put("diagnostics", stamp, _diagnostics(stamp, {
                    "loop_time_p50_ms": 1.0, "loop_time_p99_ms": 1.8, "loop_time_max_ms": loop_max,
                    "deadline_misses": float(k // 100), "rejected_inputs": 0.0,
                }))
        known.forward_m = 0.1 * (stamps[-1] - start_s) if samples else 0.0
        known.contact_changes = 2
    return known


def _analyze(*argv: str) -> int:
    return payload_walk(["analyze", *argv, "--quiet"])


def _metrics(out: Path) -> list[dict]:
    return json.loads((out / "metrics.json").read_text())["runs"]


def test_known_answers_from_a_synthetic_bag(tmp_path: Path) -> None:
    known = write_synthetic_bag(tmp_path / "walk")
    assert _analyze(str(tmp_path / "walk"), "--out", str(tmp_path / "out")) == 0
    (run,) = _metrics(tmp_path / "out")
    expected = (("cop_violation", known.cop_outside_m, 0.25), ("zmp_violation", known.zmp_outside_m, 0.1))
    for group, outside, share in expected:
        stats = run[group]
        assert stats["samples"] == len(known.stamps_s)
        assert stats["violations"] == len(outside)
        assert stats["share"] == pytest.approx(share, abs=1e-12)
        assert stats["distance_mean_m"] == pytest.approx(np.mean(outside), abs=1e-9)
        assert stats["distance_max_m"] == pytest.approx(max(outside), abs=1e-9)
        # every violation here is one sample: none is kept for 20 ms, all are short ones
        assert stats["sustained_distance_max_m"] == 0.0 and stats["short_violations_share"] == 1.0
        assert stats["distance_max_samples"] == 1
    zmp = run["zmp_violation"]  # the first 0.006 m sample is k = 25, on four feet, four before and after
    assert zmp["distance_max_at_s"] == pytest.approx(known.stamps_s[25] - known.stamps_s[0], abs=1e-9)
    assert zmp["distance_max_loaded_feet"] == 4 and zmp["distance_max_loaded_feet_before_after"] == [4, 4]

    error = run["com_offset_error"]
    assert error["samples"] == len(known.offset_errors_m)
    assert error["mean_m"] == pytest.approx(np.mean(known.offset_errors_m), abs=1e-9)
    assert error["max_m"] == pytest.approx(max(known.offset_errors_m), abs=1e-9)
    assert error["share_below_small"] == pytest.approx(np.mean(np.array(known.offset_errors_m) < 0.03))
    assert run["com_error"]["mean_m"] == pytest.approx(np.mean(known.offset_errors_m), abs=1e-9)
    assert run["com_offset"]["true_mean_xy_m"] == pytest.approx([0.10, -0.01])

    force = run["vertical_force"]
    weight = (load_robot_model().total_mass_kg + sum(PAYLOAD_KG)) * GRAVITY_MPS2
    assert force["weight_mean_n"] == pytest.approx(weight)
    assert force["true_relative_error_mean"] == pytest.approx(0.0, abs=1e-9)
    assert force["estimated_relative_error_mean"] == pytest.approx(0.01, abs=1e-9)

    zmp = run["zmp_violation"]["by_loaded_feet"]
    assert zmp["fewer than 3"]["samples"] == known.on_two_feet
    assert zmp["fewer than 3"]["violation_share"] == pytest.approx(known.zmp_outside_on_two_feet / known.on_two_feet)
    assert zmp["4"]["samples"] == len(known.stamps_s) - known.on_two_feet and zmp["3"]["samples"] == 0
    feet = run["loaded_feet"]
    excluded = 3 * known.contact_changes  # the sample of each change and its neighbours, 10 ms away
    assert feet["judged_samples"] == len(known.stamps_s) - excluded
    assert feet["fewer_than_three_share"] == pytest.approx(known.on_two_feet / feet["judged_samples"])
    assert feet["fewer_than_planned_share"] == pytest.approx(known.on_two_feet / feet["judged_samples"])
    assert feet["share_by_count"]["2"] == pytest.approx(known.on_two_feet / len(known.stamps_s))
    tracking = run["tracking"]
    assert tracking["commanded_distance_m"] == pytest.approx(known.forward_m, abs=1e-6)
    assert tracking["position_error_m"] == pytest.approx(0.0, abs=1e-6)
    assert tracking["heading_error_deg"] == pytest.approx(0.0, abs=1e-9) and tracking["within_tolerance"]

    walked = run["distance_walked"]
    assert walked["forward_m"] == pytest.approx(known.forward_m)
    assert walked["path_length_m"] == pytest.approx(known.forward_m)
    assert run["falls"]["available"] and not run["falls"]["fell"]
    assert run["falls"]["start_ground_z_m"] == 0.0
    raised = run["raised_ground"]
    assert raised["max_feet_raised"] == 4
    assert raised["all_four_raised_first_s"] == pytest.approx(known.stamps_s[800] - known.stamps_s[0])

    node = run["loop_times"]["nodes"]["/com_estimator"]
    assert node["loop_time_max_ms"] == pytest.approx(known.loop_max_ms)
    assert node["deadline_misses"] == (len(known.stamps_s) - 1) // 100
    assert run["duration_s"] == pytest.approx(known.stamps_s[-1] - known.stamps_s[0])

    report = (tmp_path / "out" / "report.md").read_text()
    assert "| true CoP outside the support polygon [% of samples] | 25.00 |" in report
    assert "| true ZMP outside the support polygon [% of samples] | 10.00 |" in report
    assert "| loaded feet on raised ground (step), max | 4 (all four from 8.0 s) |" in report
    for png in ("fig3_com_estimation", "fig5_com_offset", "fig6_contact_forces", "fig7_vertical_force_sum",
                "fig8_zmp_violation", "fig8_cop_violation"):
        path = tmp_path / "out" / f"{png}.png"
        assert path.stat().st_size < 200_000, f"{png} is {path.stat().st_size} bytes"
        assert f"({png}.png)" in report


def test_fall_is_found_by_height_and_non_foot_contacts_on_the_sim_clock(tmp_path: Path) -> None:
    """Recorded on a wall clock: headerless topics (UInt32) are mapped onto the sim time of the stamps."""
    known = write_synthetic_bag(tmp_path / "fall", samples=400, fall_at_sample=250, wall_clock_offset_s=1.7e9)
    run = load_run(tmp_path / "fall", "fall")
    contacts = run.series["gt_non_foot_contacts"]
    np.testing.assert_allclose(contacts.stamp_s, known.stamps_s, atol=1e-6)
    assert _analyze(str(tmp_path / "fall"), "--out", str(tmp_path / "out"), "--no-plots") == 0
    falls = _metrics(tmp_path / "out")[0]["falls"]
    assert falls["fell"]
    assert falls["time_s"] == pytest.approx(known.fall_time_s, abs=1e-6)

    write_synthetic_bag(tmp_path / "fall_contacts_only", samples=400, fall_at_sample=250,
                        skip=("gt_odom",))
    assert _analyze(str(tmp_path / "fall_contacts_only"), "--out", str(tmp_path / "out2"), "--no-plots") == 0
    falls = _metrics(tmp_path / "out2")[0]["falls"]
    assert falls["fell"] and "non-foot" in falls["reason"]
    assert falls["criteria_checked"] == ["non-foot contacts"]


def test_several_bags_side_by_side_and_a_missing_topic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_synthetic_bag(tmp_path / "reactive", samples=400)
    write_synthetic_bag(tmp_path / "nominal", samples=400, skip=("gt_cop", "est_contact_force_rh"))
    out = tmp_path / "out"
    assert _analyze(str(tmp_path / "reactive"), str(tmp_path / "nominal"), "--out", str(out)) == 0
    reactive, nominal = _metrics(out)
    assert (reactive["label"], nominal["label"]) == ("reactive", "nominal")
    assert reactive["cop_violation"]["available"] and nominal["zmp_violation"]["available"]
    assert nominal["cop_violation"] == {"available": False, "reason": f"topic {topic('gt_cop').name} is not in the bag"}
    assert "estimated_sum_mean_n" not in nominal["vertical_force"]
    assert nominal["vertical_force"]["true_relative_error_mean"] == pytest.approx(0.0, abs=1e-9)
    assert nominal["com_offset_error"]["available"] and nominal["distance_walked"]["available"]
    report = (out / "report.md").read_text()
    assert "| metric | reactive | nominal |" in report
    assert "| true CoP outside the support polygon [% of samples] | 25.00 | n/a |" in report
    assert "| true ZMP outside the support polygon [% of samples] | 10.00 | 10.00 |" in report
    assert (out / "fig6_contact_forces_reactive.png").is_file() and (out / "fig6_contact_forces_nominal.png").is_file()
    assert "reactive:" in capsys.readouterr().out


def _assert_clean_error(capsys: pytest.CaptureFixture[str], code: int, *expected: str) -> None:
    captured = capsys.readouterr()
    assert code != 0
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("payload_walk analyze: error: ")
    assert "Traceback" not in captured.err + captured.out
    for text in expected:
        assert text in lines[0]


def test_bad_files_give_one_error_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "out")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    _assert_clean_error(capsys, _analyze(str(empty), "--out", out), "empty")

    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(os.urandom(4096))
    _assert_clean_error(capsys, _analyze(str(garbage), "--out", out), "not an MCAP file")

    foreign = tmp_path / "notes.txt"
    foreign.write_text("not a bag\n")
    _assert_clean_error(capsys, _analyze(str(foreign), "--out", out), "not an MCAP file")

    _assert_clean_error(capsys, _analyze(str(tmp_path / "nowhere"), "--out", out), "does not exist")

    (tmp_path / "empty_dir").mkdir()
    _assert_clean_error(capsys, _analyze(str(tmp_path / "empty_dir"), "--out", out), "no .mcap file")

    sqlite_bag = tmp_path / "db3_bag"
    sqlite_bag.mkdir()
    sqlite3.connect(sqlite_bag / "db3_bag_0.db3").execute("CREATE TABLE topics (id INTEGER)").connection.commit()
    _assert_clean_error(capsys, _analyze(str(sqlite_bag), "--out", out), "sqlite3")

    write_synthetic_bag(tmp_path / "no_messages", samples=0)  # finalised by a recorder stopped before any message
    assert sum(read_bag(tmp_path / "no_messages", topics=()).message_counts.values()) == 0
    _assert_clean_error(capsys, _analyze(str(tmp_path / "no_messages"), "--out", out), "holds no message")

    write_synthetic_bag(tmp_path / "good", samples=200)
    mcap = next((tmp_path / "good").glob("*.mcap"))
    head = tmp_path / "head.mcap"
    head.write_bytes(mcap.read_bytes()[:40])  # magic and part of the header record only
    _assert_clean_error(capsys, _analyze(str(head), "--out", out), "head.mcap")
    assert not (tmp_path / "out" / "metrics.json").exists()


def test_a_cut_bag_is_analysed_up_to_the_cut_and_a_corrupt_one_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    known = write_synthetic_bag(tmp_path / "good", samples=1000)
    data = next((tmp_path / "good").glob("*.mcap")).read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) // 2])  # as a killed recorder leaves it: no metadata.yaml
    assert _analyze(str(cut), "--out", str(tmp_path / "out_cut"), "--no-plots") == 0
    err = capsys.readouterr().err
    assert "warning: cut: cut_0.mcap: cut off inside the record" in err and "Traceback" not in err
    samples = _metrics(tmp_path / "out_cut")[0]["cop_violation"]["samples"]
    assert 0 < samples < len(known.stamps_s)

    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0xFF  # inside a complete compressed chunk: its CRC or its decompression fails
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(bytes(flipped))
    _assert_clean_error(capsys, _analyze(str(corrupt), "--out", str(tmp_path / "out_corrupt")), "is corrupt")


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_raw_messages_of_a_bag_being_written_are_read_bags(tmp_path: Path, compression: str) -> None:
    """raw_messages (the scenario driver's judging of its own run's bag) gives read_bag's messages of the topics
    asked for, as bytes with their log times, from a finished bag, an open one after a flush (the open chunk on disk,
    no summary) and a copy cut inside a chunk (a prefix, no error)."""
    written = write_synthetic_bag(tmp_path / "full", samples=300)
    zmp, polygon = topic("gt_zmp"), topic("gt_support_polygon")
    expected = read_bag(tmp_path / "full", [zmp.name, polygon.name]).messages
    raw = list(raw_messages(tmp_path / "full", [zmp.name, polygon.name]))
    assert [(name, t) for name, t, _ in raw if name == zmp.name] == [(zmp.name, t) for t, _ in expected[zmp.name]]
    assert len([1 for name, _, _ in raw if name == polygon.name]) == len(expected[polygon.name]) == 300
    assert [STORE.deserialize_cdr(bytes(data), zmp.type).point.y for name, _, data in raw if name == zmp.name] == [
        m.point.y for _, m in expected[zmp.name]]

    with BagWriter(tmp_path / "open", compression, chunk_size_bytes=4096) as writer:
        writer.add_topic(RecordedTopic(name=zmp.name, type=zmp.type, type_description_hash=""))
        for k, stamp in enumerate(written.stamps_s):
            writer.write(zmp.name, int(round(stamp * 1e9)), bytes(STORE.serialize_cdr(_msg("gt_zmp", stamp, (k, 0, 0)),
                                                                                         zmp.type)))
            if k == 199:
                writer.flush()
                open_bag = [(int(STORE.deserialize_cdr(bytes(d), zmp.type).point.x), t)
                            for _, t, d in raw_messages(tmp_path / "open", [zmp.name])]
                assert open_bag == [(i, int(round(s * 1e9))) for i, s in enumerate(written.stamps_s[:200])]
    data = next((tmp_path / "open").glob("*.mcap")).read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    cut = [int(STORE.deserialize_cdr(bytes(d), zmp.type).point.x) for _, _, d in raw_messages(tmp_path / "cut.mcap",
                                                                                                 [zmp.name])]
    assert cut == list(range(len(cut))) and 0 < len(cut) < 300
    assert not list(raw_messages(tmp_path / "full", ["/not/in/the/bag"]))



def test_raw_messages_stop_at_a_record_the_recorder_is_still_writing(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The recorder appends to the bag while the driver reads it: a record read short ends the file, so the rest of
    it, appended right after, is not taken for the next record (it was: a bad length, a garbage read, and the
    driver died, lockstep soak 2026-12-18)."""
    zmp = topic("gt_zmp")
    with BagWriter(tmp_path / "bag", "none", chunk_size_bytes=4096) as writer:
        writer.add_topic(RecordedTopic(name=zmp.name, type=zmp.type, type_description_hash=""))
        for k in range(300):
            writer.write(zmp.name, 1000 + k, bytes(STORE.serialize_cdr(_msg("gt_zmp", 1e-6 * k, (k, 0, 0)), zmp.type)))
    data = next((tmp_path / "bag").glob("*.mcap")).read_bytes()
    growing = tmp_path / "growing.mcap"
    growing.write_bytes(data[: len(data) // 2])
    real_open = Path.open

    class AppendAfterAShortRead:  # the recorder writing the rest the moment a read comes back short
        def __init__(self, stream: Any) -> None:
            self._stream = stream

        def read(self, size: int) -> bytes:
            got = self._stream.read(size)
            if 0 < len(got) < size and growing.stat().st_size < len(data):
                with real_open(growing, "ab") as appending:
                    appending.write(data[len(data) // 2:])
            return got  # type: ignore[no-any-return]

        def __getattr__(self, name: str) -> Any:
            return getattr(self._stream, name)

        def __enter__(self) -> AppendAfterAShortRead:
            return self

        def __exit__(self, *exc: object) -> None:
            self._stream.close()

    def open_growing(path: Path, *args: Any, **kwargs: Any) -> Any:
        stream = real_open(path, *args, **kwargs)
        return AppendAfterAShortRead(stream) if path == growing else stream

    monkeypatch.setattr(Path, "open", open_growing)
    read = [int(STORE.deserialize_cdr(bytes(d), zmp.type).point.x) for _, _, d in raw_messages(growing, [zmp.name])]
    assert growing.stat().st_size == len(data)  # the rest came while it read
    assert read == list(range(len(read))) and 0 < len(read) < 300
