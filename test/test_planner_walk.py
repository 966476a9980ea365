"""ComPlanner end to end (core, no ROS): crawl schedule, footholds, swings, MPC properties and failure handling."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.geometry2d import convex_hull_ccw, signed_distance_to_polygon, yaw_rad
from centauro_payload_walk.planner.com_planner import (
    LANDING_SPEED_MPS,
    MAX_FAILED_REPLANS,
    TIPPING_LANDING_SPEED_MPS,
    ComPlanner,
)
from centauro_payload_walk.planner.config import PlannerConfig, default_config
from centauro_payload_walk.planner.gait import BACKWARD_CRAWL_ORDER, CRAWL_ORDER, GaitState
from centauro_payload_walk.planner.leg_reach import LegReach
from centauro_payload_walk.planner.reference import PlannerReference
from centauro_payload_walk.planner.velocity_command import COMMAND_TIMEOUT_S, VelocityCommand
from centauro_payload_walk.qp_solver import QpResult
from centauro_payload_walk.robot_model import (
    LEG_KEYS,
    STANDING_FOOT_XY_M,
    WHEEL_RADIUS_M,
    foot_positions,
    load_robot_model,
)
from centauro_payload_walk.terrain import Terrain

ROBOT = load_robot_model()
DT = 0.01
# front_reach_ahead_m, and the planned pelvis's largest distance behind a front foothold at touchdown it gives at
# 0.1 m/s (t_s 0.6 / t_c 0.3 s) with a payload 8.7 cm ahead: 0.698 m without, 0.666 m with it (planner alone)
FRONT_REACH_M = 0.5
FRONT_REACH_PLANNED_M = 0.68


def _config(**changes: object) -> PlannerConfig:
    return dataclasses.replace(default_config(), **changes)


def _walk(
    planner: ComPlanner,
    start_s: float,
    end_s: float,
    command: Callable[[float], VelocityCommand | None],
    com_offset_xy: np.ndarray | None = None,
    on_step: Callable[[float, ComPlanner, PlannerReference], None] | None = None,
) -> list[PlannerReference]:
    references = []
    for i in range(round(start_s / DT), round(end_s / DT)):
        t = i * DT
        reference = planner.step(t, command(t), com_offset_xy, None)
        references.append(reference)
        if on_step is not None:
            on_step(t, planner, reference)
    return references


def _forward(speed_mps: float, from_s: float = 1.0, until_s: float = math.inf):  # type: ignore[no-untyped-def]
    return lambda t: VelocityCommand(t, speed_mps, 0.0, 0.0) if from_s <= t < until_s else None


def _swings(references: list[PlannerReference]) -> list[tuple[str, float, float]]:
    """(leg, lift-off, touchdown) from the 100 Hz contact flags."""
    swings, airborne = [], {}
    for reference in references:
        for leg in LEG_KEYS:
            if not reference.in_contact[leg] and leg not in airborne:
                airborne[leg] = reference.stamp_s
            elif reference.in_contact[leg] and leg in airborne:
                swings.append((leg, airborne.pop(leg), reference.stamp_s))
    return swings


def test_crawl_order_phase_durations_and_start_from_standing() -> None:
    cfg = default_config()
    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 14.0, _forward(0.06, from_s=1.03))
    swings = _swings(references)
    assert [leg for leg, _, _ in swings[:8]] == list(CRAWL_ORDER) * 2
    assert swings[0][1] == pytest.approx(1.1 + cfg.t_contact_s)  # walking starts at the next solve, on four feet
    for (_, liftoff, touchdown), (_, next_liftoff, _) in itertools.pairwise(swings):
        assert touchdown - liftoff == pytest.approx(cfg.t_swing_s)
        assert next_liftoff - touchdown == pytest.approx(cfg.t_contact_s)
    assert all(sum(not r.in_contact[leg] for leg in LEG_KEYS) <= 1 for r in references)
    assert all(r.in_contact[leg] for r in references if r.stamp_s < 1.6 for leg in LEG_KEYS)


@pytest.mark.parametrize("stop", ["stale", "zero"])
def test_returns_to_four_feet_when_the_command_is_zero_or_stale(stop: str) -> None:
    cfg = default_config()

    def command(t: float) -> VelocityCommand | None:
        if t < 5.0:
            return VelocityCommand(t, 0.06, 0.0, 0.0)
        return VelocityCommand(t, 0.0, 0.0, 0.0) if stop == "zero" else None

    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 12.0, command)
    swings = _swings(references)
    last_touchdown = swings[-1][2]
    # the swing in progress when the command stopped (stale from 5.5 s) lands; no other leg lifts after that
    assert last_touchdown <= 5.5 + cfg.t_swing_s + 1e-9
    assert all(all(r.in_contact.values()) for r in references if r.stamp_s >= last_touchdown)
    final = references[-1]
    assert np.linalg.norm(final.com_velocity_mps) < 1e-3
    assert signed_distance_to_polygon(final.com_position_m[:2], final.support_polygon_m[:, :2]) <= 0.0


def test_walking_resumes_with_the_next_leg_of_the_sequence() -> None:
    def command(t: float) -> VelocityCommand | None:
        return VelocityCommand(t, 0.06, 0.0, 0.0) if t < 3.0 or t >= 6.0 else None

    swings = _swings(_walk(ComPlanner(default_config(), ROBOT, Terrain()), 0.0, 10.0, command))
    legs = [leg for leg, _, _ in swings]
    assert legs == list(CRAWL_ORDER[: len(legs)])
    assert any(liftoff > 6.0 for _, liftoff, _ in swings)


def test_touchdowns_centre_each_stance_on_the_nominal_offset() -> None:
    # 0.36 m steps: above the default cap (the front feet beyond reach then)
    cfg, speed = _config(max_step_length_m=0.5), 0.06
    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 16.0, _forward(speed, from_s=1.0))
    by_time = {round(r.stamp_s / DT): r for r in references}
    for leg, _, touchdown in _swings(references):
        foothold = by_time[round(touchdown / DT)].foot_position_m[leg]
        mid_stance_s = touchdown + 0.5 * cfg.stance_duration_s
        frame_x = speed * (mid_stance_s - 1.0)  # the gait frame starts at the pelvis (x = 0) when walking starts
        nominal_x, nominal_y = cfg.nominal_foot_xy_m(leg)
        assert foothold[0] == pytest.approx(frame_x + nominal_x, abs=1e-9)
        assert foothold[1] == pytest.approx(nominal_y, abs=1e-9)
        assert foothold[2] == 0.0


@pytest.mark.parametrize("max_step_m", [0.30, 0.18])
def test_a_fast_command_is_scaled_to_the_step_length_cap(max_step_m: float) -> None:
    cfg = _config(max_step_length_m=max_step_m)
    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 16.0, _forward(0.08, from_s=1.0))
    by_time = {round(r.stamp_s / DT): r for r in references}
    speed = max_step_m / (4.0 * cfg.stride_s)  # what the planner walks: one step per crawl cycle
    swings = _swings(references)
    assert len(swings) >= 8
    for leg, _, touchdown in swings:
        frame_x = speed * (touchdown + 0.5 * cfg.stance_duration_s - 1.0)
        foothold = by_time[round(touchdown / DT)].foot_position_m[leg]
        assert foothold[0] == pytest.approx(frame_x + cfg.nominal_foot_xy_m(leg)[0], abs=1e-9)


@pytest.mark.parametrize(("vy_mps", "walked_vy_mps"), [(0.05, 0.025), (0.02, 0.02)])
def test_a_fast_sideways_command_is_scaled_to_the_lateral_step_cap(vy_mps: float, walked_vy_mps: float) -> None:
    cfg = _config(max_lateral_step_m=0.15)  # 0.15 m per 6 s cycle: 0.025 m/s
    command = lambda t: VelocityCommand(t, 0.0, vy_mps, 0.0) if t >= 1.0 else None  # noqa: E731
    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 16.0, command)
    by_time = {round(r.stamp_s / DT): r for r in references}
    swings = _swings(references)
    assert len(swings) >= 8
    for leg, _, touchdown in swings:
        frame_y = walked_vy_mps * (touchdown + 0.5 * cfg.stance_duration_s - 1.0)
        foothold = by_time[round(touchdown / DT)].foot_position_m[leg]
        assert foothold[0] == pytest.approx(cfg.nominal_foot_xy_m(leg)[0], abs=1e-9)
        assert foothold[1] == pytest.approx(frame_y + cfg.nominal_foot_xy_m(leg)[1], abs=1e-9)


def test_step_footholds_heights_and_wheel_clearance() -> None:
    terrain = Terrain(step_enabled=True, step_x_m=1.2, step_height_m=0.15)
    cfg = _config(max_step_length_m=0.5)
    references = _walk(ComPlanner(cfg, ROBOT, terrain), 0.0, 32.0, _forward(0.08, until_s=28.0))
    by_time = {round(r.stamp_s / DT): r for r in references}
    swings = _swings(references)
    crossed = 0
    for leg, liftoff, touchdown in swings:
        foothold = by_time[round(touchdown / DT)].foot_position_m[leg]
        assert foothold[2] == terrain.height_at(foothold[0])
        assert not 1.2 - WHEEL_RADIUS_M - 0.04 + 1e-9 < foothold[0] < 1.2 + 0.06 - 1e-9  # not on or at the edge
        start = by_time[round(liftoff / DT)].foot_position_m[leg]
        crossed += start[0] < 1.2 < foothold[0]
        for i in range(round(liftoff / DT), round(touchdown / DT)):
            x, _, z = by_time[i].foot_position_m[leg]
            dx, dz = max(1.2 - x, 0.0), max(z + WHEEL_RADIUS_M - 0.15, 0.0)  # wheel centre to the step block
            assert math.hypot(dx, dz) >= WHEEL_RADIUS_M - 1e-9, (leg, i * DT)
            assert z >= terrain.height_at(x) - 1e-9
    assert crossed == 4  # every leg went up
    assert references[-1].com_position_m[2] == pytest.approx(cfg.com_height_m + 0.15, abs=1e-6)


def test_a_foothold_near_the_edge_dodges_it_towards_where_the_leg_is_at_touchdown() -> None:
    # walking, a foot lands half a stroke ahead of its nominal point around the body, at the far end of its reach:
    # moving it off the edge must not push it even farther out
    step_x, speed = 0.9, 0.06
    terrain = Terrain(step_enabled=True, step_x_m=step_x, step_height_m=0.15)
    cfg = _config(max_step_length_m=0.5)
    references = _walk(ComPlanner(cfg, ROBOT, terrain), 0.0, 26.0, _forward(speed))
    by_time = {round(r.stamp_s / DT): r for r in references}
    below, above = step_x - WHEEL_RADIUS_M - 0.04, step_x + 0.06
    dodged = 0
    for leg, _, touchdown in _swings(references):
        nominal_x = cfg.nominal_foot_xy_m(leg)[0]
        unmoved_x = speed * (touchdown + 0.5 * cfg.stance_duration_s - 1.0) + nominal_x
        if not below < unmoved_x < above:
            continue
        dodged += 1
        body_x = speed * (touchdown - 1.0) + nominal_x
        nearer = below if abs(body_x - below) < abs(above - body_x) else above
        assert by_time[round(touchdown / DT)].foot_position_m[leg][0] == pytest.approx(nearer, abs=1e-9), leg
    assert dodged >= 2


@pytest.mark.parametrize(("shift_xy_m", "taken"), [((0.03, -0.02), True), ((0.4, 0.0), False)])
def test_a_landed_foot_is_held_where_the_estimate_has_it(shift_xy_m: tuple[float, float], taken: bool) -> None:
    # after lf's first touchdown the estimate puts the pelvis so that lf is shift_xy_m off its planned foothold; a
    # shift beyond MAX_FOOTHOLD_CORRECTION_M is an estimate that lost the robot
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    standing = foot_positions(ROBOT, ROBOT.model.createData(), ROBOT.q_standing)
    lf_from_pelvis = standing["lf"] - ROBOT.q_standing[:3]  # the joints stay standing: the planner gets None
    command, planned, references = _forward(0.05), None, []
    for i in range(round(3.5 / DT)):  # lf lands at 2.5 s, the next foot at 4 s
        t = i * DT
        estimate = None
        if planned is not None:
            pelvis = planned + np.array([*shift_xy_m, 0.0]) - lf_from_pelvis
            estimate = np.array([*pelvis, 0.0, 0.0, 0.0, 1.0])
        reference = planner.step(t, command(t), None, None, estimate)
        references.append(reference)
        if planned is None and len(_swings(references)) == 1:
            planned = reference.foot_position_m["lf"].copy()  # the first touchdown, lf's
    assert planned is not None and _swings(references)[0][0] == "lf"
    held = references[-1].foot_position_m["lf"]
    expected = planned[:2] + np.array(shift_xy_m) if taken else planned[:2]
    np.testing.assert_allclose(held[:2], expected, atol=1e-9)
    assert held[2] == planned[2]
    lag = planner.pelvis_lag_m
    assert lag is not None and np.all(np.isfinite(lag))
    with pytest.raises(InputError):
        planner.step(3.5, None, None, None, np.zeros(3))  # a pose is position + quaternion


@pytest.mark.parametrize("down_after_s", [0.15, None])
def test_a_late_foot_is_read_again_once_it_has_landed(down_after_s: float | None) -> None:
    # a late foot (a bent front leg): the estimate has lf 3 cm above its foothold and 6 cm ahead of it after the
    # planned touchdown, and read then only, the plan kept that point. It is read at LANDED_AFTER_S and again at
    # LANDED_BY_S: held where it landed (3 cm ahead, 2 cm right), or, never down, where it is then
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    standing = foot_positions(ROBOT, ROBOT.model.createData(), ROBOT.q_standing)
    lf_from_pelvis = standing["lf"] - ROBOT.q_standing[:3]
    air, down = np.array([0.06, 0.0, 0.03]), np.array([0.03, -0.02, 0.0])
    command, planned, touchdown_s, references = _forward(0.05), None, None, []
    held_first = None
    for i in range(round(3.5 / DT)):  # lf lands at 2.5 s, the next foot at 4 s
        t = i * DT
        estimate = None
        if planned is not None and touchdown_s is not None:
            landed = down_after_s is not None and t >= touchdown_s + down_after_s - 1e-9
            pelvis = planned + (down if landed else air) - lf_from_pelvis
            estimate = np.array([*pelvis, 0.0, 0.0, 0.0, 1.0])
        reference = planner.step(t, command(t), None, None, estimate)
        references.append(reference)
        if planned is None and len(_swings(references)) == 1:
            planned, touchdown_s = reference.foot_position_m["lf"].copy(), t  # the first touchdown, lf's
        if touchdown_s is not None and abs(t - (touchdown_s + 0.12)) < 0.5 * DT:
            held_first = reference.foot_position_m["lf"].copy()
    assert planned is not None and held_first is not None
    np.testing.assert_allclose(held_first[:2], planned[:2] + air[:2], atol=1e-9)  # the first read, in the air
    held = references[-1].foot_position_m["lf"]
    expected = planned[:2] + (down[:2] if down_after_s is not None else air[:2])
    np.testing.assert_allclose(held[:2], expected, atol=1e-9)
    assert held[2] == planned[2]


def test_every_planned_zmp_satisfies_the_vertex_constraint_over_a_gait_cycle() -> None:
    cfg = default_config()
    offset = np.array([0.10, 0.02])
    solves = []

    def record(t: float, planner: ComPlanner, _: PlannerReference) -> None:
        stats = planner.last_solve_stats
        if stats is not None and stats.stamp_s == t:
            assert stats.solved, stats
            solves.append((planner.last_problem[0], planner.last_solution))  # type: ignore[index]

    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 1.0 + 4 * cfg.stride_s + 1.0, _forward(0.08),
                       offset, record)
    assert len(solves) >= 10 * 4 * cfg.stride_s
    by_time = {round(r.stamp_s / DT): r for r in references}
    checked_against_contacts = 0
    for problem, solution in solves:
        weights = solution.vertex_weights
        stance = problem.stance
        assert np.all(weights >= cfg.w_min - 1e-6) and np.all(weights <= cfg.w_max + 1e-6)
        np.testing.assert_allclose((stance * weights).sum(axis=1), 1.0, atol=1e-6)
        np.testing.assert_allclose(np.einsum("ki,ki,kia->ka", stance, weights, problem.footholds_xy_m),
                                   solution.zmp_xy_m, atol=1e-6)
    # independently of the QP's flags: each planned ZMP lies in the feet the reference has in contact then
    for reference in references:
        plan = reference.plan
        if plan is None or plan.solve_stamp_s != reference.stamp_s or reference.stamp_s < 1.0:
            continue  # plans made before the command cannot know the lift-offs
        for t_k, zmp in zip(plan.times_s, plan.zmp_xy_m):
            later = by_time.get(round(t_k / DT))
            if later is None:
                continue
            stance_feet = np.array([later.foot_position_m[leg] for leg in LEG_KEYS if later.in_contact[leg]])
            hull = convex_hull_ccw(stance_feet)[:, :2]
            assert signed_distance_to_polygon(zmp, hull) <= 1e-6, (reference.stamp_s, t_k)
            checked_against_contacts += 1
    assert checked_against_contacts > 500


@pytest.mark.parametrize("gamma", [0.0, 1.0])
def test_standing_com_converges_to_the_support_centre(gamma: float) -> None:
    """With four feet and no command, the CoM settles where beta's and gamma's pulls balance.

    Both references are the four-feet centre, so the nominal-mode optimum is c = centre - gamma d / (beta + gamma)
    with d = (pelvis point above the nominal stance centre) - CoM, ~0 at the standing pose: the support centre.
    """
    cfg = _config(gamma=gamma, use_estimated_offset=False)
    planner = ComPlanner(cfg, ROBOT, Terrain())
    final = _walk(planner, 0.0, 6.0, lambda t: None)[-1]
    centre = np.mean([final.foot_position_m[leg][:2] for leg in LEG_KEYS], axis=0)
    d = final.pelvis_position_m[:2] + cfg.stance_centre_xy_m - final.com_position_m[:2]  # yaw 0
    expected = centre - gamma / (cfg.beta + gamma) * d
    np.testing.assert_allclose(final.com_position_m[:2], expected, atol=1e-3)
    assert np.linalg.norm(final.com_velocity_mps) < 1e-3
    np.testing.assert_allclose(final.com_position_m[:2], centre, atol=2e-3)


def test_large_beta_puts_the_zmp_at_the_stance_centre() -> None:
    offset = np.array([0.08, 0.03])
    errors = {}
    for beta in (1.0, 1000.0):
        planner = ComPlanner(_config(beta=beta), ROBOT, Terrain())
        final = _walk(planner, 0.0, 6.0, lambda t: None, offset)[-1]
        centre = np.mean([final.foot_position_m[leg][:2] for leg in LEG_KEYS], axis=0)
        assert final.plan is not None
        errors[beta] = float(np.linalg.norm(final.plan.zmp_xy_m - centre, axis=1).max())
    # static optimum: |z - centre| = gamma / (beta + gamma) |c_e - d| (0.043 m at beta = 1, d ~ 0); the horizon's
    # tail adds a little to the receding-horizon steady state
    assert errors[1000.0] < 2.5e-3
    assert errors[1.0] > 0.03


@pytest.mark.parametrize(("gamma", "expected_shift_m"), [(0.0, 0.10), (1.0, 0.05)])
def test_reactive_mode_moves_the_nominal_com_back_by_the_offset_share(gamma: float, expected_shift_m: float) -> None:
    """At standstill the planned true CoM c + c_e moves by beta / (beta + gamma) of c_e towards the centre."""
    offset = np.array([0.10, 0.0])
    com = {}
    for reactive in (True, False):
        planner = ComPlanner(_config(gamma=gamma, use_estimated_offset=reactive), ROBOT, Terrain())
        com[reactive] = _walk(planner, 0.0, 6.0, lambda t: None, offset)[-1].com_position_m
    shift = com[False] - com[True]
    assert shift[0] == pytest.approx(expected_shift_m, abs=2e-3)
    assert abs(shift[1]) < 1e-3


@pytest.mark.parametrize("reactive", [True, False])
def test_the_plans_zmp_is_its_com_plus_the_offset_in_use(reactive: bool) -> None:
    """com_offset_in_use_xy_m is eq. (7)'s c_e (the estimate in reactive mode, zero in nominal): at standstill the
    reference's c + c_e - c'' / omega^2 is the MPC's own ZMP (10 cm apart between the modes)."""
    offset = np.array([0.10, -0.02])
    cfg = _config(use_estimated_offset=reactive)
    planner = ComPlanner(cfg, ROBOT, Terrain())
    reference = _walk(planner, 0.0, 6.0, lambda t: None, offset)[-1]
    np.testing.assert_allclose(planner.com_offset_in_use_xy_m, offset if reactive else np.zeros(2))
    zmp = (reference.com_position_m[:2] + planner.com_offset_in_use_xy_m
           - reference.com_acceleration_mps2[:2] / cfg.omega_radps**2)
    assert planner.last_solution is not None
    np.testing.assert_allclose(planner.last_solution.zmp_xy_m[0], zmp, atol=1e-3)


def test_references_are_continuous_and_finite_while_walking() -> None:
    planner = ComPlanner(_config(max_step_length_m=0.5), ROBOT, Terrain())
    references = _walk(planner, 0.0, 14.0, _forward(0.08), np.array([0.1, 0]))
    for before, after in itertools.pairwise(references):
        # one 10 ms step: no jumps at replanning (the MPC starts from the reference state; only the jerk changes)
        np.testing.assert_allclose(after.com_position_m, before.com_position_m + DT * before.com_velocity_mps,
                                   atol=1e-4)
        np.testing.assert_allclose(after.com_velocity_mps, before.com_velocity_mps + DT * before.com_acceleration_mps2,
                                   atol=2e-3)
        # the acceleration ramps with the (cheap, alpha = 1e-6) jerk: ~20 m/s^3 when the ZMP crosses a diagonal
        np.testing.assert_allclose(after.com_acceleration_mps2, before.com_acceleration_mps2, atol=0.3)
        for leg in LEG_KEYS:
            assert np.linalg.norm(after.foot_position_m[leg] - before.foot_position_m[leg]) < 0.02
    # and the CoM velocity follows the command on average over a cycle
    last_cycle = [r for r in references if r.stamp_s >= 8.0]
    advance = last_cycle[-1].com_position_m[0] - last_cycle[0].com_position_m[0]
    assert advance / (last_cycle[-1].stamp_s - last_cycle[0].stamp_s) == pytest.approx(0.08, rel=0.2)


def test_nan_input_keeps_the_remainder_of_the_previous_plan() -> None:
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    _walk(planner, 0.0, 3.0, _forward(0.06))
    plan = planner.step(3.0, VelocityCommand(3.0, 0.06, 0, 0), None, None).plan
    assert plan is not None and plan.solve_stamp_s == 3.0
    nan_offset = np.array([math.nan, 0.0])
    for i in range(1, 31):
        t = 3.0 + i * DT
        reference = planner.step(t, VelocityCommand(t, 0.06, 0, 0), nan_offset, None)
        stats = planner.last_solve_stats
        assert stats is not None
        if i % 10 == 0:
            assert not stats.solved and stats.status == "nan_input"
            assert reference.plan is plan
            k = i // 10 - 1
            np.testing.assert_allclose(reference.com_position_m[:2], plan.com_xy_m[k], atol=1e-12)
    reference = planner.step(3.31, VelocityCommand(3.31, 0.06, 0, 0), np.zeros(2), None)
    assert planner.step(3.4, VelocityCommand(3.4, 0.06, 0, 0), None, None).plan.solve_stamp_s == 3.4  # type: ignore
    assert planner.last_solve_stats.solved  # type: ignore[union-attr]
    joints = ROBOT.q_standing[7:].copy()
    joints[3] = math.nan
    planner.step(3.5, VelocityCommand(3.5, 0.06, 0, 0), None, joints)
    assert planner.last_solve_stats.status == "nan_input"  # type: ignore[union-attr]


def test_failed_solve_keeps_the_previous_plan_and_counts(monkeypatch: pytest.MonkeyPatch) -> None:
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    _walk(planner, 0.0, 3.0, _forward(0.06))
    plan = planner.step(3.0, VelocityCommand(3.0, 0.06, 0, 0), None, None).plan
    solver = planner._solver  # inject a solver failure

    def failing(data, guess=None):  # type: ignore[no-untyped-def]
        x = np.full(data.size[0], math.nan)
        return QpResult(x=x, y=np.zeros(data.size[1]), z=np.zeros(data.size[2]), solved=False,
                        status="PROXQP_MAX_ITER_REACHED", iterations=1000, solve_time_s=0.0, warm_start_used=True,
                        primal_residual=1.0)

    monkeypatch.setattr(solver, "solve", failing)
    references = _walk(planner, 3.01, 3.6, _forward(0.06))
    stats = planner.last_solve_stats
    assert stats is not None and not stats.solved and stats.failures_total == 5
    assert all(r.plan is plan for r in references)
    assert plan is not None
    for reference in references:
        assert all(np.all(np.isfinite(v)) for v in (reference.com_position_m, reference.com_velocity_mps))
        hits = np.flatnonzero(np.isclose(plan.times_s, reference.stamp_s))
        if hits.size:
            np.testing.assert_allclose(reference.com_position_m[:2], plan.com_xy_m[hits[0]], atol=1e-12)
    monkeypatch.undo()
    planner.step(3.6, VelocityCommand(3.6, 0.06, 0, 0), None, None)
    assert planner.last_solve_stats.solved  # type: ignore[union-attr]


def test_failed_solves_in_a_row_start_over_from_the_measured_stance(monkeypatch: pytest.MonkeyPatch) -> None:
    """With a pelvis estimate, MAX_FAILED_REPLANS failed solves in a row do not leave the reference on the tail of
    the last plan (it runs off): the planner starts over where the estimate and the joints have the robot."""
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    pelvis = np.array([0.3, 0.02, ROBOT.q_standing[2], 0.0, 0.0, 0.0, 1.0])  # where the estimate has the robot
    for i in range(round(3.0 / DT)):
        planner.step(i * DT, VelocityCommand(i * DT, 0.06, 0, 0), None, None, pelvis)

    def failing(data, guess=None):  # type: ignore[no-untyped-def]
        return QpResult(x=np.full(data.size[0], math.nan), y=np.zeros(data.size[1]), z=np.zeros(data.size[2]),
                        solved=False, status="PROXQP_PRIMAL_INFEASIBLE", iterations=10, solve_time_s=0.0,
                        warm_start_used=True, primal_residual=1.0)

    monkeypatch.setattr(planner._solver, "solve", failing)
    references = [planner.step(t, VelocityCommand(t, 0.06, 0, 0), None, None, pelvis)
                  for t in np.arange(3.0, 3.25, DT)]
    assert planner.restarts_after_failures >= 1  # and again while the solves keep failing
    assert planner.last_solve_stats.failures_total >= MAX_FAILED_REPLANS  # type: ignore[union-attr]
    restarted = next(r for r in references if np.allclose(r.com_velocity_mps, 0.0))  # at rest, where it stands
    start = ComPlanner(default_config(), ROBOT, Terrain()).step(0.0, None, None, None, pelvis)
    np.testing.assert_allclose(restarted.com_position_m[:2], start.com_position_m[:2], atol=1e-6)
    monkeypatch.undo()
    for t in np.arange(3.25, 3.5, DT):
        planner.step(t, VelocityCommand(t, 0.06, 0, 0), None, None, pelvis)
    assert planner.last_solve_stats.solved  # type: ignore[union-attr]


def test_new_config_applies_at_the_next_solve() -> None:
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    _walk(planner, 0.0, 2.01, _forward(0.06))  # last solve at 2.0
    planner.set_config(_config(horizon_steps=40, sample_time_s=0.05))
    reference = planner.step(2.05, VelocityCommand(2.05, 0.06, 0, 0), None, None)
    assert reference.plan is not None and len(reference.plan.times_s) == 20
    assert planner.config.horizon_steps == 40
    reference = planner.step(2.1, VelocityCommand(2.1, 0.06, 0, 0), None, None)
    assert reference.plan is not None and len(reference.plan.times_s) == 40
    np.testing.assert_allclose(np.diff(reference.plan.times_s), 0.05)
    assert not planner.last_solve_stats.warm_start_used  # type: ignore[union-attr]  # new size, new QP
    planner.step(2.2, VelocityCommand(2.2, 0.06, 0, 0), None, None)
    assert planner.last_solve_stats.warm_start_used  # type: ignore[union-attr]


def test_com_height_change_is_a_smooth_transition() -> None:
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    _walk(planner, 0.0, 2.0, lambda t: None)
    planner.set_config(_config(com_height_m=0.70))
    heights = [r.com_position_m[2] for r in _walk(planner, 2.0, 4.0, lambda t: None)]
    assert heights[0] == pytest.approx(0.735)
    assert heights[-1] == pytest.approx(0.70)
    assert np.max(np.abs(np.diff(heights))) < 0.001


def test_initialises_from_the_measured_joints_and_restarts_when_time_goes_back() -> None:
    joints = ROBOT.q_standing[7:].copy()
    joints[ROBOT.joint_index("hip_yaw_1")] += 0.1
    q = ROBOT.q_from_joints(pin.XYZQUATToSE3(ROBOT.q_standing[:7]), joints)
    data = ROBOT.model.createData()
    expected_feet = foot_positions(ROBOT, data, q)
    expected_com = pin.centerOfMass(ROBOT.model, data, q)
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    first = planner.step(0.0, None, None, joints)
    for leg in LEG_KEYS:
        np.testing.assert_allclose(first.foot_position_m[leg], expected_feet[leg], atol=1e-9)  # z: on the ground
    np.testing.assert_allclose(first.com_position_m, expected_com, atol=1e-9)
    assert np.linalg.norm(expected_feet["lf"][:2] - STANDING_FOOT_XY_M["lf"]) > 0.01
    _walk(planner, 0.01, 3.0, _forward(0.06))
    restarted = planner.step(0.0, None, None, ROBOT.q_standing[7:])
    for leg in LEG_KEYS:
        np.testing.assert_allclose(restarted.foot_position_m[leg][:2], STANDING_FOOT_XY_M[leg], atol=1e-9)
    assert all(restarted.in_contact.values())
    assert not planner.walking  # the command from before the restart is forgotten


@pytest.mark.parametrize(
    ("t_swing_s", "t_contact_s", "sample_time_s", "horizon_steps"),
    [(1.0, 0.5, 0.1, 18), (0.5, 0.3, 0.1, 11), (2.0, 0.3, 0.1, 26), (1.0, 0.3, 0.05, 31)],
)
def test_stays_bounded_at_the_shortest_allowed_horizon(
    t_swing_s: float, t_contact_s: float, sample_time_s: float, horizon_steps: int
) -> None:
    """At full step length with a large offset, the shortest horizon the config accepts keeps the plan bounded."""
    cfg = _config(t_swing_s=t_swing_s, t_contact_s=t_contact_s, sample_time_s=sample_time_s,
                  horizon_steps=horizon_steps)
    planner = ComPlanner(cfg, ROBOT, Terrain())
    worst = 0.0
    for reference in _walk(planner, 0.0, 20.0, _forward(0.5), np.array([0.10, 0.0])):
        centre = np.mean([reference.foot_position_m[leg][:2] for leg in LEG_KEYS], axis=0)
        worst = max(worst, float(np.linalg.norm(reference.com_position_m[:2] - centre)))
    assert worst < 0.3
    assert planner.last_solve_stats.failures_total == 0  # type: ignore[union-attr]
    swings = _swings(_walk(planner, 20.0, 20.0 + 8 * cfg.stride_s, _forward(0.5)))
    assert len(swings) >= 7  # still walking (0.5 m/s is scaled to the step-length limit, not refused)


def test_a_diverging_plan_is_refused_and_walking_stops(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = _config()
    planner = ComPlanner(cfg, ROBOT, Terrain())
    statuses = []
    solve = planner._solver.solve

    def runaway_after_5_s(data, guess=None):  # type: ignore[no-untyped-def]
        result = solve(data, guess)
        if planner._time_s < 5.0:
            return result
        return dataclasses.replace(result, x=result.x * 1e3)  # jerks that drive the CoM off in the first 0.5 s

    monkeypatch.setattr(planner._solver, "solve", runaway_after_5_s)

    def record(t: float, p: ComPlanner, _: PlannerReference) -> None:
        stats = p.last_solve_stats
        if stats is not None and stats.stamp_s == t:
            statuses.append((t, stats.status))

    references = _walk(planner, 0.0, 12.0, _forward(0.08), np.array([0.10, 0.0]), record)
    first = next(t for t, status in statuses if status == "diverging")
    swings = _swings(references)
    assert all(liftoff <= first + 1e-9 for _, liftoff, _ in swings)  # no leg lifts on a refused plan
    assert all(all(r.in_contact.values()) for r in references if r.stamp_s > swings[-1][2])


def test_legs_lift_only_while_the_plan_covers_their_swing(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = default_config()
    planner = ComPlanner(cfg, ROBOT, Terrain())
    _walk(planner, 0.0, 3.01, _forward(0.06))  # RH lifted at 3.0; the 3.0 plan lasts until 5.0

    def failing(data, guess=None):  # type: ignore[no-untyped-def]
        return QpResult(x=np.zeros(data.size[0]), y=np.zeros(data.size[1]), z=np.zeros(data.size[2]), solved=False,
                        status="PROXQP_MAX_ITER_REACHED", iterations=1000, solve_time_s=0.0, warm_start_used=True,
                        primal_residual=1.0)

    monkeypatch.setattr(planner._solver, "solve", failing)
    during = _walk(planner, 3.01, 6.0, _forward(0.06))
    monkeypatch.undo()
    after = _walk(planner, 6.0, 9.0, _forward(0.06))
    swings = _swings(during + after)
    # RH (3.0 - 4.0) lands; RF would lift at 4.5 and land at 5.5, after the plan's end: it waits
    assert [leg for leg, _, _ in swings] == ["rh", "rf"]
    assert swings[1][1] == pytest.approx(6.5)  # walking restarted at the 6.0 solve, with a contact phase
    assert all(all(r.in_contact.values()) for r in during if r.stamp_s >= 4.0)


def test_come_to_rest_lands_the_swing_and_starts_no_new_step() -> None:
    """The degraded mode of a planner without estimate or controller: with the command still on, the swing in
    progress lands and no foot lifts again until the rest is lifted."""
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    _walk(planner, 0.0, 4.0, _forward(0.05))
    assert planner.walking
    planner.come_to_rest()
    cfg = planner.config
    references = _walk(planner, 4.0, 4.0 + cfg.t_swing_s + cfg.t_contact_s + 4.0, _forward(0.05))
    settle = round((cfg.t_swing_s + 0.05) / DT)
    assert not planner.walking
    assert all(all(r.in_contact.values()) for r in references[settle:])  # on four feet from then on
    com = np.array([r.com_position_m[:2] for r in references[-100:]])
    assert np.ptp(com, axis=0).max() < 0.01  # and the CoM came to rest
    planner.come_to_rest(False)
    assert _swings(_walk(planner, 12.0, 16.0, _forward(0.05)))  # walks on


def test_a_rest_lifted_late_in_a_contact_phase_gets_a_whole_one_before_the_next_lift_off() -> None:
    """An estimator paused 1.4 s of sim time at 4.0 s (CI's pause; docs/faults_history.md): the planner rests while RH's
    swing lands, its plans settle the CoM over the four feet, and the estimate is back 0.1 s before RF's lift-off.
    RF lifted then, with the CoM on its side of the diagonal; the MPC threw the CoM (headless 0.85 m/s, two
    restarts after failed solves; here, without the robot, 167 m/s). Now walking starts again with a whole contact
    phase of plans that shift it."""
    cfg = default_config()
    planner = ComPlanner(cfg, ROBOT, Terrain())
    walking = _walk(planner, 0.0, 3.2, _forward(0.06))  # RH lifts at 3.0, lands at 4.0; RF would lift at 4.5
    planner.come_to_rest()
    resting = _walk(planner, 3.2, 4.4, _forward(0.06))
    planner.come_to_rest(False)
    after = _walk(planner, 4.4, 8.0, _forward(0.06))
    swings = _swings(walking + resting + after)
    assert [leg for leg, _, _ in swings[:3]] == ["lf", "rh", "rf"]
    assert swings[2][1] == pytest.approx(4.4 + cfg.t_contact_s)  # the contact phase started over at 4.4
    lifted = next(r for r in after if not r.in_contact["rf"])
    triangle = np.array([lifted.foot_position_m[leg][:2] for leg in ("lf", "lh", "rh")])
    assert signed_distance_to_polygon(lifted.com_position_m[:2], convex_hull_ccw(triangle)) < -0.03  # inside
    assert planner.last_solve_stats is not None and planner.last_solve_stats.failures_total == 0
    # the same walk without the rest peaks at 0.33 m/s; RF lifting at 4.5 s: 167 m/s, 27 failed solves
    assert max(float(np.linalg.norm(r.com_velocity_mps[:2])) for r in after) < 0.4


def test_a_planner_started_mid_swing_lands_the_airborne_foot_first() -> None:
    """Restarted from a measured stance with a foot 6 cm up: that foot comes down first, straight, then the crawl
    goes on with the next leg."""
    joints = ROBOT.q_standing[7:].copy()
    first = ComPlanner(default_config(), ROBOT, Terrain())
    first.step(0.0, None, None, joints)
    references = _walk(first, 0.01, 6.0, _forward(0.05, from_s=0.0))
    in_air = next(r for r in references
                  if not r.in_contact["lf"] and r.foot_position_m["lf"][2] - r.foot_position_m["rf"][2] > 0.06)
    # the controller's model at that instant (IK of the nominal model onto the reference) is what the robot
    # measures: reproduce it with the joints that put lf at the reference's height
    from centauro_payload_walk.controller.config import default_config as controller_config
    from centauro_payload_walk.controller.whole_body_controller import WholeBodyController

    controller = WholeBodyController(controller_config(), ROBOT)
    controller.reset(joints)
    for r in references[: references.index(in_air) + 1]:
        command = controller.step(r.stamp_s, r)
    lifted_joints = command.position_rad
    restarted = ComPlanner(default_config(), ROBOT, Terrain())
    after = _walk_with_joints(restarted, 0.0, 3.0, lifted_joints)
    assert not after[0].in_contact["lf"] and all(after[0].in_contact[leg] for leg in ("rf", "lh", "rh"))
    landed = next(r for r in after if r.in_contact["lf"])
    stance_z = np.mean([after[0].foot_position_m[leg][2] for leg in ("rf", "lh", "rh")])
    height = after[0].foot_position_m["lf"][2] - stance_z
    assert height > 0.04
    # soon (late in a swing the CoM is already ahead of the three feet), within half a swing; here the CoM at rest is
    # outside what the MPC admits over rf lh rh (it is on their diagonal), so at the faster speed
    landing_s = min(height / TIPPING_LANDING_SPEED_MPS, 0.5 * default_config().t_swing_s)
    assert landed.stamp_s == pytest.approx(landing_s, abs=0.011)
    start_xy = after[0].foot_position_m["lf"][:2]
    np.testing.assert_allclose(landed.foot_position_m["lf"][:2], start_xy, atol=1e-6)  # straight down
    assert landed.foot_position_m["lf"][2] == pytest.approx(stance_z, abs=0.01)
    swings = _swings(_walk(restarted, 3.0, 9.0, _forward(0.05, from_s=3.0)))
    assert swings[0][0] == "rh"  # the crawl goes on after lf


# Two stances the planner re-planned from at the controller's return in graph plays of the respawn test that fell
# (2026-12-18, "re-planned (the controller is back) ..." log lines; c_e from their bags): killed late in an lf swing,
# the simulator held lf up ahead of rf while the plan walked on. Feet, CoM x y, estimated pelvis x y, c_e x y [m]
HELD_UP_AHEAD = {
    "d74-4 (fell 23.2 s)": ({"lf": (1.023, 0.364, 0.055), "rf": (0.924, -0.290, 0.004), "lh": (0.326, 0.394, 0.004),
                             "rh": (0.007, -0.308, 0.004)}, (0.526, 0.033), (0.349, 0.029), (0.101, 0.015)),
    "d73-5 (fell 27.8 s)": ({"lf": (1.084, 0.365, 0.075), "rf": (0.995, -0.295, 0.010), "lh": (0.431, 0.393, 0.010),
                             "rh": (0.273, -0.303, 0.010)}, (0.633, 0.015), (0.439, 0.005), (0.093, 0.013)),
}


def _replanned_from(monkeypatch: pytest.MonkeyPatch, play: str, com_xy: tuple[float, float] | None = None,
                    ) -> tuple[ComPlanner, list[PlannerReference]]:
    """The planner re-planned from a logged stance (the measured stance stubbed with it: the log has no joints; the
    feet stay where the robot has them), CoM at `com_xy` (None: the logged one), walking on at 0.05 m/s for 3 s."""
    feet_m, logged_com_xy, pelvis_xy, offset_xy = HELD_UP_AHEAD[play]
    com_xy = logged_com_xy if com_xy is None else com_xy
    cfg = default_config()
    feet = {leg: np.array(p) for leg, p in feet_m.items()}
    com = np.array([*com_xy, cfg.com_height_m + feet["rh"][2]])
    landed = {leg: np.array([p[0], p[1], feet["rh"][2]]) for leg, p in feet.items()}
    planner = ComPlanner(cfg, ROBOT, Terrain())
    monkeypatch.setattr(planner._kinematics, "initial_stance", lambda joints, pelvis: (
        {leg: p.copy() for leg, p in feet.items()}, com.copy()))
    monkeypatch.setattr(planner._kinematics, "foot_positions", lambda pelvis, joints: {
        leg: p.copy() for leg, p in landed.items()})
    pelvis_from_com = np.array([pelvis_xy[0] - logged_com_xy[0], pelvis_xy[1] - logged_com_xy[1], 0.07])
    monkeypatch.setattr(planner._kinematics, "pelvis_from_com_in_pelvis_frame", lambda joints: pelvis_from_com.copy())
    pose = np.array([*pelvis_xy, ROBOT.q_standing[2], 0.0, 0.0, 0.0, 1.0])
    offset = np.array(offset_xy)
    references = [planner.step(0.0, VelocityCommand(0.0, 0.05, 0.0, 0.0), offset, None, pose)]
    references += _walk(planner, DT, 3.0, _forward(0.05, from_s=0.0), offset)
    return planner, references


@pytest.mark.parametrize("play", sorted(HELD_UP_AHEAD))
def test_a_front_foot_held_up_ahead_lands_before_the_plan_throws_the_com_across(
    play: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Re-planned from such a stance: lf lands straight down first, then rh lifts. While lf is in the air the CoM
    plus c_e is on the diagonal rf-lh, so the MPC can keep its ZMP inside the three feet only by accelerating the
    CoM forward; landing at 0.25 m/s (0.22 / 0.3 s) the plan peaked at 0.57 / 0.44 m/s (graph 0.49 / 0.57, the robot
    tipped forward). Landed within about an MPC step it stays below what the plan asks after a front touchdown
    walking (0.38-0.45 m/s headless)."""
    planner, references = _replanned_from(monkeypatch, play)
    feet = HELD_UP_AHEAD[play][0]
    swings = _swings(references)
    assert [leg for leg, _, _ in swings[:2]] == ["lf", "rh"]
    height = feet["lf"][2] - feet["rh"][2]
    assert swings[0][2] == pytest.approx(height / TIPPING_LANDING_SPEED_MPS, abs=0.011)
    lf_down = next(r for r in references if r.in_contact["lf"])
    np.testing.assert_allclose(lf_down.foot_position_m["lf"][:2], feet["lf"][:2], atol=1e-6)  # straight down
    speeds = [float(np.linalg.norm(r.com_velocity_mps[:2])) for r in references if r.stamp_s < 2.5]
    assert max(speeds) < 0.35, max(speeds)
    assert planner.last_solve_stats is not None and planner.last_solve_stats.failures_total == 0


@pytest.mark.parametrize("case", ["CoM inside", "lf behind rf"])
def test_a_foot_in_the_air_lands_at_the_usual_speed_unless_ahead_over_a_tipping_com(
    case: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same stance with the CoM plus c_e at the centre of rf lh rh (well inside what the MPC admits over them),
    or with lf 0.1 m behind rf: lf lands at LANDING_SPEED_MPS, not faster (every landing at 0.6 m/s made a planner
    reset 0.4 s into an rf swing, behind lf, fall 4.9 s later, headless)."""
    play = "d74-4 (fell 23.2 s)"
    feet, com_xy, pelvis_xy, offset_xy = HELD_UP_AHEAD[play]
    if case == "CoM inside":
        centre = np.mean([feet[leg][:2] for leg in ("rf", "lh", "rh")], axis=0) - np.array(offset_xy)
        com_xy = (float(centre[0]), float(centre[1]))
    else:
        lf = feet["lf"]
        feet = {**feet, "lf": (feet["rf"][0] - 0.1, lf[1], lf[2])}
    monkeypatch.setitem(HELD_UP_AHEAD, play, (feet, com_xy, pelvis_xy, offset_xy))
    _, references = _replanned_from(monkeypatch, play, com_xy)
    height = feet["lf"][2] - feet["rh"][2]
    assert _swings(references)[0][2] == pytest.approx(height / LANDING_SPEED_MPS, abs=0.011)


# The stance of the third: the graph play of the respawn test that fell with that fix (2026-12-18 play 3, 26.85 s),
# re-planned at 21.1 s with lf held 6.4 cm up ahead of rf; feet, CoM x y, estimated pelvis x y, c_e (of 21.09 s) [m].
# Then the driver's cmd_vel did not come from 22.1 to 22.96 s (stale from 22.6 s) in the four-feet phase before rf's
# lift-off (23.22 s): the plans from 22.7 s settled the CoM, those from 23.0 s planned the lift-off on schedule, it was
# refused when due (less than a contact phase of walking plans), rf lifted at 23.8 s with the CoM inside the band the
# plan may not leave, and the plan threw it across at 0.79 m/s after rf's touchdown
SHORT_LF_STANCE = ({"lf": (1.075, 0.377, 0.066), "rf": (1.009, -0.290, 0.002), "lh": (0.440, 0.397, 0.002),
                    "rh": (0.292, -0.308, 0.002)}, (0.639, 0.015), (0.444, 0.003), (0.0724, -0.0015))
REPLANNED_S, NO_COMMAND_S = 21.1, (22.1, 22.96)


def test_walking_again_after_a_stale_command_in_a_four_feet_phase_starts_its_contact_phase_over(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Re-planned from that stance with the command stale as there: once the command is back, rf lifts a whole
    contact phase after the first walking plan (23.0 s), the lift-off every plan from then on planned; the plans ask
    no throw of the CoM meanwhile. Before: those plans planned rf's lift-off at 23.22 s and accelerated the CoM at
    1.4 m/s^2 towards its triangle, the lift-off was refused and rf lifted at 23.8 s."""
    cfg = default_config()
    feet_m, com_xy, pelvis_xy, offset_xy = SHORT_LF_STANCE
    feet = {leg: np.array(p) for leg, p in feet_m.items()}
    com = np.array([*com_xy, cfg.com_height_m + feet["rh"][2]])
    planner = ComPlanner(cfg, ROBOT, Terrain())
    monkeypatch.setattr(planner._kinematics, "initial_stance", lambda joints, pelvis: (
        {leg: p.copy() for leg, p in feet.items()}, com.copy()))
    # a landed foot is read back where the plan put it (the log has no joints)
    monkeypatch.setattr(planner._kinematics, "foot_positions", lambda pelvis, joints: {
        leg: planner._footholds[leg].copy() for leg in LEG_KEYS})
    pelvis_from_com = np.array([pelvis_xy[0] - com_xy[0], pelvis_xy[1] - com_xy[1], 0.07])
    monkeypatch.setattr(planner._kinematics, "pelvis_from_com_in_pelvis_frame", lambda joints: pelvis_from_com.copy())
    pose = np.array([*pelvis_xy, ROBOT.q_standing[2], 0.0, 0.0, 0.0, 1.0])
    offset = np.array(offset_xy)
    references = []
    for i in range(round(4.0 / DT)):
        t = REPLANNED_S + i * DT
        heard_s = NO_COMMAND_S[0] if NO_COMMAND_S[0] <= t < NO_COMMAND_S[1] else t
        references.append(planner.step(t, VelocityCommand(heard_s, 0.05, 0.0, 0.0), offset, None,
                                       pose if i == 0 else None))
    swings = _swings(references)
    assert [leg for leg, _, _ in swings[:3]] == ["lf", "rh", "rf"]
    assert NO_COMMAND_S[0] + COMMAND_TIMEOUT_S < swings[1][2] < NO_COMMAND_S[1]  # rh landed with the command stale
    assert swings[2][1] == pytest.approx(23.0 + cfg.t_contact_s)  # 23.8 before
    before_liftoff = [r for r in references if NO_COMMAND_S[1] <= r.stamp_s < swings[2][1]]
    assert max(float(np.linalg.norm(r.com_acceleration_mps2[:2])) for r in before_liftoff) < 1.0  # 1.4 before
    assert planner.last_solve_stats is not None and planner.last_solve_stats.failures_total == 0


def _walk_with_joints(planner: ComPlanner, start_s: float, end_s: float, joints: np.ndarray) -> list[PlannerReference]:
    return [planner.step(i * DT, None, None, joints) for i in range(round(start_s / DT), round(end_s / DT))]


def test_a_restarted_planner_starts_where_the_estimate_has_the_robot() -> None:
    """Reset mid-walk (a restart in a running graph) with the estimator's pelvis 0.7 m ahead and turned 0.1 rad:
    the stance, the CoM and the gait frame start there (the estimator's world frame, the controller's too), not
    at the standing pose; a reset without an estimate starts at the standing pose."""
    standing = ComPlanner(default_config(), ROBOT, Terrain()).step(0.0, None, None, None)
    pelvis = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, 0.1), ROBOT.q_standing[:3] + np.array([0.7, 0.05, 0.0]))
    world_T_standing = pin.XYZQUATToSE3(ROBOT.q_standing[:7])
    moved = pelvis * world_T_standing.inverse()
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    _walk(planner, 0.0, 3.0, _forward(0.05))
    planner.reset()
    reference = planner.step(3.0, None, None, None, pin.SE3ToXYZQUAT(pelvis))
    for leg in LEG_KEYS:
        np.testing.assert_allclose(reference.foot_position_m[leg], moved.act(standing.foot_position_m[leg]), atol=1e-9)
    np.testing.assert_allclose(reference.com_position_m[:2], moved.act(standing.com_position_m)[:2], atol=1e-6)
    assert yaw_rad(reference.pelvis_orientation_xyzw) == pytest.approx(0.1, abs=1e-6)
    frame = planner._frame  # on the stance, not on the pelvis: walking, the two are apart
    assert frame.yaw_rad == pytest.approx(0.1, abs=1e-9)
    residual = np.mean([reference.foot_position_m[leg][:2] - frame.point(default_config().nominal_foot_xy_m(leg))
                        for leg in LEG_KEYS], axis=0)
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)
    planner.reset()
    again = planner.step(3.01, None, None, None)
    for leg in LEG_KEYS:
        np.testing.assert_allclose(again.foot_position_m[leg], standing.foot_position_m[leg], atol=1e-9)


