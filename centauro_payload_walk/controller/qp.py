"""Least-squares task QPs of the whole-body controller: building (from task terms) and solving (proxsuite).

Each level of eq. (10) is  min_dq  sum_i w_i |J_i dq - x_dot_i|^2 + lambda |dq|^2
                           s.t.    A dq = b,  lower <= dq <= upper,
i.e. H = sum_i w_i J_i^T J_i + lambda I and g = -sum_i w_i J_i^T x_dot_i (the common factor 2 dropped).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from proxsuite import proxqp

from centauro_payload_walk.controller.tasks import TaskTerm
from centauro_payload_walk.errors import SolverError


@dataclass(frozen=True)
class QpProblem:
    """One level's QP over n variables with n_eq equality rows and box bounds."""

    hessian: np.ndarray = field(repr=False)  # (n, n)
    gradient: np.ndarray = field(repr=False)  # (n,)
    eq_matrix: np.ndarray = field(repr=False)  # (n_eq, n)
    eq_vector: np.ndarray = field(repr=False)  # (n_eq,)
    lower: np.ndarray = field(repr=False)  # (n,) may hold -inf
    upper: np.ndarray = field(repr=False)  # (n,) may hold +inf

    def __post_init__(self) -> None:
        n = self.gradient.shape[0]
        if self.hessian.shape != (n, n) or self.lower.shape != (n,) or self.upper.shape != (n,):
            raise SolverError("inconsistent QP dimensions", "NOT_BUILT", self.as_dict())
        if self.eq_matrix.shape != (self.eq_vector.shape[0], n):
            raise SolverError("equality matrix does not match its vector", "NOT_BUILT", self.as_dict())
        if np.any(self.lower > self.upper):
            raise SolverError("lower bound above upper bound", "NOT_BUILT", self.as_dict())

    @property
    def n_variables(self) -> int:
        return int(self.gradient.shape[0])

    @property
    def n_equalities(self) -> int:
        return int(self.eq_vector.shape[0])

    def as_dict(self) -> dict[str, np.ndarray]:
        return {
            "H": self.hessian, "g": self.gradient, "A": self.eq_matrix, "b": self.eq_vector,
            "lower": self.lower, "upper": self.upper,
        }  # fmt: skip


def build_problem(
    terms: Sequence[TaskTerm],
    columns: np.ndarray,
    damping: float,
    lower: np.ndarray,
    upper: np.ndarray,
    eq_matrix: np.ndarray | None = None,
    eq_vector: np.ndarray | None = None,
) -> QpProblem:
    """The level's QP over the velocity entries `columns` (indices into nv) of the task Jacobians."""
    n = len(columns)
    # one stacked least-squares system sqrt(w) [J; ...] dq ~ sqrt(w) [x_dot; ...]: a single product for H and g
    rows, targets = [np.zeros((0, len(columns)))], [np.zeros(0)]
    for term in terms:
        if term.weight > 0.0:
            rows.append(np.sqrt(term.weight) * term.jacobian[:, columns])
            targets.append(np.sqrt(term.weight) * term.velocity)
    stacked, target = np.vstack(rows), np.concatenate(targets)
    hessian = stacked.T @ stacked
    hessian[np.diag_indices(n)] += damping
    gradient = -(stacked.T @ target)
    if eq_matrix is None or eq_vector is None:
        eq_matrix, eq_vector = np.zeros((0, n)), np.zeros(0)
    return QpProblem(hessian, gradient, eq_matrix, eq_vector, lower, upper)


@dataclass(frozen=True)
class QpSolution:
    x: np.ndarray = field(repr=False)  # (n,)
    status: str  # "solved" or proxsuite's status name
    iterations: int
    solve_time_s: float

    @property
    def solved(self) -> bool:
        return self.status == "solved"


class DenseQpSolver:
    """A proxsuite dense QP allocated once for (n, n_eq) with box bounds, warm-started from the last solution.

    `eps_abs` bounds the residual of the equalities, which carry the hierarchy (J_1 dq_2 = J_1 dq_1*).
    """

    def __init__(self, n_variables: int, n_equalities: int, eps_abs: float = 1e-10, max_iter: int = 1000) -> None:
        self.n_variables = n_variables
        self.n_equalities = n_equalities
        self._qp = proxqp.dense.QP(n_variables, n_equalities, 0, True)
        self._qp.settings.eps_abs = eps_abs
        self._qp.settings.eps_rel = 0.0
        self._qp.settings.max_iter = max_iter
        self._initialised = False

    def reset(self) -> None:
        """Forget the warm start (e.g. after the controller is reset)."""
        self._initialised = False

    def solve(self, problem: QpProblem) -> QpSolution:
        if (problem.n_variables, problem.n_equalities) != (self.n_variables, self.n_equalities):
            raise SolverError(
                f"problem is ({problem.n_variables}, {problem.n_equalities}), solver was allocated for "
                f"({self.n_variables}, {self.n_equalities})",
                "NOT_RUN",
                problem.as_dict(),
            )
        start = time.perf_counter()
        A = problem.eq_matrix if self.n_equalities else None
        b = problem.eq_vector if self.n_equalities else None
        if self._initialised:
            self._qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qp.update(problem.hessian, problem.gradient, A, b, None, None, None, problem.lower, problem.upper)
        else:
            self._qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            self._qp.init(problem.hessian, problem.gradient, A, b, None, None, None, problem.lower, problem.upper)
        self._qp.solve()
        info = self._qp.results.info
        solved = info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        x = np.array(self._qp.results.x, dtype=float)
        if solved and np.all(np.isfinite(x)):
            self._initialised = True
            status = "solved"
        else:
            self._initialised = False  # a failed run is no warm start
            status = "non-finite solution" if solved else info.status.name
        return QpSolution(x=x, status=status, iterations=int(info.iter), solve_time_s=time.perf_counter() - start)
