"""The MPC QP of paper eqs. (1)-(6): built matrices, proxsuite solution vs an independent solver, gain effects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import sparse

from centauro_payload_walk.planner.mpc_qp import MpcProblem, MpcQp
from centauro_payload_walk.planner.prediction import jerk_prediction
from centauro_payload_walk.qp_solver import DenseQpSolver
from centauro_payload_walk.robot_model import GRAVITY_MPS2, LEG_KEYS, STANDING_FOOT_XY_M

OMEGA = math.sqrt(GRAVITY_MPS2 / 0.735)
FEET_XY = np.array([STANDING_FOOT_XY_M[leg] for leg in LEG_KEYS])  # (4, 2)


def _random_problem(rng: np.random.Generator, n: int) -> MpcProblem:
    """A crawl-like instance: feet near the standing stance, one swing leg in some steps, random state/offsets."""
    stance = np.ones((n, 4), dtype=bool)
    k = int(rng.integers(0, n))
    while k < n:
        length = int(rng.integers(2, 8))
        stance[k : k + length, int(rng.integers(0, 4))] = False
        k += length + int(rng.integers(1, 6))
    feet = FEET_XY[None] + rng.normal(scale=0.04, size=(n, 4, 2)) + np.linspace(0, 0.3, n)[:, None, None] * [1, 0]
    initial = np.zeros((3, 2))
    initial[0] = FEET_XY.mean(axis=0) + rng.normal(scale=0.03, size=2)
    initial[1:] = rng.normal(scale=0.05, size=(2, 2))
    return MpcProblem(
        initial_state=initial,
        com_offset_xy_m=rng.uniform(-0.1, 0.1, size=2),
        com_to_pelvis_xy_m=np.array([-0.126, 0.0]) + rng.normal(scale=0.02, size=2),
        stance=stance,
        footholds_xy_m=feet,
        all_feet_centre_xy_m=feet.mean(axis=1),
    )


def _objective(qp, x: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    return float(0.5 * x @ qp.H @ x + qp.g @ x)


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")  # osqp about its own defaults
def test_qp_matches_an_independent_solver_on_random_instances() -> None:
    qpsolvers = pytest.importorskip("qpsolvers")
    rng = np.random.default_rng(7)
    solver = DenseQpSolver()
    for trial in range(12):
        n = int(rng.choice([5, 10, 20]))
        alpha = 10.0 ** rng.uniform(-6, -2)
        beta, gamma = 10.0 ** rng.uniform(-1, 1), float(rng.choice([0.0, 10.0 ** rng.uniform(-1, 1)]))
        w_min = rng.uniform(0.0, 0.2)
        w_max = rng.uniform(0.6, 1.0)
        builder = MpcQp(jerk_prediction(n, 0.1, OMEGA), alpha, beta, gamma, w_min, w_max)
        problem = _random_problem(rng, n)
        qp = builder.build(problem)
        ours = solver.solve(qp)
        assert ours.solved, ours.status
        # OSQP sees the weight bounds as variable bounds (jerks unbounded), not through C
        lower = np.r_[np.full(2 * n, -np.inf), qp.lower]
        upper = np.r_[np.full(2 * n, np.inf), qp.upper]
        reference = qpsolvers.solve_qp(
            sparse.csc_matrix(qp.H), qp.g, A=sparse.csc_matrix(qp.A), b=qp.b, lb=lower, ub=upper, solver="osqp",
            eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=200000,
        )
        assert reference is not None, f"OSQP failed on trial {trial}"
        mine, theirs = builder.solution(problem, ours.x), builder.solution(problem, reference)
        scale = max(1.0, float(np.abs(theirs.jerk_mps3).max()))
        np.testing.assert_allclose(mine.jerk_mps3, theirs.jerk_mps3, atol=1e-5 * scale)
        np.testing.assert_allclose(mine.zmp_xy_m, theirs.zmp_xy_m, atol=1e-5)
        np.testing.assert_allclose(mine.com_xy_m, theirs.com_xy_m, atol=1e-5)
        assert _objective(qp, ours.x) == pytest.approx(_objective(qp, reference), abs=1e-5)
        # both satisfy eq. (5) (the weights need not be unique: the cost does not contain them)
        for x in (ours.x, reference):
            assert np.abs(qp.A @ x - qp.b).max() < 1e-6
            assert np.all(x[2 * n :] >= qp.lower - 1e-6) and np.all(x[2 * n :] <= qp.upper + 1e-6)


def test_equalities_are_the_vertex_constraint_of_the_zmp() -> None:
    rng = np.random.default_rng(1)
    n = 10
    builder = MpcQp(jerk_prediction(n, 0.1, OMEGA), 1e-6, 1.0, 1.0, 0.1, 0.8)
    problem = _random_problem(rng, n)
    qp = builder.build(problem)
    x = rng.normal(size=builder.n_variables)
    solution = builder.solution(problem, x)
    residual = qp.A @ x - qp.b  # rows per step: x, y of sum s w p - z, then sum s w - 1
    weights = solution.vertex_weights * problem.stance
    np.testing.assert_allclose(residual[0::3], np.einsum("ki,ki->k", weights, problem.footholds_xy_m[:, :, 0])
                               - solution.zmp_xy_m[:, 0], atol=1e-9)
    np.testing.assert_allclose(residual[1::3], np.einsum("ki,ki->k", weights, problem.footholds_xy_m[:, :, 1])
                               - solution.zmp_xy_m[:, 1], atol=1e-9)
    np.testing.assert_allclose(residual[2::3], weights.sum(axis=1) - 1.0, atol=1e-12)


def _walking_problem(n: int = 20) -> MpcProblem:
    """Stand still with LF swinging over steps 3..12 and the CoM offset of a front payload."""
    stance = np.ones((n, 4), dtype=bool)
    stance[3:13, 0] = False
    feet = np.tile(FEET_XY, (n, 1, 1))
    initial = np.zeros((3, 2))
    initial[0] = FEET_XY.mean(axis=0)
    return MpcProblem(
        initial_state=initial,
        com_offset_xy_m=np.array([0.10, 0.0]),
        com_to_pelvis_xy_m=np.array([-0.126, 0.0]),
        stance=stance,
        footholds_xy_m=feet,
        all_feet_centre_xy_m=feet.mean(axis=1),
    )


def test_pelvis_distance_to_the_all_feet_centre_decreases_as_gamma_grows() -> None:
    problem = _walking_problem()
    solver = DenseQpSolver()
    distances = []
    for gamma in (0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0):
        builder = MpcQp(jerk_prediction(20, 0.1, OMEGA), 1e-6, 1.0, gamma, 0.1, 0.8)
        result = solver.solve(builder.build(problem))
        assert result.solved
        com = builder.solution(problem, result.x).com_xy_m
        pelvis = com + problem.com_to_pelvis_xy_m
        distances.append(float(np.linalg.norm(pelvis - problem.all_feet_centre_xy_m, axis=1).mean()))
    assert np.all(np.diff(distances) < 0.0), distances
    assert distances[0] > 1.5 * distances[-1], distances  # the vertex constraint limits how far it can go