def test_a_planner_restarted_on_a_pelvis_estimate_that_is_low_swings_its_feet_as_high_as_ever() -> None:
    """Restarted mid-walk with the estimated pelvis 2 cm below the true one (a restarted estimator, before its fix,
    counted a swinging foot as on the ground): the stance is levelled there, 2 cm under the flat ground the planner
    knows; each swing's apex stays step_height_m above its end points (every swing was 0.39 m high)."""
    config = default_config()
    pelvis = ROBOT.q_standing[:7].copy()
    pelvis[:3] += np.array([0.4, 0.0, -0.02])
    planner = ComPlanner(config, ROBOT, Terrain())
    _walk(planner, 0.0, 3.0, _forward(0.05))
    planner.reset()
    planner.step(3.0, None, None, None, pelvis)
    references = _walk(planner, 3.01, 9.0, _forward(0.05, from_s=3.0))
    assert len(_swings(references)) >= 3
    highest = max(float(reference.foot_position_m[leg][2]) for reference in references for leg in LEG_KEYS)
    assert highest == pytest.approx(config.step_height_m, abs=0.021)


def test_a_planner_restarted_mid_walk_steps_first_the_foot_left_farthest_behind(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Mid-walk the feet are not at the standing footprint: the crawl goes on with the foot that stepped longest
    ago (farthest behind its nominal place), not with the first leg of the order."""
    planner = ComPlanner(default_config(), ROBOT, Terrain())
    pose = np.array([*ROBOT.q_standing[:3], 0.0, 0.0, 0.0, 1.0])
    planner.step(0.0, None, None, None, pose)
    assert planner._trailing_leg(CRAWL_ORDER, 1.0) == "lf"  # the standing footprint: a tie, lf first as at the start
    assert planner._trailing_leg(BACKWARD_CRAWL_ORDER, -1.0) == "lh"  # backwards: that order's first
    planner._footholds["rf"][0] -= 0.06
    planner._footholds["lh"][0] -= 0.03
    assert planner._trailing_leg(CRAWL_ORDER, 1.0) == "rf"
    assert planner._trailing_leg(BACKWARD_CRAWL_ORDER, -1.0) == "rh"  # farthest ahead: rh and lf tie, rh first
    monkeypatch.setattr(ComPlanner, "_trailing_leg", lambda self, order, direction: "rh")
    planner.reset()
    references = [planner.step(0.01, None, None, None, pose)]
    references += _walk(planner, 0.02, 4.0, _forward(0.05, from_s=0.02))
    assert _swings(references)[0][0] == "rh"
    # after one four-feet contact phase, as walking from standing (a longer settling made the first strides lunge)
    t_contact_s = default_config().t_contact_s
    assert 0.01 + t_contact_s - 1e-9 <= _swings(references)[0][1] <= 0.11 + t_contact_s + 1e-9  # walks from 0.11 s


def _step_m(by_time: dict[int, PlannerReference], leg: str, liftoff_s: float, touchdown_s: float) -> np.ndarray:
    """(3,) where `leg` landed minus where it lifted off."""
    landed, lifted = by_time[round(touchdown_s / DT)], by_time[round(liftoff_s / DT) - 1]
    return landed.foot_position_m[leg] - lifted.foot_position_m[leg]


def _backward(speed_mps: float, from_s: float = 1.0):  # type: ignore[no-untyped-def]
    return lambda t: VelocityCommand(t, -speed_mps, 0.0, 0.0) if t >= from_s else None


@pytest.mark.parametrize("backward_crawl", [True, False])
def test_walking_backwards_uses_the_mirrored_crawl_order(backward_crawl: bool) -> None:
    """Backwards the front leg of a side lifts just before its hind leg (LH RF RH LF), unless configured off. From
    standing the first to step is the foot farthest from its place (backward_front_foot_shift_m: a front foot)."""
    cfg = _config(backward_crawl=backward_crawl)
    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 14.0, _backward(0.05))
    swings = _swings(references)
    order = BACKWARD_CRAWL_ORDER if backward_crawl else CRAWL_ORDER
    first = order.index(swings[0][0])
    assert swings[0][0] in ("lf", "rf")
    assert [leg for leg, _, _ in swings[:8]] == (list(order) * 3)[first:first + 8]
    by_time = {round(r.stamp_s / DT): r for r in references}
    for leg, liftoff, touchdown in swings:
        step = _step_m(by_time, leg, liftoff, touchdown)
        assert step[0] < 0.0, (leg, liftoff, step)


def test_a_reversed_command_retraces_the_crawl() -> None:
    """Forward, then backward without stopping: the foot that stepped last steps back first, then the backward order;
    every step after the reversal goes back and none is much longer than the stride (the foot swinging at the
    reversal, if it waited its turn in the backward order, would step twice the stride back: 0.60 m, measured)."""
    cfg = default_config()

    def command(t: float) -> VelocityCommand:
        return VelocityCommand(t, 0.05 if t < 13.0 else -0.05, 0.0, 0.0)

    references = _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 24.0, command)
    by_time = {round(r.stamp_s / DT): r for r in references}
    swings = _swings(references)
    before = [leg for leg, liftoff, _ in swings if liftoff < 13.0]
    after = [(leg, liftoff, touchdown) for leg, liftoff, touchdown in swings if liftoff > 13.0]
    assert before == list(CRAWL_ORDER * 3)[: len(before)]
    assert after[0][0] == before[-1]
    start = BACKWARD_CRAWL_ORDER.index(after[0][0])
    assert [leg for leg, _, _ in after] == list((BACKWARD_CRAWL_ORDER[start:] + BACKWARD_CRAWL_ORDER[:start]) * 2)[
        : len(after)]
    assert len(after) >= 6
    for leg, liftoff, touchdown in after:
        step = _step_m(by_time, leg, liftoff, touchdown)
        assert -1.3 * cfg.max_step_length_m < step[0] < 0.0, (leg, liftoff, step)


def test_a_crawl_order_is_the_four_legs_once_each() -> None:
    with pytest.raises(InputError, match="order"):
        GaitState(order=("lf", "lf", "rf", "lh"))
    with pytest.raises(InputError, match="order"):
        GaitState(next_leg_index=4)
    with pytest.raises(InputError, match="last_leg"):
        GaitState(last_leg="xx")


def test_walking_backwards_from_standing_with_the_ramp_asks_for_no_catch_up_step() -> None:
    """With the frame at the command at once, the legs that lift last in the first cycle step 0.35 and 0.43 m against
    the 0.30 m stride; with backward_ramp_s one crawl cycle, none is longer than the stride. The frame goes as far as
    the ramp's integral. (The front feet at their forward offset: backward_front_foot_shift_m moves them further.)"""
    cfg = _config(backward_ramp_s=6.0, backward_front_foot_shift_m=0.0)
    for ramp_s, longest_m in ((0.0, 0.425), (6.0, cfg.max_step_length_m)):
        planner = ComPlanner(dataclasses.replace(cfg, backward_ramp_s=ramp_s), ROBOT, Terrain())
        references = _walk(planner, 0.0, 20.0, _backward(0.05))
        by_time = {round(r.stamp_s / DT): r for r in references}
        steps = [-_step_m(by_time, leg, liftoff, touchdown)[0] for leg, liftoff, touchdown in _swings(references)]
        assert len(steps) >= 10 and min(steps) > 0.0
        assert max(steps) == pytest.approx(longest_m, abs=0.005), (ramp_s, steps)


@pytest.mark.parametrize(("blend", "largest_jump_m"), [(0.0, (0.14, 0.2)), (1.0, (0.0, 0.09))])
def test_walking_backwards_the_contact_zmp_reference_moves_across_the_four_feet_phase(
    blend: float, largest_jump_m: tuple[float, float]
) -> None:
    """Backwards, eq. (4)'s ZMP reference in a four-feet phase is blended with the line from the centre of the three
    feet of the swing before to that of the swing after: at 1 it moves across the phase in steps of the 0.1 s MPC
    step (the paper's stance centre jumps by half a triangle, 0.16 m, at each touchdown and lift-off of a crossing);
    three-feet steps keep the stance centre, and walking forward it is the paper's whatever the blend."""
    cfg = _config(backward_contact_zmp_blend=blend)
    jumps: list[float] = []
    checked = {"three": 0, "forward": 0}

    def command(t: float) -> VelocityCommand:
        return VelocityCommand(t, 0.05 if t >= 14.0 else -0.05, 0.0, 0.0)

    def record(t: float, planner: ComPlanner, _: PlannerReference) -> None:
        problem = planner.last_problem[0] if planner.last_problem is not None else None
        if problem is None or abs(t / 0.1 - round(t / 0.1)) > 1e-6 or t < 8.0:
            return
        centre = problem.stance_centre_xy_m
        if command(t).vx_mps > 0.0:
            np.testing.assert_array_equal(problem.zmp_reference_xy_m, centre)
            checked["forward"] += 1
            return
        three = ~problem.stance.all(axis=1)
        np.testing.assert_allclose(problem.zmp_reference_xy_m[three], centre[three], atol=1e-12)
        checked["three"] += int(three.sum())
        jumps.extend(np.linalg.norm(np.diff(problem.zmp_reference_xy_m, axis=0), axis=1))

    _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 18.0, command, np.array([0.08, 0.0]), record)
    assert min(checked.values()) > 20, checked
    assert largest_jump_m[0] <= max(jumps) <= largest_jump_m[1], max(jumps)


