"""/com_planner/reference and /com_planner/contacts <-> ControllerReference (ros/from_msg.py, ros/to_msg.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from controller_scenarios import standing_reference
from std_msgs.msg import UInt8MultiArray

from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.ros import from_msg, to_msg


def swinging_reference() -> ControllerReference:
    reference = standing_reference(12.345, com_sway_m=0.02)
    rng = np.random.default_rng(3)
    quaternion = rng.normal(size=4)
    return ControllerReference(
        stamp_s=reference.stamp_s,
        com_position_m=reference.com_position_m,
        com_velocity_mps=rng.normal(size=3),
        pelvis_orientation_xyzw=quaternion / np.linalg.norm(quaternion),
        pelvis_angular_velocity_radps=rng.normal(size=3),
        foot_position_m={leg: p + rng.normal(size=3) for leg, p in reference.foot_position_m.items()},
        foot_velocity_mps={leg: rng.normal(size=3) for leg in reference.foot_velocity_mps},
        in_contact={"lf": True, "rf": False, "lh": True, "rh": True},
    )


def test_reference_round_trip() -> None:
    reference = swinging_reference()
    msg = to_msg.controller_reference(reference, np.array([0.1, 0.0, 0.79]))
    assert list(msg.joint_names) == ["com", "pelvis", "foot_lf", "foot_rf", "foot_lh", "foot_rh"]
    back = from_msg.controller_reference(msg, reference.in_contact)
    assert back.stamp_s == pytest.approx(reference.stamp_s, abs=1e-9)
    for name in ("com_position_m", "com_velocity_mps", "pelvis_orientation_xyzw", "pelvis_angular_velocity_radps"):
        np.testing.assert_allclose(getattr(back, name), getattr(reference, name), atol=1e-12)
    for leg in reference.foot_position_m:
        np.testing.assert_allclose(back.foot_position_m[leg], reference.foot_position_m[leg], atol=1e-12)
        np.testing.assert_allclose(back.foot_velocity_mps[leg], reference.foot_velocity_mps[leg], atol=1e-12)
    assert back.in_contact == reference.in_contact
    assert all(from_msg.controller_reference(msg).in_contact.values())  # no /com_planner/contacts yet: all stance


def test_reference_entries_are_found_by_name() -> None:
    reference = swinging_reference()
    msg = to_msg.controller_reference(reference, np.zeros(3))
    point = msg.points[0]
    order = [5, 2, 0, 4, 1, 3]
    msg.joint_names = [msg.joint_names[i] for i in order]
    point.transforms = [point.transforms[i] for i in order]
    point.velocities = [point.velocities[i] for i in order]
    back = from_msg.controller_reference(msg)
    np.testing.assert_allclose(back.foot_position_m["rh"], reference.foot_position_m["rh"], atol=1e-12)
    np.testing.assert_allclose(back.com_position_m, reference.com_position_m, atol=1e-12)


def test_malformed_references_are_rejected() -> None:
    def broken(edit):  # type: ignore[no-untyped-def]
        msg = to_msg.controller_reference(swinging_reference(), np.zeros(3))
        edit(msg)
        return msg

    cases = [
        broken(lambda m: setattr(m.points[0].transforms[2].translation, "y", math.nan)),
        broken(lambda m: setattr(m.points[0].velocities[0].linear, "x", math.inf)),
        broken(lambda m: setattr(m.points[0].transforms[1].rotation, "w", 5.0)),
        broken(lambda m: setattr(m, "joint_names", ["com", "pelvis", "foot_lf", "foot_rf", "foot_lh", "foot_xx"])),
        broken(lambda m: setattr(m, "points", [])),
        broken(lambda m: setattr(m.points[0], "transforms", m.points[0].transforms[:3])),
    ]
    for msg in cases:
        with pytest.raises(InputError):
            from_msg.controller_reference(msg)


def test_contact_flags() -> None:
    flags = {"lf": False, "rf": True, "lh": True, "rh": False}
    msg = to_msg.contact_flags(flags)
    assert list(msg.data) == [0, 1, 1, 0] and msg.layout.dim[0].label == "lf,rf,lh,rh"
    assert from_msg.contact_flags(msg) == flags
    for data in ([1, 1, 1], [1, 1, 1, 2]):
        with pytest.raises(InputError):
            from_msg.contact_flags(UInt8MultiArray(data=data))
