"""Link transforms for /tf and the robot description for /robot_description (ROS-free core)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.robot_transforms import FrameTransforms, RobotTransforms

ROBOT = load_robot_model()
TRANSFORMS = RobotTransforms(ROBOT)


def _se3(group: FrameTransforms, i: int) -> pin.SE3:
    return pin.XYZQUATToSE3(np.concatenate([group.translation_m[i], group.rotation_xyzw[i]]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_chained_link_transforms_equal_pinocchio_forward_kinematics(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = np.array(ROBOT.q_standing)
    q[7:] += rng.uniform(-0.6, 0.6, ROBOT.n_joints)
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(pin.exp3(rng.normal(size=3) * 0.3), rng.normal(size=3)))
    moving = TRANSFORMS.moving(q[7:])
    edges = [(g.parent_frames[i], g.child_frames[i], _se3(g, i)) for g in (moving, TRANSFORMS.static)
             for i in range(len(g))]
    world = {TRANSFORMS.base_frame: pin.XYZQUATToSE3(q[:7])}  # world -> pelvis, as /tf carries it
    while len(world) < len(edges) + 1:
        grown = {child: world[parent] * pose for parent, child, pose in edges if parent in world and child not in world}
        assert grown, f"tree not connected: reached {len(world)} of {len(edges) + 1} links"
        world.update(grown)
    data = ROBOT.model.createData()
    pin.framesForwardKinematics(ROBOT.model, data, q)
    for link, pose in world.items():
        expected = data.oMf[ROBOT.model.getFrameId(link, pin.FrameType.BODY)]
        assert np.linalg.norm(pin.log6(pose.actInv(expected)).vector) < 1e-9, link
    assert len(world) == 56 and len(moving) == 39 and len(TRANSFORMS.static) == 16
    assert np.allclose(np.linalg.norm(moving.rotation_xyzw, axis=1), 1.0)


def test_bad_joint_vectors_are_refused() -> None:
    with pytest.raises(InputError):
        TRANSFORMS.moving(np.zeros(38))
    with pytest.raises(InputError):
        TRANSFORMS.moving(np.full(39, np.nan))


def test_robot_description_is_the_simulated_urdf_with_meshes_on_this_machine() -> None:
    text = ROBOT.robot_description()
    assert "package://" not in text
    root = ET.fromstring(text)
    original = ET.parse(ROBOT.urdf_path).getroot()
    assert [link.get("name") for link in root.iter("link")] == [link.get("name") for link in original.iter("link")]
    meshes = [mesh.get("filename") for mesh in root.iter("mesh")]
    assert meshes and all(uri.startswith("file:///") for uri in meshes)
    for uri in set(meshes):
        assert Path(unquote(urlparse(uri).path)).is_file(), uri
