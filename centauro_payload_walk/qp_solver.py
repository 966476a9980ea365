"""Dense QPs and their proxsuite solver, shared by the planner's MPC and the controller's task levels (solving only:
each side builds its own QpData).

A QpData is  min 1/2 x'Hx + g'x  s.t.  A x = b,  lower <= C x <= upper  and, optionally, box_lower <= x <= box_upper
(proxsuite's dense form). DenseQpSolver keeps one proxsuite.proxqp.dense.QP per problem size, updates it in place and
warm-starts it from an explicit QpGuess or, if its settings say so, from its own last successful solution.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from proxsuite import proxqp

from centauro_payload_walk.errors import SolverError

_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED


class QpSize(NamedTuple):
    n_variables: int
    n_equalities: int
    n_inequalities: int  # rows of C
    box_constraints: bool = False


@dataclass(frozen=True)
class QpData:
    """One QP instance. Arrays are not copied: the solver recognises an unchanged H by identity."""

    H: np.ndarray = field(repr=False)  # (n, n)
    g: np.ndarray = field(repr=False)  # (n,)
    A: np.ndarray = field(repr=False)  # (n_eq, n)
    b: np.ndarray = field(repr=False)  # (n_eq,)
    C: np.ndarray = field(repr=False)  # (n_in, n)
    lower: np.ndarray = field(repr=False)  # (n_in,) l
    upper: np.ndarray = field(repr=False)  # (n_in,) u
    box_lower: np.ndarray | None = field(default=None, repr=False)  # (n,) may hold -inf; None: no box bounds
    box_upper: np.ndarray | None = field(default=None, repr=False)  # (n,) may hold +inf

    def __post_init__(self) -> None:
        n, n_eq, n_in = self.g.shape[0], self.b.shape[0], self.lower.shape[0]
        if self.H.shape != (n, n) or self.A.shape != (n_eq, n) or self.C.shape != (n_in, n):
            raise SolverError("inconsistent QP dimensions", "NOT_BUILT", self.as_dict())
        if self.upper.shape != (n_in,) or (self.lower > self.upper).any():
            raise SolverError("inequality bounds do not match C or cross", "NOT_BUILT", self.as_dict())
        if (self.box_lower is None) != (self.box_upper is None):
            raise SolverError("box bounds need both sides", "NOT_BUILT", self.as_dict())
        if self.box_lower is not None and self.box_upper is not None:
            if self.box_lower.shape != (n,) or self.box_upper.shape != (n,) or (self.box_lower > self.box_upper).any():
                raise SolverError("box bounds do not match the variables or cross", "NOT_BUILT", self.as_dict())

    @property
    def size(self) -> QpSize:
        return QpSize(self.H.shape[0], self.A.shape[0], self.C.shape[0], self.box_lower is not None)

    def as_dict(self) -> dict[str, np.ndarray]:
        """The matrices and vectors under proxsuite's names (for SolverError and offline reproduction)."""
        data = {"H": self.H, "g": self.g, "A": self.A, "b": self.b, "C": self.C, "l": self.lower, "u": self.upper}
        if self.box_lower is not None and self.box_upper is not None:
            data |= {"l_box": self.box_lower, "u_box": self.box_upper}
        return data


@dataclass(frozen=True)
class QpGuess:
    """Primal x (n,), equality duals y (n_eq,), inequality duals z (n_in,) (+ (n,) box duals) to start from."""

    x: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class QpResult:
    x: np.ndarray = field(repr=False)  # (n,)
    y: np.ndarray = field(repr=False)  # (n_eq,)
    z: np.ndarray = field(repr=False)  # (n_in,) (+ (n,) box duals)
    solved: bool  # converged to the tolerances with finite values
    status: str  # QpSettings.solved_status, "non-finite solution" or proxsuite's QPSolverOutput name
    iterations: int
    solve_time_s: float  # wall time of init/update + solve
    warm_start_used: bool  # from a guess or from the last solution
    primal_residual: float


@dataclass(frozen=True)
class QpSettings:
    eps_abs: float = 1e-9  # absolute residual tolerance (eps_rel is 0)
    max_iter: int = 1000
    cold_start: proxqp.InitialGuess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS  # without a warm start
    # Without a guess, start from proxsuite's kept result of the last successful solve. proxsuite then keeps its
    # workspace between solves, so after a failure or reset() the QP is re-initialised rather than updated.
    warm_start_from_last: bool = False
    solved_status: str = _SOLVED.name  # what QpResult.status says on success

    def __post_init__(self) -> None:
        if not (self.eps_abs > 0.0 and self.max_iter > 0):
            raise SolverError(f"eps_abs {self.eps_abs} and max_iter {self.max_iter} must be positive", "NOT_RUN")


