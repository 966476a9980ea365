"""proxsuite dense QP: allocated once per problem size, updated in place, warm-started when given a guess."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import proxsuite

from centauro_payload_walk.planner.mpc_qp import QpData

_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


@dataclass(frozen=True)
class QpGuess:
    """Primal x (n,), equality duals y (n_eq,), inequality duals z (n_in,) to start from."""

    x: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class QpResult:
    x: np.ndarray = field(repr=False)  # (n,)
    y: np.ndarray = field(repr=False)  # (n_eq,)
    z: np.ndarray = field(repr=False)  # (n_in,)
    solved: bool  # converged to the tolerances with finite values
    status: str  # proxsuite's QPSolverOutput name
    iterations: int
    solve_time_s: float  # wall time of update + solve
    warm_start_used: bool
    primal_residual: float


class DenseQpSolver:
    """One proxsuite.proxqp.dense.QP per (n, n_eq, n_in); a size change re-allocates (and cold-starts)."""

    def __init__(self, eps_abs: float = 1e-9, max_iter: int = 1000) -> None:
        self.eps_abs = eps_abs
        self.max_iter = max_iter
        self._qp: proxsuite.proxqp.dense.QP | None = None
        self._size: tuple[int, int, int] | None = None
        self._hessian: np.ndarray | None = None
        self.allocations = 0

    def solve(self, data: QpData, guess: QpGuess | None = None) -> QpResult:
        started = time.perf_counter()
        size = data.size
        if self._qp is None or size != self._size:
            self._allocate(data)
            guess = None  # a guess for another size is meaningless
        else:
            assert self._qp is not None
            hessian = None if data.H is self._hessian else data.H  # H only changes with gains or sizes
            self._qp.update(H=hessian, g=data.g, A=data.A, b=data.b, C=data.C, l=data.lower, u=data.upper)
            self._hessian = data.H
        qp = self._qp
        assert qp is not None
        warm = guess is not None and _guess_fits(guess, size)
        if warm:
            assert guess is not None
            qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
            qp.solve(guess.x, guess.y, guess.z)
        else:
            qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            qp.solve()
        elapsed = time.perf_counter() - started
        results = qp.results
        x, y, z = results.x.copy(), results.y.copy(), results.z.copy()
        finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z)))
        status = results.info.status
        return QpResult(
            x=x,
            y=y,
            z=z,
            solved=finite and status == _SOLVED,
            status=status.name,
            iterations=int(results.info.iter),
            solve_time_s=elapsed,
            warm_start_used=warm,
            primal_residual=float(results.info.pri_res),
        )

    def _allocate(self, data: QpData) -> None:
        n, n_eq, n_in = data.size
        qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.verbose = False
        qp.init(data.H, data.g, data.A, data.b, data.C, data.lower, data.upper)
        self._qp, self._size, self._hessian = qp, data.size, data.H
        self.allocations += 1


def _guess_fits(guess: QpGuess, size: tuple[int, int, int]) -> bool:
    return (guess.x.shape, guess.y.shape, guess.z.shape) == ((size[0],), (size[1],), (size[2],)) and bool(
        np.all(np.isfinite(guess.x)) and np.all(np.isfinite(guess.y)) and np.all(np.isfinite(guess.z))
    )
