"""Least-squares task QPs of the whole-body controller: building them from task terms, and the solver they need.

Each level of eq. (10) is  min_dq  sum_i w_i |J_i dq - x_dot_i|^2 + lambda |dq|^2
                           s.t.    A dq = b,  lower <= dq <= upper,
i.e. H = sum_i w_i J_i^T J_i + lambda I and g = -sum_i w_i J_i^T x_dot_i (the common factor 2 dropped).
Solving is centauro_payload_walk.qp_solver's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from proxsuite import proxqp

from centauro_payload_walk.controller.tasks import TaskTerm
from centauro_payload_walk.qp_solver import DenseQpSolver, QpData, QpSettings, QpSize

# eps_abs bounds the residual of the equalities, which carry the hierarchy (J_1 dq_2 = J_1 dq_1*). Every tick
# starts from the last tick's solution; "solved" is the status the controller's diagnostics report.
LEVEL_QP_SETTINGS = QpSettings(
    eps_abs=1e-10,
    max_iter=1000,
    cold_start=proxqp.InitialGuess.NO_INITIAL_GUESS,
    warm_start_from_last=True,
    solved_status="solved",
)


def level_solver(n_variables: int, n_equalities: int) -> DenseQpSolver:
    """The solver of one level: box bounds on every variable, no other inequalities, allocated now."""
    return DenseQpSolver(LEVEL_QP_SETTINGS, QpSize(n_variables, n_equalities, 0, box_constraints=True))


def build_problem(
    terms: Sequence[TaskTerm],
    columns: np.ndarray,
    damping: float,
    lower: np.ndarray,
    upper: np.ndarray,
    eq_matrix: np.ndarray | None = None,
    eq_vector: np.ndarray | None = None,
) -> QpData:
    """The level's QP over the velocity entries `columns` (indices into nv) of the task Jacobians."""
    n = len(columns)
    # one stacked least-squares system sqrt(w) [J; ...] dq ~ sqrt(w) [x_dot; ...]: a single product for H and g;
    # the columns are taken once from the stack, not per task (the same numbers, in the same C layout)
    rows, targets = [], []
    for term in terms:
        if term.weight > 0.0:
            scale = np.sqrt(term.weight)
            rows.append(scale * term.jacobian)
            targets.append(scale * term.velocity)
    stacked = np.vstack(rows).take(columns, axis=1) if rows else np.zeros((0, n))
    target = np.concatenate(targets) if targets else np.zeros(0)
    hessian = stacked.T @ stacked
    hessian[np.diag_indices(n)] += damping
    gradient = -(stacked.T @ target)
    if eq_matrix is None or eq_vector is None:
        eq_matrix, eq_vector = np.zeros((0, n)), np.zeros(0)
    return QpData(
        H=hessian, g=gradient, A=eq_matrix, b=eq_vector, C=np.zeros((0, n)), lower=np.zeros(0), upper=np.zeros(0),
        box_lower=lower, box_upper=upper,
    )
