"""LegReach: the knee bend at which a leg of the nominal model puts its level foot on a point (tier 1)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.leg_reach import LegReach
from centauro_payload_walk.robot_model import LEG_INDEX, foot_positions, load_robot_model

ROBOT = load_robot_model()
PELVIS = pin.XYZQUATToSE3(ROBOT.q_standing[:7])
FEET = foot_positions(ROBOT, ROBOT.model.createData(), ROBOT.q_standing)


@pytest.mark.parametrize("leg", ["lf", "rf", "lh", "rh"])
def test_the_standing_foot_gives_the_standing_knee(leg: str) -> None:
    standing = abs(ROBOT.q_standing[7 + ROBOT.joint_index(f"knee_pitch_{LEG_INDEX[leg]}")])
    assert LegReach(ROBOT).knee_bend_rad(leg, PELVIS, FEET[leg]) == pytest.approx(standing, abs=1e-3)


def test_a_front_foot_straightens_the_knee_as_it_moves_ahead_until_out_of_reach() -> None:
    reach = LegReach(ROBOT)
    bends = [reach.knee_bend_rad("lf", PELVIS, FEET["lf"] + np.array([dx, 0.0, 0.0])) for dx in (0.0, 0.05, 0.1)]
    assert bends[0] > bends[1] > bends[2] > 0.3
    assert reach.knee_bend_rad("lf", PELVIS, FEET["lf"] + np.array([0.25, 0.0, 0.0])) == 0.0
    lower = pin.SE3(PELVIS.rotation, PELVIS.translation - np.array([0.0, 0.0, 0.03]))  # a lower pelvis reaches on
    assert reach.knee_bend_rad("lf", lower, FEET["lf"] + np.array([0.1, 0.0, 0.0])) > bends[2]


def test_bad_queries_raise() -> None:
    reach = LegReach(ROBOT)
    with pytest.raises(InputError):
        reach.knee_bend_rad("xx", PELVIS, FEET["lf"])
    with pytest.raises(InputError):
        reach.knee_bend_rad("lf", PELVIS, np.array([np.nan, 0.0, 0.0]))
