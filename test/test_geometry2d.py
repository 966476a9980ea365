"""Planar geometry (geometry2d): hull, signed distance, yaw of an orientation, rigid registration."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.geometry2d import (
    closest_point_in_polygon,
    convex_hull_ccw,
    planar_registration,
    signed_distance_to_polygon,
    yaw_rad,
)


def test_hull_is_ccw_drops_inner_points_and_keeps_extra_columns() -> None:
    points = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0], [1.0, 1.0, 3.0], [0.0, 1.0, 4.0], [0.5, 0.5, 9.0]])
    hull = convex_hull_ccw(points)
    assert len(hull) == 4 and 9.0 not in hull[:, 2]
    x, y = hull[:, 0], hull[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(1.0)  # positive area: CCW


def test_hull_is_the_plain_monotone_chain_bit_for_bit() -> None:
    """convex_hull_ccw against the plain monotone chain on numpy rows (np.diff for duplicates, numpy scalars in
    the cross products): the same rows, bit for bit, for random sets of 1-8 points in 3 columns, with xy duplicates
    and collinear points among them (a grid)."""

    def plain(rows: np.ndarray) -> np.ndarray:
        rows = rows[np.lexsort((rows[:, 1], rows[:, 0]))]
        distinct = np.ones(len(rows), dtype=bool)
        distinct[1:] = np.any(np.diff(rows[:, :2], axis=0) != 0.0, axis=1)
        rows = rows[distinct]
        if len(rows) <= 2:
            return rows

        def chain(sequence: np.ndarray) -> list[np.ndarray]:
            hull: list[np.ndarray] = []
            for p in sequence:
                while len(hull) >= 2 and float((hull[-1][0] - hull[-2][0]) * (p[1] - hull[-2][1])
                                               - (hull[-1][1] - hull[-2][1]) * (p[0] - hull[-2][0])) <= 0.0:
                    hull.pop()
                hull.append(p)
            return hull

        return np.array(chain(rows)[:-1] + chain(rows[::-1])[:-1])

    rng = np.random.default_rng(6)
    for _ in range(300):
        n = int(rng.integers(1, 9))
        grid = np.c_[rng.integers(0, 3, (n, 2)), rng.normal(size=n)]  # duplicates and collinear points
        points = rng.normal(size=(n, 3)) if rng.random() < 0.5 else grid
        np.testing.assert_array_equal(convex_hull_ccw(points), plain(np.asarray(points, dtype=float)))


def test_signed_distance_is_negative_inside_and_euclidean_outside() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert signed_distance_to_polygon(np.array([0.5, 0.5]), square) == pytest.approx(-0.5)
    assert signed_distance_to_polygon(np.array([2.0, 2.0]), square) == pytest.approx(math.sqrt(2.0))


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, 3.1])
def test_yaw_of_a_tilted_orientation_is_its_heading(yaw: float) -> None:
    rotation = pin.rpy.rpyToMatrix(0.1, -0.2, yaw)  # roll and pitch do not change the heading (ZYX)
    q = pin.Quaternion(rotation)
    xyzw = np.array([q.x, q.y, q.z, q.w])
    assert yaw_rad(xyzw) == pytest.approx(yaw, abs=1e-9)


def test_planar_registration_recovers_a_rigid_motion() -> None:
    source = np.array([[0.47, 0.355], [0.47, -0.355], [-0.217, 0.355], [-0.217, -0.355]])
    yaw, shift = 0.07, np.array([0.3, -0.1])
    c, s = np.cos(yaw), np.sin(yaw)
    target = source @ np.array([[c, -s], [s, c]]).T + shift
    found, source_centroid, target_centroid = planar_registration(source, target)
    assert found == pytest.approx(yaw, abs=1e-12)
    np.testing.assert_allclose(target_centroid - source_centroid, target.mean(axis=0) - source.mean(axis=0))
    assert planar_registration(source[:2], source[:2])[0] == pytest.approx(0.0)
    with pytest.raises(ValueError):
        planar_registration(source[:1], target[:1])


def test_closest_point_in_polygon_is_the_point_itself_inside_and_on_the_nearest_edge_outside() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    np.testing.assert_allclose(closest_point_in_polygon(np.array([0.3, 0.6]), square), [0.3, 0.6])
    np.testing.assert_allclose(closest_point_in_polygon(np.array([1.5, 0.4]), square), [1.0, 0.4])
    np.testing.assert_allclose(closest_point_in_polygon(np.array([-1.0, 2.0]), square), [0.0, 1.0])
    triangle = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(closest_point_in_polygon(np.array([1.0, 1.0]), triangle), [0.5, 0.5])
