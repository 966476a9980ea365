"""What RViz and Foxglove read: /tf as CDR, tf2_msgs' type hash, the markers, and the bridge publishing them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from centauro_payload_walk.contract import FOOT_KEYS
from centauro_payload_walk.planner.com_planner import ComPlanner
from centauro_payload_walk.planner.config import default_config
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.recording.message_definitions import MessageDefinitions
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.robot_transforms import FrameTransforms, RobotTransforms
from centauro_payload_walk.ros import to_msg
from centauro_payload_walk.terrain import Terrain

ROBOT = load_robot_model()
# RIHS01 of tf2_msgs/msg/TFMessage in ROS 2 Jazzy: from upstream geometry2 (jazzy) tf2_msgs built with the same
# rosidl generator wheels (share/tf2_msgs/msg/TFMessage.json), 2026-12-16.
UPSTREAM_JAZZY_TF_MESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


def test_tf_message_type_hash_is_upstream_jazzys() -> None:
    """The hash the setup-built type support declares, rosbags' Jazzy typestore and the recorder's all agree."""
    built = Path(sys.prefix) / "share" / "tf2_msgs" / "msg" / "TFMessage.json"
    hashes = {h["type_name"]: h["hash_string"] for h in json.loads(built.read_text())["type_hashes"]}
    assert hashes["tf2_msgs/msg/TFMessage"] == UPSTREAM_JAZZY_TF_MESSAGE_HASH
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage") == UPSTREAM_JAZZY_TF_MESSAGE_HASH
    assert MessageDefinitions().lookup("tf2_msgs/msg/TFMessage").rihs01 == UPSTREAM_JAZZY_TF_MESSAGE_HASH


@pytest.mark.parametrize("stamp_s", [0.0, 12.345678901, 2.0**31 - 1.5])
def test_precomputed_tf_cdr_decodes_to_the_same_message(stamp_s: float) -> None:
    rng = np.random.default_rng(int(stamp_s))
    moving = RobotTransforms(ROBOT).moving(ROBOT.q_standing[7:] + rng.uniform(-0.5, 0.5, 39))
    base = FrameTransforms(("world",), ("pelvis",), rng.normal(size=(1, 3)), np.array([[0.0, 0.0, 0.6, 0.8]]))
    encoder = to_msg.TfMessageEncoder(base.parent_frames + moving.parent_frames,
                                      base.child_frames + moving.child_frames)
    data = encoder.encode(stamp_s, np.vstack([base.translation_m, moving.translation_m]),
                          np.vstack([base.rotation_xyzw, moving.rotation_xyzw]))
    assert deserialize_message(data, TFMessage) == to_msg.tf_message(stamp_s, [base, moving])


def test_planner_markers_draw_the_vertex_weights_on_the_feet() -> None:
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    reference = None
    for i in range(160):  # 1.6 s: walking from 0.5 s, the first swing (lf) under way
        t = 0.01 * i
        reference = planner.step(t, VelocityCommand(t, 0.05, 0.0, 0.0) if t >= 0.5 else None, None, None)
    assert reference is not None and reference.plan is not None and not reference.in_contact["lf"]
    markers = to_msg.planner_markers(reference, "world").markers
    bars = {m.id: m for m in markers if m.ns == "vertex_weights"}
    labels = {m.id: m for m in markers if m.ns == "vertex_weight_labels"}
    weights = reference.plan.vertex_weights[0]
    assert sorted(bars) == sorted(labels) == [0, 1, 2, 3]
    assert weights.sum() == pytest.approx(1.0, abs=1e-6) and weights[0] == pytest.approx(0.0, abs=1e-6)
    for index, leg in enumerate(FOOT_KEYS):
        bar = bars[index]
        assert bar.scale.z == pytest.approx(max(weights[index] * to_msg.VERTEX_WEIGHT_BAR_M, 1e-3), abs=1e-6)
        assert [bar.pose.position.x, bar.pose.position.y] == pytest.approx(reference.foot_position_m[leg][:2])
        assert labels[index].text == f"{leg} {weights[index]:.2f}"
    assert all(m.header.frame_id == "world" for m in markers)


def test_bridge_publishes_the_robot_for_rviz_and_foxglove(spinner) -> None:  # type: ignore[no-untyped-def]
    import rclpy

    from sim_bridge.bridge_node import SimBridgeNode

    bridge = spinner.add(SimBridgeNode(parameter_overrides=[Parameter("lockstep", value=False)]))
    spinner.wait_for(lambda: bridge.sim.time_s > 0.5, 30.0, "the bridge stepping")
    probe = rclpy.create_node("visuals_probe")  # joins late: latched topics must still arrive
    got: dict[str, list] = {"description": [], "static": [], "tf": [], "markers": []}
    probe.create_subscription(String, "/robot_description", got["description"].append, LATCHED)
    probe.create_subscription(TFMessage, "/tf_static", got["static"].append, LATCHED)
    probe.create_subscription(TFMessage, "/tf", got["tf"].append, 100)
    probe.create_subscription(MarkerArray, "/sim/ground_truth/markers", got["markers"].append, 10)
    spinner.add(probe)
    spinner.wait_for(lambda: got["description"] and got["static"] and len(got["tf"]) > 20 and got["markers"],
                     30.0, "robot description, static and moving transforms, ground-truth markers")
    assert got["description"][0].data == ROBOT.robot_description()
    assert {t.child_frame_id for t in got["static"][0].transforms} >= {"imu_link", "contact_1", "ball1"}
    latest = got["tf"][-1].transforms
    assert latest[0].header.frame_id == "world" and latest[0].child_frame_id == "pelvis" and len(latest) == 40
    stamps = np.array([m.transforms[0].header.stamp.sec + 1e-9 * m.transforms[0].header.stamp.nanosec
                       for m in got["tf"]])
    # tf_rate_hz 50 in sim time (4 ticks of 5 ms); unique: other tests' bridges in this domain stamp the same grid
    assert np.diff(np.unique(stamps)) == pytest.approx(0.02, abs=1e-6)
    for name in ("/tf", "/tf_static"):  # every publisher seen (earlier tests' bridges may still be discovered)
        publishers = probe.get_publishers_info_by_topic(name)
        assert publishers and {str(p.topic_type_hash) for p in publishers} == {UPSTREAM_JAZZY_TF_MESSAGE_HASH}
    static = probe.get_publishers_info_by_topic("/tf_static")
    assert all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in static)
    markers = got["markers"][-1].markers
    assert {(m.ns, m.id) for m in markers} == {("ground_truth", i) for i in range(5)}
    zmp = markers[4]  # standing on four feet: the true ZMP is drawn, inside the support polygon
    assert zmp.action == 0 and len(markers[0].points) == 5
    xs, ys = [p.x for p in markers[0].points], [p.y for p in markers[0].points]
    assert min(xs) < zmp.pose.position.x < max(xs) and min(ys) < zmp.pose.position.y < max(ys)


def test_a_recorder_joining_later_still_records_the_latched_robot(spinner, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from rosbags.rosbag2 import Reader

    from centauro_payload_walk.ros.recorder_node import BagRecorder
    from sim_bridge.bridge_node import SimBridgeNode

    bridge = spinner.add(SimBridgeNode(parameter_overrides=[Parameter("lockstep", value=False)]))
    spinner.wait_for(lambda: bridge.sim.time_s > 0.3, 30.0, "the bridge stepping")
    bag = tmp_path / "visuals"
    recorder = spinner.add(BagRecorder(parameter_overrides=[
        Parameter("bag_path", value=str(bag)),
        Parameter("topics", value="/tf /tf_static /robot_description"),
        Parameter("discovery_period_s", value=0.1),
    ]))
    spinner.wait_for(lambda: recorder._writer.summary().message_count > 30, 30.0, "transforms recorded")
    recorder.finish()
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert connections["/tf"].digest == connections["/tf_static"].digest == UPSTREAM_JAZZY_TF_MESSAGE_HASH
        assert connections["/tf_static"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        latched = {c.topic: [store.deserialize_cdr(d, c.msgtype) for c, _, d in reader.messages([c])]
                   for c in (connections["/tf_static"], connections["/robot_description"])}
    # at least once (an earlier test's bridge, just destroyed, may still be discovered and deliver its copy)
    assert latched["/robot_description"] and {m.data for m in latched["/robot_description"]} == {
        ROBOT.robot_description()}
    assert latched["/tf_static"] and all(len(m.transforms) == 16 for m in latched["/tf_static"])
