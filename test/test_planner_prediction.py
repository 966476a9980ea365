"""The planner's jerk model, its condensed prediction and the quintic swing/blend polynomials (core, no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from centauro_payload_walk.planner.com_trajectory import ComTrajectory
from centauro_payload_walk.planner.prediction import jerk_prediction
from centauro_payload_walk.planner.quintic import ScalarTransition
from centauro_payload_walk.planner.swing import SwingTrajectory, plan_swing, wheel_floor_height
from centauro_payload_walk.robot_model import GRAVITY_MPS2, WHEEL_RADIUS_M
from centauro_payload_walk.terrain import Terrain

OMEGA = math.sqrt(GRAVITY_MPS2 / 0.735)


def _simulate(state: np.ndarray, jerks: np.ndarray, dt: float) -> np.ndarray:
    """Step-by-step closed-form integration of c''' = j (Taylor series, exact for constant jerk): (N, 3)."""
    c, v, a = state
    rows = []
    for j in jerks:
        c, v, a = c + v * dt + a * dt**2 / 2 + j * dt**3 / 6, v + a * dt + j * dt**2 / 2, a + j * dt
        rows.append((c, v, a))
    return np.array(rows)


@pytest.mark.parametrize(("n", "dt"), [(1, 0.1), (20, 0.1), (37, 0.05), (80, 0.1)])
def test_prediction_matrices_equal_step_by_step_simulation(n: int, dt: float) -> None:
    rng = np.random.default_rng(n)
    pred = jerk_prediction(n, dt, OMEGA)
    for _ in range(5):
        state = rng.normal(size=3)
        jerks = rng.normal(scale=5.0, size=n)
        simulated = _simulate(state, jerks, dt)
        np.testing.assert_allclose(pred.state_to_position @ state + pred.jerk_to_position @ jerks, simulated[:, 0],
                                   atol=1e-9, rtol=1e-9)
        np.testing.assert_allclose(pred.state_to_velocity @ state + pred.jerk_to_velocity @ jerks, simulated[:, 1],
                                   atol=1e-9, rtol=1e-9)
        np.testing.assert_allclose(pred.state_to_acceleration @ state + pred.jerk_to_acceleration @ jerks,
                                   simulated[:, 2], atol=1e-9, rtol=1e-9)
        zmp = simulated[:, 0] - simulated[:, 2] / OMEGA**2
        np.testing.assert_allclose(pred.state_to_zmp @ state + pred.jerk_to_zmp @ jerks, zmp, atol=1e-9, rtol=1e-9)
    np.testing.assert_allclose(pred.times_s, dt * np.arange(1, n + 1))


def test_prediction_is_built_once_per_key_and_read_only() -> None:
    assert jerk_prediction(20, 0.1, OMEGA) is jerk_prediction(20, 0.1, OMEGA)
    assert jerk_prediction(20, 0.1, OMEGA) is not jerk_prediction(20, 0.1, OMEGA * 1.01)
    with pytest.raises(ValueError):
        jerk_prediction(20, 0.1, OMEGA).jerk_to_zmp[0, 0] = 1.0


def test_com_trajectory_integrates_the_jerk_exactly_between_samples() -> None:
    rng = np.random.default_rng(3)
    dt, n = 0.1, 12
    initial = rng.normal(size=(3, 2))
    jerks = rng.normal(scale=3.0, size=(n, 2))
    trajectory = ComTrajectory(start_s=5.0, sample_time_s=dt, initial_state=initial, jerk_mps3=jerks)
    for axis in range(2):
        knots = _simulate(initial[:, axis], jerks[:, axis], dt)
        for k in range(n):
            np.testing.assert_allclose(trajectory.state(5.0 + (k + 1) * dt)[:, axis], knots[k], atol=1e-10)
        # mid-interval: integrate one knot by a third of a step with the closed form
        fine = _simulate(knots[3], [jerks[4, axis]], dt / 3)[0]
        np.testing.assert_allclose(trajectory.state(5.0 + 4 * dt + dt / 3)[:, axis], fine, atol=1e-10)
    np.testing.assert_allclose(trajectory.state(4.0), initial)
    held = trajectory.state(100.0)
    np.testing.assert_allclose(held[0], trajectory.state(trajectory.end_s)[0], atol=1e-10)
    np.testing.assert_allclose(held[1:], 0.0)


def _numeric_derivative(f, t: float, h: float = 1e-5) -> np.ndarray:  # type: ignore[no-untyped-def]
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2 * h)


def test_swing_quintic_boundary_conditions_and_apex() -> None:
    start, end = np.array([0.2, 0.3, 0.0]), np.array([0.55, 0.33, 0.15])
    swing = SwingTrajectory("lf", liftoff_s=2.0, touchdown_s=3.0, start_m=start, end_m=end, apex_z_m=0.25)
    for time_s, point in ((2.0, start), (3.0, end)):
        position, velocity, acceleration = swing.state(time_s)
        np.testing.assert_allclose(position, point, atol=1e-12)
        np.testing.assert_allclose(velocity, 0.0, atol=1e-12)
        np.testing.assert_allclose(acceleration, 0.0, atol=1e-12)
    position, velocity, _ = swing.state(2.5)
    assert position[2] == pytest.approx(0.25)
    assert velocity[2] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(position[:2], 0.5 * (start[:2] + end[:2]), atol=1e-12)
    # velocity and acceleration are the derivatives of position (z across the apex too)
    for time_s in (2.1, 2.37, 2.5, 2.81, 2.99):
        _, velocity, acceleration = swing.state(time_s)
        np.testing.assert_allclose(velocity, _numeric_derivative(lambda t: swing.state(t)[0], time_s), atol=1e-6)
        if time_s != 2.5:  # the jerk of z jumps at the apex, a central difference of velocity is off by ~jerk h
            np.testing.assert_allclose(acceleration, _numeric_derivative(lambda t: swing.state(t)[1], time_s),
                                       atol=1e-4)
    heights = [swing.position(t)[2] for t in np.linspace(2.0, 3.0, 101)]
    assert max(heights) == pytest.approx(0.25)
    assert np.all(np.diff(heights[:51]) >= -1e-12) and np.all(np.diff(heights[50:]) <= 1e-12)


def test_plan_swing_clears_the_step_edge_with_the_wheel() -> None:
    terrain = Terrain(step_enabled=True, step_x_m=1.2, step_height_m=0.15)
    r = WHEEL_RADIUS_M
    for start_x in (0.85, 0.95, 1.036):  # edge late, mid and early in the stride (lift-off 4 cm + r before it)
        start, end = np.array([start_x, 0.3, 0.0]), np.array([start_x + 0.45, 0.3, 0.15])
        swing = plan_swing("lf", 0.0, 1.0, start, end, 0.08, terrain, r)
        assert swing.apex_z_m >= 0.15 + 0.08
        for t in np.linspace(0.0, 1.0, 401):
            x, _, z = swing.position(t)
            # distance from the wheel centre to the step block [edge, inf) x [0, H] must be >= r
            dx, dz = max(1.2 - x, 0.0), max(z + r - 0.15, 0.0)
            assert math.hypot(dx, dz) >= r - 1e-9, (start_x, t, x, z)
            assert z >= terrain.height_at(x) - 1e-12
    flat = plan_swing("rf", 0.0, 1.0, np.zeros(3), np.array([0.4, 0.0, 0.0]), 0.08, Terrain(), r)
    assert flat.apex_z_m == pytest.approx(0.08)


def test_a_foothold_under_the_ground_is_no_obstacle_to_its_own_swing() -> None:
    """Footholds from an estimated pelvis a few mm to 2 cm low: the swing's apex is the clearance above the higher
    end, not raised by the whole 0.3 m limit (0.39 m swings after a planner restart); the step is still cleared
    by as much above the ground the foot stands on."""
    r = WHEEL_RADIUS_M
    for sunk_m in (1e-4, 0.005, 0.02):
        start, end = np.array([0.0, 0.3, -sunk_m]), np.array([0.4, 0.3, 0.0])
        assert plan_swing("lf", 0.0, 1.0, start, end, 0.08, Terrain(), r).apex_z_m == pytest.approx(0.08)
        assert plan_swing("lf", 0.0, 1.0, end, start, 0.08, Terrain(), r).apex_z_m == pytest.approx(0.08)
    terrain = Terrain(step_enabled=True, step_x_m=1.2, step_height_m=0.15)
    on_ground = plan_swing("lf", 0.0, 1.0, np.array([0.95, 0.3, 0.0]), np.array([1.4, 0.3, 0.15]), 0.08, terrain, r)
    sunk = plan_swing("lf", 0.0, 1.0, np.array([0.95, 0.3, -0.02]), np.array([1.4, 0.3, 0.13]), 0.08, terrain, r)
    assert sunk.apex_z_m == pytest.approx(on_ground.apex_z_m - 0.02, abs=1e-9)


def test_wheel_floor_height_rises_towards_the_riser() -> None:
    terrain = Terrain(step_enabled=True, step_x_m=1.2, step_height_m=0.15)
    r = WHEEL_RADIUS_M
    assert wheel_floor_height(terrain, 1.2 - r - 0.01, 0.0, r) == pytest.approx(0.0)
    assert wheel_floor_height(terrain, 1.2 + 0.001, 0.0, r) == pytest.approx(0.15)
    near = wheel_floor_height(terrain, 1.2 - 0.02, 0.0, r)
    assert 0.15 - r < near < 0.15
    assert near > wheel_floor_height(terrain, 1.2 - 0.06, 0.0, r)


def test_scalar_transition_is_a_rest_to_rest_quintic() -> None:
    blend = ScalarTransition(start_value=0.70, end_value=0.80, start_s=1.0, duration_s=2.0)
    assert blend.state(0.0) == (0.70, 0.0, 0.0)
    assert blend.state(3.5) == pytest.approx((0.80, 0.0, 0.0))
    assert blend.state(2.0)[0] == pytest.approx(0.75)
    for t in (1.3, 2.0, 2.9):
        assert blend.state(t)[1] == pytest.approx(_numeric_derivative(lambda s: blend.state(s)[0], t), abs=1e-7)
