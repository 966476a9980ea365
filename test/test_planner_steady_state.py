"""Where eq. (4) settles the pelvis over a support (planner.steady_state, tier 1)."""

from __future__ import annotations

import numpy as np
import pytest

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.steady_state import settled_pelvis_point_xy

FEET = np.array([[0.47, 0.355], [0.47, -0.355], [-0.217, 0.355], [-0.217, -0.355]])  # lf, rf, lh, rh
CENTRE = FEET.mean(axis=0)


def test_without_offset_the_pelvis_point_settles_over_the_feet_centre() -> None:
    point = settled_pelvis_point_xy(FEET, FEET, np.zeros(2), np.zeros(2), 1.0, 1.0)
    np.testing.assert_allclose(point, CENTRE, atol=1e-12)


@pytest.mark.parametrize(("beta", "gamma"), [(1.0, 1.0), (1.0, 0.0), (1.0, 3.0), (0.0, 1.0)])
def test_a_payload_ahead_moves_it_back_by_the_beta_share_of_the_offset(beta: float, gamma: float) -> None:
    offset = np.array([0.08, -0.01])
    point = settled_pelvis_point_xy(FEET, FEET, offset, np.zeros(2), beta, gamma)
    np.testing.assert_allclose(point, CENTRE - beta / (beta + gamma) * offset, atol=1e-12)


def test_on_three_feet_it_moves_the_beta_share_towards_their_centre() -> None:
    hind_triangle = FEET[1:]  # lf swinging
    d = np.array([-0.03, 0.0])  # the nominal CoM 3 cm ahead of the pelvis point (arms forward)
    point = settled_pelvis_point_xy(hind_triangle, FEET, np.zeros(2), d, 1.0, 1.0)
    np.testing.assert_allclose(point, CENTRE + 0.5 * (hind_triangle.mean(axis=0) - CENTRE + d), atol=1e-12)
    assert point[0] < CENTRE[0] - 0.05  # behind: the front foot then has to reach further


def test_bad_input_raises() -> None:
    with pytest.raises(InputError):
        settled_pelvis_point_xy(np.zeros((0, 2)), FEET, np.zeros(2), np.zeros(2), 1.0, 1.0)
    with pytest.raises(InputError):
        settled_pelvis_point_xy(FEET, FEET[:3], np.zeros(2), np.zeros(2), 1.0, 1.0)
    with pytest.raises(InputError):
        settled_pelvis_point_xy(FEET, FEET, np.zeros(2), np.zeros(2), 0.0, 0.0)
