"""The shared proxsuite wrapper: warm-start semantics, re-allocation per size, refusals with the QP data."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from proxsuite import proxqp

from centauro_payload_walk.errors import SolverError
from centauro_payload_walk.qp_solver import DenseQpSolver, QpData, QpGuess, QpSettings, QpSize


def _box_qp(rng: np.random.Generator, n: int = 6) -> QpData:
    """A strictly convex QP with one equality, whose box bounds are active."""
    m = rng.normal(size=(n, n))
    return QpData(
        H=m @ m.T + np.eye(n), g=10.0 * rng.normal(size=n), A=np.ones((1, n)), b=np.array([0.5]),
        C=np.zeros((0, n)), lower=np.zeros(0), upper=np.zeros(0), box_lower=-np.ones(n), box_upper=np.ones(n),
    )


def _inequality_qp(n: int) -> QpData:
    """min |x - 2|^2 subject to sum x = 1 and 0 <= x <= 0.6 through C (the planner's form)."""
    return QpData(
        H=2.0 * np.eye(n), g=-4.0 * np.ones(n), A=np.ones((1, n)), b=np.ones(1), C=np.eye(n),
        lower=np.zeros(n), upper=np.full(n, 0.6),
    )


def test_warm_start_from_the_last_solution_until_a_failure_or_reset() -> None:
    rng = np.random.default_rng(3)
    settings = QpSettings(eps_abs=1e-10, cold_start=proxqp.InitialGuess.NO_INITIAL_GUESS, warm_start_from_last=True,
                          solved_status="solved")
    solver = DenseQpSolver(settings, QpSize(6, 1, 0, box_constraints=True))
    assert solver.n_equalities == 1  # known before the first solve
    qp = _box_qp(rng)
    first, second = solver.solve(qp), solver.solve(qp)
    assert first.solved and first.status == "solved" and not first.warm_start_used
    assert second.warm_start_used and second.iterations <= first.iterations
    np.testing.assert_allclose(second.x, first.x, atol=1e-8)
    assert np.any(np.isclose(np.abs(first.x), 1.0))  # the box is active
    failed = solver.solve(dataclasses.replace(qp, g=np.full(6, np.nan)))
    assert not failed.solved and failed.status != "solved"
    after_failure = solver.solve(qp)
    assert after_failure.solved and not after_failure.warm_start_used
    solver.reset()
    assert not solver.solve(qp).warm_start_used


def test_fixed_size_refuses_another_size_with_the_problem() -> None:
    solver = DenseQpSolver(size=QpSize(4, 1, 4))
    with pytest.raises(SolverError) as raised:
        solver.solve(_inequality_qp(5))
    assert raised.value.status == "NOT_RUN" and raised.value.problem["H"].shape == (5, 5)


def test_explicit_guess_is_used_only_when_it_fits_and_a_new_size_reallocates() -> None:
    solver = DenseQpSolver()
    assert solver.size is None
    cold = solver.solve(_inequality_qp(4))
    assert cold.solved and cold.status == "PROXQP_SOLVED" and not cold.warm_start_used
    np.testing.assert_allclose(cold.x, 0.25, atol=1e-7)
    warm = solver.solve(_inequality_qp(4), QpGuess(cold.x, cold.y, cold.z))
    assert warm.solved and warm.warm_start_used and warm.iterations <= cold.iterations
    assert not solver.solve(_inequality_qp(4), QpGuess(cold.x[:3], cold.y, cold.z)).warm_start_used
    assert not solver.solve(_inequality_qp(4), QpGuess(np.full(4, np.nan), cold.y, cold.z)).warm_start_used
    resized = solver.solve(_inequality_qp(2), QpGuess(cold.x, cold.y, cold.z))  # a guess for the old size
    assert resized.solved and not resized.warm_start_used and solver.allocations == 2
    np.testing.assert_allclose(resized.x, 0.5, atol=1e-7)
    assert solver.size == QpSize(2, 1, 2)


def test_inconsistent_data_is_refused_when_built() -> None:
    qp = _inequality_qp(3)
    with pytest.raises(SolverError, match="cross"):
        dataclasses.replace(qp, lower=np.ones(3), upper=np.zeros(3))
    with pytest.raises(SolverError, match="dimensions"):
        dataclasses.replace(qp, A=np.ones((1, 4)))
    with pytest.raises(SolverError, match="both sides"):
        dataclasses.replace(qp, box_lower=np.zeros(3))
