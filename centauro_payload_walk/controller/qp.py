"""Least-squares task QPs of the whole-body controller: building them from the stacked tasks, and their solver.

Each level of eq. (10) is  min_dq  sum_i w_i |J_i dq - x_dot_i|^2 + lambda |dq|^2
                           s.t.    A dq = b,  lower <= dq <= upper,
i.e. H = sum_i w_i J_i^T J_i + lambda I and g = -sum_i w_i J_i^T x_dot_i (the common factor 2 dropped).
Solving is centauro_payload_walk.qp_solver's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise

import numpy as np
from proxsuite import proxqp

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


class StackedLevel:
    """One level's least-squares system sqrt(w) [J; ...] dq ~ sqrt(w) [x_dot; ...], stacked in rows allocated once.

    Task i writes its (rows_i, nv) Jacobian into `jacobian_rows(i)`, then `weigh(i, weight, velocity)` scales those
    rows and sets its target; `problem` takes the QP's columns of the whole stack at once and gives H and g from a
    single product. A task of weight 0 keeps zero rows: the same H and g as leaving it out.
    """

    def __init__(self, row_counts: Sequence[int], nv: int, columns: np.ndarray) -> None:
        starts = [0, *np.cumsum(row_counts).tolist()]
        self._columns = np.asarray(columns)
        self._stack = np.zeros((starts[-1], nv))  # sqrt(w) J over nv, C order
        self._stacked = np.zeros((starts[-1], len(self._columns)))  # ... over the QP's columns
        self._target = np.zeros(starts[-1])  # sqrt(w) x_dot
        self._rows = [self._stack[a:b] for a, b in pairwise(starts)]
        self._targets = [self._target[a:b] for a, b in pairwise(starts)]

    def jacobian_rows(self, task: int) -> np.ndarray:
        """(rows, nv) view the task's Jacobian goes into (C-contiguous)."""
        return self._rows[task]

    def weigh(self, task: int, weight: float, velocity: np.ndarray) -> None:
        """Scale the task's Jacobian rows by sqrt(weight) and set its target sqrt(weight) * velocity."""
        scale = math.sqrt(weight) if weight > 0.0 else 0.0
        rows = self._rows[task]
        rows *= scale
        np.multiply(velocity, scale, out=self._targets[task])

    def problem(
        self,
        damping: float,
        lower: np.ndarray,
        upper: np.ndarray,
        eq_matrix: np.ndarray | None = None,
        eq_vector: np.ndarray | None = None,
    ) -> QpData:
        """The level's QP over the columns: H and g are new arrays (the solver tells a new H by identity)."""
        stacked = self._stack.take(self._columns, axis=1, out=self._stacked)
        n = len(self._columns)
        hessian = stacked.T @ stacked
        hessian[np.diag_indices(n)] += damping
        gradient = -(stacked.T @ self._target)
        if eq_matrix is None or eq_vector is None:
            eq_matrix, eq_vector = np.zeros((0, n)), np.zeros(0)
        return QpData(
            H=hessian, g=gradient, A=eq_matrix, b=eq_vector, C=np.zeros((0, n)), lower=np.zeros(0),
            upper=np.zeros(0), box_lower=lower, box_upper=upper,
        )