@pytest.mark.parametrize(("shift_m", "reached"), [(0.0, False), (None, True)])
def test_walking_backwards_the_front_foot_is_within_reach_until_its_lift_off(
    shift_m: float | None, reached: bool
) -> None:
    """Backwards, a front foot's stance ends furthest ahead of the pelvis, in the four-feet phase in which it must push
    the CoM across the diagonal before it lifts. At the nominal offset with a payload 8 cm ahead it is out of the
    leg's reach from the planned pelvis from 0.25 s before its lift-off on (0.62-0.67 m ahead; in closed loop the
    robot stood on the diagonal); with the front feet backward_front_foot_shift_m (the default) further back the
    knee is still bent by >= 0.3 rad 0.1 s before the lift-off (0.58 m ahead)."""
    cfg = default_config() if shift_m is None else _config(backward_front_foot_shift_m=shift_m)
    reach = LegReach(ROBOT)
    bends: list[float] = []

    def record(t: float, planner: ComPlanner, reference: PlannerReference) -> None:
        gait = planner._gait
        liftoff_s = gait.next_liftoff_s(cfg.t_swing_s, cfg.t_contact_s)
        if t < 8.0 or gait.swing is not None or liftoff_s is None or gait.next_leg[1] != "f":
            return
        if abs(t - (liftoff_s - 0.1)) > 0.5 * DT:  # the crossing's end
            return
        pelvis = pin.XYZQUATToSE3(np.concatenate([reference.pelvis_position_m, reference.pelvis_orientation_xyzw]))
        bends.append(reach.knee_bend_rad(gait.next_leg, pelvis, reference.foot_position_m[gait.next_leg]))

    _walk(ComPlanner(cfg, ROBOT, Terrain()), 0.0, 24.0, _backward(0.05), np.array([0.08, 0.0]), record)
    assert len(bends) >= 4, bends
    assert (min(bends) >= 0.3) == reached, bends


