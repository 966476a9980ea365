"""The judging functions of analysis/metrics.py on hand-made arrays."""

from __future__ import annotations

import numpy as np
import pytest

from centauro_payload_walk.analysis import metrics as m
from centauro_payload_walk.errors import ConfigError

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # CCW unit square


def test_distance_outside_a_convex_polygon() -> None:
    assert m.distance_outside_polygon(np.array([0.5, 0.5]), SQUARE) == 0.0
    assert m.distance_outside_polygon(np.array([1.0, 0.5]), SQUARE) == 0.0  # on the edge = inside
    assert m.distance_outside_polygon(np.array([1.3, 0.5]), SQUARE) == pytest.approx(0.3)
    assert m.distance_outside_polygon(np.array([1.3, 1.4]), SQUARE) == pytest.approx(0.5)  # nearest is a corner
    assert m.distance_outside_polygon(np.array([0.5, -0.2]), SQUARE) == pytest.approx(0.2)
    segment = np.array([[0.0, 0.0], [1.0, 0.0]])  # two feet in contact: no inside
    assert m.distance_outside_polygon(np.array([0.5, 0.1]), segment) == pytest.approx(0.1)
    assert m.distance_outside_polygon(np.array([0.5, 0.1]), np.zeros((0, 2))) == np.inf


def test_violation_share_and_distances() -> None:
    points = np.array([[0.5, 0.5], [1.1, 0.5], [0.2, 0.8], [0.5, 1.3], [np.nan, 0.0]])
    distances = m.distances_outside_polygons(points[:4], [SQUARE] * 4)
    stats = m.violation_stats(np.append(distances, np.inf), tolerance_m=1e-6)  # inf (no polygon) is left out
    assert (stats.samples, stats.violations) == (4, 2)
    assert stats.share == 0.5
    assert stats.mean_distance_m == pytest.approx(0.2)
    assert stats.max_distance_m == pytest.approx(0.3)
    inside = m.violation_stats(np.array([0.0, 5e-7]), tolerance_m=1e-6)
    assert inside.violations == 0 and inside.mean_distance_m is None and inside.max_distance_m is None
    with pytest.raises(ValueError):
        m.distances_outside_polygons(points[:2], [SQUARE])


def test_tilt_of_quaternions() -> None:
    angle = np.deg2rad(40.0)
    quats = np.array([[0, 0, 0, 1.0], [np.sin(angle / 2), 0, 0, np.cos(angle / 2)], [0, 0, np.sin(1.0), np.cos(1.0)]])
    np.testing.assert_allclose(m.tilt_rad(quats), [0.0, angle, 0.0], atol=1e-12)  # yaw is no tilt


def test_fall_by_height_tilt_or_contacts() -> None:
    criteria = m.JudgingCriteria()
    t = np.arange(10) * 0.1
    pose = np.tile([0.0, 0.0, 0.8, 0.0, 0.0, 0.0, 1.0], (10, 1))
    assert not m.detect_fall(t, pose, 0.0, t, np.zeros(10), criteria).fell

    low = pose.copy()
    low[6:, 2] = 0.15 + 0.2  # 0.2 m above a start ground at 0.15 m: fallen
    result = m.detect_fall(t, low, 0.15, None, None, criteria)
    assert result.fell and result.time_s == pytest.approx(0.6) and "above the start ground" in result.reason
    assert not m.detect_fall(t, low, -0.2, None, None, criteria).fell  # same pelvis, lower start ground

    tilted = pose.copy()
    tilted[4:, 3:7] = [np.sin(np.deg2rad(20)), 0.0, 0.0, np.cos(np.deg2rad(20))]  # 40 deg roll
    result = m.detect_fall(t, tilted, 0.0, t, np.where(t > 0.75, 1, 0), criteria)
    assert result.time_s == pytest.approx(0.4) and "tilted" in result.reason

    result = m.detect_fall(None, None, 0.0, t, np.where(t > 0.25, 3, 0), criteria)
    assert result.fell and result.time_s == pytest.approx(0.3) and result.reason.startswith("3 non-foot")


def test_path_length_ignores_sway_between_samples() -> None:
    t = np.arange(0, 10.0, 0.005)
    x = 0.1 * t
    y = 0.02 * np.sin(2 * np.pi * t / 0.5)  # sway with a period of the sample spacing: invisible at 0.5 s
    xy = np.column_stack([x, y])
    assert m.path_length_m(t, xy, 0.5) == pytest.approx(x[-1], abs=1e-3)
    assert m.path_length_m(t, xy, 0.005) > 1.5 * x[-1]  # every sample: the sway dominates
    assert m.net_displacement_m(xy) == pytest.approx(np.hypot(x[-1], y[-1]))
    assert m.path_length_m(t[:1], xy[:1], 0.5) == 0.0


def test_match_nearest_and_sample_and_hold() -> None:
    reference = np.array([0.0, 0.01, 0.02, 0.05])
    other = np.array([0.001, 0.0115, 0.03])
    i, j = m.match_nearest(reference, other, max_gap_s=0.002)
    assert i.tolist() == [0, 1] and j.tolist() == [0, 1]
    i, j = m.match_nearest(reference, other, max_gap_s=0.011)
    assert i.tolist() == [0, 1, 2] and j.tolist() == [0, 1, 1]
    assert m.match_nearest(reference, np.zeros(0), 1.0)[0].size == 0
    held = m.sample_and_hold(np.array([1.0, 2.0]), np.array([10.0, 20.0]), np.array([0.5, 1.0, 1.5, 2.5]))
    assert held.tolist() == [10.0, 10.0, 10.0, 20.0]


