"""bag_recorder over real DDS: live round trip, sim time, SIGINT/SIGTERM finalise, SIGKILL stays analysable."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, Point32, PointStamped, Polygon, PolygonStamped, WrenchStamped
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from centauro_payload_walk.cli.payload_walk import main as payload_walk
from centauro_payload_walk.cli.record import add_arguments, parameter_values
from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.ros.recorder_node import BagRecorder

REPO = Path(__file__).resolve().parent.parent
STORE = get_typestore(Stores.ROS2_JAZZY)


def _point(i: int, stamp_s: float = 0.0) -> PointStamped:
    msg = PointStamped()
    msg.header.stamp.sec = int(stamp_s)
    msg.header.frame_id = "world"
    msg.point.x, msg.point.y = float(i), -0.5
    return msg


def _publish_all(publisher, messages) -> None:  # type: ignore[no-untyped-def]
    for msg in messages:
        publisher.publish(msg)
        time.sleep(0.002)


def test_live_round_trip_with_selection_and_sim_time(spinner, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    bag = tmp_path / "live"
    source = spinner.add(Node("recording_source"))
    points = source.create_publisher(PointStamped, "/rec_test/points", 100)
    wrenches = source.create_publisher(WrenchStamped, "/rec_test/wrench", 100)
    ignored = source.create_publisher(String, "/rec_test/ignored", 10)
    clock = source.create_publisher(Clock, topic_name("clock"), 10)
    recorder = spinner.add(BagRecorder(parameter_overrides=[
        Parameter("bag_path", value=str(bag)),
        Parameter("topics", value="/rec_test/points, /rec_test/wrench"),
        Parameter("discovery_period_s", value=0.1),
        Parameter("flush_period_s", value=0.2),
        Parameter("use_sim_time", value=True),
    ]))
    spinner.wait_for(lambda: points.get_subscription_count() and wrenches.get_subscription_count(), 10.0, "recorder")
    # its sim clock from /clock's bytes (ros/input_clock.py), not rclpy's deserialising TimeSource reader
    assert [s.raw for s in recorder.subscriptions if s.topic_name == "/clock"] == [True]
    sim_now = Clock()
    sim_now.clock.sec = 100
    for _ in range(20):
        clock.publish(sim_now)
        time.sleep(0.01)
    _publish_all(points, [_point(i, 100.0) for i in range(60)])
    wrench = WrenchStamped()
    wrench.wrench.force.z = 321.0
    _publish_all(wrenches, [wrench] * 30)
    ignored.publish(String(data="not recorded"))
    spinner.wait_for(lambda: recorder._writer.summary().message_count == 90, 10.0, "90 messages written")
    endpoint_hash = str(source.get_publishers_info_by_topic("/rec_test/points")[0].topic_type_hash)
    recorder.finish()

    with Reader(bag) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert set(connections) == {"/rec_test/points", "/rec_test/wrench"}
        assert connections["/rec_test/points"].digest == endpoint_hash
        assert endpoint_hash == STORE.hash_rihs01("geometry_msgs/msg/PointStamped")
        assert connections["/rec_test/wrench"].ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
        point_messages = reader.messages([connections["/rec_test/points"]])
        received = [(t, STORE.deserialize_cdr(data, c.msgtype)) for c, t, data in point_messages]
        assert [int(m.point.x) for _, m in received] == list(range(60))
        assert all(m.header.frame_id == "world" and m.header.stamp.sec == 100 for _, m in received)
        assert all(100e9 <= t < 101e9 for t, _ in received), "log times come from the sim clock"
        wrench_messages = reader.messages([connections["/rec_test/wrench"]])
        assert [STORE.deserialize_cdr(d, c.msgtype).wrench.force.z for c, _, d in wrench_messages] == [321.0] * 30
    with (bag / "live_0.mcap").open("rb") as stream:
        mcap = make_reader(stream)
        assert sum(1 for _ in mcap.iter_messages()) == 90
        assert mcap.get_summary().statistics.message_count == 90


def _start_recorder(
    bag: Path, topics: str, flush_period_s: float = 0.2, write_period_s: float = 0.05, queue_depth: int = 100
) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "centauro_payload_walk.ros.recorder_node", "--ros-args",
         "-p", f"bag_path:={bag}", "-p", f"topics:={topics}", "-p", "discovery_period_s:=0.1",
         "-p", f"flush_period_s:={flush_period_s}", "-p", f"write_period_s:={write_period_s}",
         "-p", f"queue_depth:={queue_depth}"],
        cwd=REPO, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )


def _stop(process: subprocess.Popen[bytes], sig: int) -> str:
    process.send_signal(sig)
    try:
        output, _ = process.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
        raise AssertionError(f"recorder did not stop on signal {sig}: {output.decode()}") from None
    return output.decode()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_finalises_the_bag_with_nothing_lost(spinner, tmp_path: Path, sig: int) -> None:  # type: ignore[no-untyped-def]
    bag = tmp_path / "signalled"
    source = spinner.add(Node("signal_source"))
    # depth 200 on both sides: every message is kept until the recorder takes it, even when a loaded machine delays
    # the recorder (at depth 100 it did not get all 200 within 20 s in a CI run at load 20-30)
    publisher = source.create_publisher(PointStamped, "/rec_sig/points", 200)
    received = {"count": 0}  # the recorder's own count (written + queued) from its /diagnostics

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "/bag_recorder":
                values = {kv.key: kv.value for kv in status.values}
                received["count"] = int(values["messages_written"]) + int(values["queued_messages"])

    source.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    # written every 10 s, flushed every 600 s: at the signal the messages are queued or in the open chunk
    process = _start_recorder(bag, "/rec_sig/points", flush_period_s=600.0, write_period_s=10.0, queue_depth=200)
    try:
        spinner.wait_for(lambda: publisher.get_subscription_count() > 0, 20.0, "recorder subscription")
        _publish_all(publisher, [_point(i) for i in range(200)])
        # what the recorder never took from DDS it cannot write: signal once it has all 200
        spinner.wait_for(lambda: received["count"] == 200, 60.0, "200 messages received by the recorder")
    finally:
        output = _stop(process, sig)
    assert process.returncode == 0, output
    assert "Traceback" not in output
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 200
    with Reader(bag) as reader:
        xs = [int(STORE.deserialize_cdr(d, c.msgtype).point.x) for c, _, d in reader.messages()]
    assert xs == list(range(200))


def test_sigkill_leaves_an_analysable_bag(spinner, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bag = tmp_path / "killed"
    source = spinner.add(Node("kill_source"))
    cop = source.create_publisher(PointStamped, topic_name("gt_cop"), 100)
    polygon = source.create_publisher(PolygonStamped, topic_name("gt_support_polygon"), 100)
    process = _start_recorder(bag, f"{topic_name('gt_cop')} {topic_name('gt_support_polygon')}")
    try:
        spinner.wait_for(lambda: cop.get_subscription_count() and polygon.get_subscription_count(), 20.0, "recorder")
        square = [Point32(x=x, y=y) for x, y in ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))]
        for i in range(100):
            header = _point(0, 5.0).header
            header.stamp.nanosec = 10_000_000 * i
            outside = i % 4 == 0  # the true CoP leaves the unit square in every 4th sample
            cop.publish(PointStamped(header=header, point=Point(x=0.5, y=1.1 if outside else 0.5)))
            polygon.publish(PolygonStamped(header=header, polygon=Polygon(points=square)))
            time.sleep(0.003)
        time.sleep(0.8)  # > flush_period_s: everything received is on disk
    finally:
        _stop(process, signal.SIGKILL)
    assert not (bag / "metadata.yaml").exists()
    out = tmp_path / "analysis"
    assert payload_walk(["analyze", str(bag), "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert "warning: killed: killed_0.mcap:" in capsys.readouterr().err  # not finalised, or cut inside a record
    cop = json.loads((out / "metrics.json").read_text())["runs"][0]["cop_violation"]
    assert cop["samples"] == 100 and cop["share"] == pytest.approx(0.25)


def test_record_command_stops_after_its_duration(tmp_path: Path) -> None:
    import argparse

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["/a", "/b", "-o", "x", "--exclude", "/c", "--compression", "lz4", "--duration", "2"])
    assert parameter_values(args) == {
        "use_sim_time": False, "topics": "/a /b", "exclude_topics": "/c", "bag_path": "x", "compression": "lz4",
        "max_duration_s": 2.0,
    }
    bag = tmp_path / "timed"
    started = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "centauro_payload_walk.cli.payload_walk", "record", "/rec_cli/none", "-o", str(bag),
         "--duration", "2", "--compression", "lz4"],
        cwd=REPO, env=os.environ.copy(), capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert time.monotonic() - started >= 2.0
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 0 and info["topics_with_message_count"] == []
    with Reader(bag) as reader:
        assert reader.message_count == 0