class DenseQpSolver:
    """One proxsuite.proxqp.dense.QP per QpSize, updated in place (H only when it is a new array).

    With `size` the QP is allocated now and a problem of another size is refused (SolverError); without, it is
    allocated at the first solve and a size change re-allocates (and cold-starts).
    """

    def __init__(self, settings: QpSettings | None = None, size: QpSize | None = None) -> None:
        self.settings = settings or QpSettings()
        self._fixed_size = size
        self._qp: proxqp.dense.QP | None = None
        self._size: QpSize | None = None
        self._hessian: np.ndarray | None = None
        self._fresh = True  # allocated, not yet initialised with data
        self._last_solved = False
        self.allocations = 0
        if size is not None:
            self._allocate(size)

    @property
    def size(self) -> QpSize | None:
        """The size of the allocated QP (None before the first solve of a solver without a fixed size)."""
        return self._size

    @property
    def n_variables(self) -> int:
        return self._allocated_size().n_variables

    @property
    def n_equalities(self) -> int:
        return self._allocated_size().n_equalities

    def reset(self) -> None:
        """Forget the warm start from the last solution (e.g. after the caller is reset)."""
        self._last_solved = False

    def solve(self, data: QpData, guess: QpGuess | None = None) -> QpResult:
        started = time.perf_counter()
        size = data.size
        if size != self._size:
            if self._fixed_size is not None:
                raise SolverError(f"problem is {size}, the solver was allocated for {self._fixed_size}", "NOT_RUN",
                                  data.as_dict())
            self._allocate(size)
        qp = self._qp
        assert qp is not None
        settings = self.settings
        from_guess = guess is not None and not self._fresh and _guess_fits(guess, size)
        from_last = not from_guess and settings.warm_start_from_last and self._last_solved
        if from_guess:
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START
        elif from_last:
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        else:
            qp.settings.initial_guess = settings.cold_start
        a, b = (data.A, data.b) if size.n_equalities else (None, None)
        c, lower, upper = (data.C, data.lower, data.upper) if size.n_inequalities else (None, None, None)
        box = {"l_box": data.box_lower, "u_box": data.box_upper} if size.box_constraints else {}
        if self._fresh or (settings.warm_start_from_last and not from_last):
            qp.init(data.H, data.g, a, b, c, lower, upper, **box)
            self._fresh = False
        else:
            hessian = None if data.H is self._hessian else data.H  # the MPC's H only changes with gains or sizes
            qp.update(H=hessian, g=data.g, A=a, b=b, C=c, l=lower, u=upper, **box)
        self._hessian = data.H
        if from_guess:
            assert guess is not None
            qp.solve(guess.x, guess.y, guess.z)
        else:
            qp.solve()
        elapsed = time.perf_counter() - started
        results = qp.results
        x, y, z = results.x.copy(), results.y.copy(), results.z.copy()
        finite = bool(np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(z).all())
        converged = results.info.status == _SOLVED
        self._last_solved = converged and finite  # a failed run is no warm start
        if self._last_solved:
            status = settings.solved_status
        else:
            status = "non-finite solution" if converged else results.info.status.name
        return QpResult(
            x=x,
            y=y,
            z=z,
            solved=self._last_solved,
            status=status,
            iterations=int(results.info.iter),
            solve_time_s=elapsed,
            warm_start_used=from_guess or from_last,
            primal_residual=float(results.info.pri_res),
        )

    def _allocated_size(self) -> QpSize:
        if self._size is None:
            raise SolverError("no QP allocated yet (the size comes with the first problem)", "NOT_RUN")
        return self._size

    def _allocate(self, size: QpSize) -> None:
        qp = proxqp.dense.QP(*size)
        qp.settings.eps_abs = self.settings.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.settings.max_iter
        qp.settings.verbose = False
        self._qp, self._size, self._hessian = qp, size, None
        self._fresh, self._last_solved = True, False
        self.allocations += 1


def _guess_fits(guess: QpGuess, size: QpSize) -> bool:
    n_z = size.n_inequalities + (size.n_variables if size.box_constraints else 0)
    shapes = ((size.n_variables,), (size.n_equalities,), (n_z,))
    return (guess.x.shape, guess.y.shape, guess.z.shape) == shapes and bool(
        np.all(np.isfinite(guess.x)) and np.all(np.isfinite(guess.y)) and np.all(np.isfinite(guess.z))
    )
