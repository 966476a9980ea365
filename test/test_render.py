"""`payload_walk render`: a short synthetic bag replayed offscreen (frame counts, images, overlays by pixels)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Point
from PIL import Image
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from centauro_payload_walk.contract import topic
from centauro_payload_walk.recording.bag_writer import BagWriter
from centauro_payload_walk.recording.topic_info import RecordedTopic
from centauro_payload_walk.render.replay import FOOTHOLD_MARKER, load_replay
from centauro_payload_walk.render.video import frame_times_s
from centauro_payload_walk.robot_model import STANDING_FOOT_XY_M, load_robot_model
from centauro_payload_walk.ros import to_msg
from centauro_payload_walk.sensor_samples import JointStateSample

ROBOT = load_robot_model()
BIN = Path(sys.executable).parent
RATE_HZ, DURATION_S, SPEED_MPS = 50.0, 2.0, 0.1


def _pelvis_x(t: float) -> float:
    return SPEED_MPS * t


def _overlay_points(x: float) -> dict[str, np.ndarray]:
    """Where the synthetic bag puts the overlays when the pelvis is at x (world frame, ground z = 0)."""
    feet = np.array([[x + fx, fy, 0.0] for fx, fy in STANDING_FOOT_XY_M.values()])
    return {
        "polygon": feet[[0, 2, 3, 1]],  # lf, lh, rh, rf: counter-clockwise
        "zmp": np.array([x + 0.15, 0.05, 0.0]),
        "com": np.array([x + 0.12, 0.0, 0.7]),
        "footholds": np.array([[x + 0.95, 0.355, 0.0], [x + 0.95, -0.355, 0.0]]),
    }


def write_bag(path: Path, skip: tuple[str, ...] = ()) -> None:
    keys = [k for k in ("joint_states", "gt_odom", "gt_support_polygon", "gt_zmp", "gt_com", "planner_markers")
            if k not in skip]
    with BagWriter(path) as writer:
        for key in keys:
            writer.add_topic(RecordedTopic(name=topic(key).name, type=topic(key).type, type_description_hash=""))
        for k in range(int(DURATION_S * RATE_HZ) + 1):
            t = k / RATE_HZ
            x = _pelvis_x(t)
            points = _overlay_points(x)
            joints = JointStateSample(t, ROBOT.joint_names, ROBOT.q_standing[7:], np.zeros(39), np.zeros(39))
            markers = MarkerArray(markers=[Marker(header=to_msg.header(t, "world"), ns=FOOTHOLD_MARKER[0],
                                                  id=FOOTHOLD_MARKER[1], type=Marker.SPHERE_LIST,
                                                  points=[Point(x=p[0], y=p[1], z=p[2]) for p in points["footholds"]])])
            messages = {
                "joint_states": to_msg.joint_state(joints),
                "gt_odom": to_msg.odometry(t, "world", "pelvis", np.array([x, 0.0, ROBOT.q_standing[2]]),
                                           ROBOT.q_standing[3:7], np.zeros(3), np.zeros(3)),
                "gt_support_polygon": to_msg.polygon_stamped(t, "world", list(points["polygon"])),
                "gt_zmp": to_msg.point_stamped(t, "world", points["zmp"]),
                "gt_com": to_msg.point_stamped(t, "world", points["com"]),
                "planner_markers": markers,
            }
            for key in keys:
                writer.write(topic(key).name, int(round(t * 1e9)), serialize_message(messages[key]))


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("render") / "walk"
    write_bag(path)
    return path


def _render(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN / "payload_walk"), "render", *args], capture_output=True, text=True, timeout=300)


def test_replay_holds_each_signal_and_clamps_to_the_run(bag: Path) -> None:
    replay = load_replay(bag, "walk", ROBOT.joint_names)
    assert replay.duration_s == pytest.approx(DURATION_S) and not replay.warnings
    frame = replay.frame(1.01)  # between samples: the one at 1.0 s holds
    assert frame.pelvis_position_m[0] == pytest.approx(_pelvis_x(1.0))
    assert frame.zmp_m == pytest.approx(_overlay_points(_pelvis_x(1.0))["zmp"])
    assert frame.footholds_m is not None and frame.footholds_m.shape == (2, 3)
    assert replay.frame(99.0).time_s == pytest.approx(DURATION_S)


def test_overlays_are_drawn_where_they_belong(bag: Path) -> None:
    """Each overlay alone changes pixels where its world points project, in its own colour."""
    from centauro_payload_walk.render.scene import OVERLAY_RGBA, SceneRenderer

    renderer = SceneRenderer(320, 240)
    frame = load_replay(bag, "walk", ROBOT.joint_names).frame(1.0)
    points = _overlay_points(_pelvis_x(1.0))
    bare = renderer.render(frame, overlays=()).astype(int)
    assert bare.std() > 10.0 and len(np.unique(bare.reshape(-1, 3), axis=0)) > 50  # not blank
    checks = {
        "zmp": [points["zmp"] + [0.0, 0.0, 0.04]],
        "footholds": list(points["footholds"]),
        "com_projection": [points["com"] * [1.0, 1.0, 0.0]],
        # the middle of the edges that face the camera (front left): the right and hind ones are behind the robot
        "support_polygon": [0.5 * (points["polygon"][0] + points["polygon"][1]),
                            0.5 * (points["polygon"][3] + points["polygon"][0])],
    }
    for overlay, expected in checks.items():
        image = renderer.render(frame, overlays=(overlay,)).astype(int)
        changed = np.argwhere(np.abs(image - bare).max(axis=2) > 40)  # (row, column) pairs
        assert len(changed) > 20, f"{overlay}: nothing drawn"
        pixels = image[changed[:, 0], changed[:, 1]].astype(float)  # lit: darker, same hue
        chroma = pixels / np.maximum(pixels.max(axis=1, keepdims=True), 1.0)
        hue = np.array(OVERLAY_RGBA[overlay][:3]) / max(OVERLAY_RGBA[overlay][:3])
        in_colour = (np.abs(chroma - hue).max(axis=1) < 0.25) & (pixels.max(axis=1) > 60)
        assert in_colour.mean() > 0.5, f"{overlay}: mostly not its colour"
        for point in expected:
            pixel = renderer.project(point)
            assert pixel is not None
            distance = np.hypot(changed[:, 1] - pixel[0], changed[:, 0] - pixel[1]).min()
            assert distance < 6.0, f"{overlay}: nothing drawn within 6 px of {point} (nearest {distance:.1f} px)"
    renderer.close()


def test_mp4_of_two_bags_side_by_side(bag: Path, tmp_path: Path) -> None:
    import imageio_ffmpeg

    mp4 = tmp_path / "run.mp4"
    done = _render(str(bag), str(bag), "--label", "reactive", "--label", "nominal", "--out", str(mp4),
                   "--fps", "10", "--width", "160", "--height", "112")
    assert done.returncode == 0, done.stderr
    expected = len(frame_times_s(DURATION_S, 10.0, 1.0))
    assert expected == 21 and f"{expected} frames of 2 run(s)" in done.stdout
    assert imageio_ffmpeg.count_frames_and_secs(str(mp4))[0] == expected
    reader = imageio_ffmpeg.read_frames(str(mp4))
    assert next(reader)["size"] == (320, 144)  # two 160 px panels side by side; 112 + 24 px caption, padded to 16
    first = np.frombuffer(next(reader), dtype=np.uint8).reshape(144, 320, 3)
    assert first[:112, :160].std() > 10 and first[:112, 160:].std() > 10  # both panels show something
    assert done.stderr == ""  # not a terminal: no progress line


def test_gif_and_snapshot_strip(bag: Path, tmp_path: Path) -> None:
    from centauro_payload_walk.render.scene import SceneRenderer
    from centauro_payload_walk.render.video import VideoWriter, compose, write_snapshot_strip

    renderer = SceneRenderer(96, 64)
    replay = load_replay(bag, "walk", ROBOT.joint_names)
    times = frame_times_s(replay.duration_s, 5.0, 2.0)
    with VideoWriter(tmp_path / "run.gif", 5.0) as video:
        for t in times:
            video.write(compose([renderer.render(replay.frame(t))], ["walk"], t, "caption"))
    with Image.open(tmp_path / "run.gif") as image:
        assert image.n_frames == len(times) == 6 and image.size == (96, 96)  # 64 + 24 caption, padded to 16 px
    rows = [[renderer.render(replay.frame(t)) for t in (0.0, 1.0, 2.0)] for _ in range(2)]
    write_snapshot_strip(rows, ["a", "b"], [0.0, 1.0, 2.0], tmp_path / "strip.png")
    with Image.open(tmp_path / "strip.png") as image:
        assert image.size == (110 + 3 * 96, 2 * 64)
    renderer.close()


def test_bad_input_gives_one_error_line(bag: Path, tmp_path: Path) -> None:
    no_joints = tmp_path / "no_joints"
    write_bag(no_joints, skip=("joint_states",))
    done = _render(str(no_joints), "--out", str(tmp_path / "x.mp4"))
    assert done.returncode == 2 and not (tmp_path / "x.mp4").exists()
    assert done.stderr.strip().splitlines() == [
        f"payload_walk render: error: {no_joints}: cannot replay: topic /joint_states is not in the bag"]
    done = _render(str(bag), "--out", str(tmp_path / "x.avi"))
    assert done.returncode == 2 and "must end in .mp4 or .gif" in done.stderr and not (tmp_path / "x.avi").exists()


def test_no_working_gl_gives_a_clear_error() -> None:
    code = ("from centauro_payload_walk.render.gl_backend import select_gl_backend\n"
            "select_gl_backend(('no-such-gl',))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    assert "no offscreen OpenGL for MuJoCo (no-such-gl:" in done.stderr and "libosmesa6" in done.stderr


def test_frame_times_follow_speed_and_fps() -> None:
    assert frame_times_s(2.0, 10.0, 1.0) == pytest.approx(np.arange(21) * 0.1)
    assert frame_times_s(2.0, 10.0, 4.0) == pytest.approx([0.0, 0.4, 0.8, 1.2, 1.6, 2.0])