def _front_touchdown_reach_m(references: list[PlannerReference], after_s: float) -> list[float]:
    """Per front touchdown after `after_s`: the landed foot's distance ahead of the reference pelvis then [m]."""
    by_stamp = {round(reference.stamp_s / DT): reference for reference in references}
    reach = []
    for leg, _, touchdown_s in _swings(references):
        if leg[1] == "f" and touchdown_s > after_s:
            reference = by_stamp[round(touchdown_s / DT)]
            reach.append(float(reference.foot_position_m[leg][0] - reference.pelvis_position_m[0]))
    return reach


@pytest.mark.parametrize("reach_m", [0.0, FRONT_REACH_M])
def test_a_front_foothold_is_within_the_reach_of_the_planned_pelvis_at_touchdown(reach_m: float) -> None:
    """At 0.1 m/s (t_s 0.6 / t_c 0.3 s, step cap 0.36 m) with a payload 8.7 cm ahead (reactive), the plan's pelvis
    stands far back from each front foothold at its touchdown, beyond the bent front leg's reach (closed loop: the foot
    landed 0.13 s late and the robot stood on the other diagonal). front_reach_ahead_m moves the gamma term's pelvis
    target forward late in the front swings: the planned pelvis is then within FRONT_REACH_PLANNED_M of every front
    foothold at touchdown, counted per touchdown, and the MPC still solves every time."""
    cfg = _config(front_reach_ahead_m=reach_m, t_swing_s=0.6, t_contact_s=0.3, max_step_length_m=0.36)
    planner = ComPlanner(cfg, ROBOT, Terrain())
    references = _walk(planner, 0.0, 20.0, _forward(0.1), np.array([0.087, 0.0]))
    reach = _front_touchdown_reach_m(references, after_s=6.0)
    assert len(reach) >= 8, reach
    assert (max(reach) <= FRONT_REACH_PLANNED_M) == (reach_m > 0.0), reach
    assert planner.last_front_reach_m == pytest.approx(reach[-1], abs=0.02)  # predicted at the lift-off
    assert (planner.front_touchdowns_pelvis_raised >= len(reach)) == (reach_m > 0.0)
    assert planner.last_solve_stats is not None and planner.last_solve_stats.failures_total == 0