def test_error_stats_and_weight() -> None:
    stats = m.error_stats(np.array([0.01, 0.02, 0.05, 0.04]), small_error_m=0.03)
    assert stats.mean_m == pytest.approx(0.03) and stats.max_m == 0.05 and stats.share_below_small == 0.5
    with pytest.raises(ValueError):
        m.error_stats(np.zeros(0), 0.03)
    assert m.robot_weight_n(np.array([0.0, 20.0]), 100.0).tolist() == pytest.approx([981.0, 1177.2])


def test_raised_vertices_are_counted_against_the_start_ground() -> None:
    flat = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    half_up = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.15], [1.0, 1.0, 0.15], [0.0, 1.0, 0.049]])
    counts = m.raised_vertex_counts([flat, half_up, np.zeros((0, 3))], ground_z_m=0.0, raised_m=0.05)
    assert counts.tolist() == [0, 2, 0]
    assert m.raised_vertex_counts([half_up], ground_z_m=0.1, raised_m=0.05).tolist() == [0]  # started up there


def test_criteria_are_validated() -> None:
    with pytest.raises(ConfigError, match="max_tilt_deg"):
        m.JudgingCriteria(max_tilt_deg=0.0)
    with pytest.raises(ConfigError, match="max_match_gap_s"):
        m.JudgingCriteria(max_match_gap_s=-1.0)
    with pytest.raises(ConfigError, match="raised_foot_m"):
        m.JudgingCriteria(raised_foot_m=0.0)


def test_degraded_time_adds_up_over_restarts_of_a_node() -> None:
    import numpy as np

    from centauro_payload_walk.analysis.run_analysis import _restarted_total

    # 2.0 s, then the node restarted (counter from 0 again) and 0.5 s more; NaN where a status lacked the key
    assert _restarted_total(np.array([0.0, 1.0, 2.0, np.nan, 0.0, 0.2, 0.5])) == 2.5
    assert _restarted_total(np.array([np.nan])) == 0.0


def test_commanded_twist_is_integrated_in_the_body_frame() -> None:
    stamps = np.array([1.0, 2.0, 3.0])
    twist = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, np.pi / 2], [0.1, 0.0, 0.0]])  # forward, quarter turn, forward
    xy, yaw = m.integrate_body_twist(stamps, twist, np.array([0.5, 2.0, 3.0, 4.0]), start_yaw_rad=0.0)
    np.testing.assert_allclose(xy, [[0.0, 0.0], [0.1, 0.0], [0.1, 0.0], [0.1, 0.1]], atol=1e-12)
    np.testing.assert_allclose(yaw, [0.0, 0.0, np.pi / 2, np.pi / 2], atol=1e-12)
    circle_xy, _ = m.integrate_body_twist(np.array([0.0]), np.array([[0.1, 0.0, 0.1]]), np.array([np.pi / 0.1]), 0.0)
    np.testing.assert_allclose(circle_xy, [[0.0, 2.0]], atol=1e-9)  # half a circle of radius 1 m to the left


def test_samples_near_planned_contact_changes() -> None:
    stamps = np.arange(10) * 0.01
    flags = np.ones((10, 4))
    flags[4:7, 0] = 0.0  # lf lifts at 0.04 s, lands at 0.07 s
    changes = m.contact_changes(stamps, flags)
    np.testing.assert_allclose(changes, [0.04, 0.07])
    near = m.near_changes(changes, stamps, window_s=0.02)
    np.testing.assert_array_equal(np.flatnonzero(near), [3, 4, 5, 6, 7, 8])
    assert not m.near_changes(np.zeros(0), stamps, 0.02).any()


def test_violation_episodes_and_the_distance_kept_for_a_span() -> None:
    stamps = np.arange(12) * 0.005  # 200 Hz
    # a one-sample spike of 0.30 m (a foot unloaded for one tick), then 5 samples 0.02-0.05 m outside
    distances = np.array([0.0, 0.30, 0.0, 0.0, 0.02, 0.05, 0.04, 0.03, 0.02, 0.0, 0.0, 0.01])
    outside = distances > 1e-6
    assert m.violation_episodes(stamps, outside, 0.006) == [(1, 1), (4, 8), (11, 11)]
    gapped = stamps.copy()
    gapped[6:] += 0.1  # a gap in the samples ends a violation
    assert m.violation_episodes(gapped, outside, 0.006) == [(1, 1), (4, 5), (6, 8), (11, 11)]
    assert m.samples_per_span(stamps, 0.02) == 4 and m.samples_per_span(stamps, 0.0) == 1
    assert m.samples_per_span(stamps[::2], 0.02) == 2  # 100 Hz
    # kept for 15 ms (3 samples): the best 3 in a row of 0.02 0.05 0.04 0.03 0.02 is 0.05 0.04 0.03; not the spike
    assert m.sustained_distance_max_m(stamps, distances, 0.015, 0.006, 1e-6) == pytest.approx(0.03)
    assert m.sustained_distance_max_m(stamps, distances, 0.02, 0.006, 1e-6) == pytest.approx(0.02)
    assert m.sustained_distance_max_m(stamps, distances, 0.0, 0.006, 1e-6) == pytest.approx(0.30)  # the raw max
    assert m.sustained_distance_max_m(stamps, distances, 0.03, 0.006, 1e-6) == 0.0  # 6 samples: none that long
    assert m.sustained_distance_max_m(gapped, distances, 0.02, 0.006, 1e-6) == 0.0  # no 4 in a row any more
    with_inf = distances.copy()
    with_inf[6] = np.inf  # no polygon: not outside, ends the violation
    assert m.sustained_distance_max_m(stamps, with_inf, 0.01, 0.006, 1e-6) == pytest.approx(0.02)
