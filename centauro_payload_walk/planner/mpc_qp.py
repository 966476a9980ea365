"""The MPC of paper eqs. (1)-(6) as a dense QP in proxsuite's form (building only; solving is
centauro_payload_walk.qp_solver).

Decision vector (6): x = [j^x_1..j^x_N, j^y_1..j^y_N, w_{1,1}..w_{1,4}, ..., w_{N,1}..w_{N,4}] (6N), legs in
robot_model.LEG_KEYS order. Per step k = 1..N and axis:
    cost   alpha/2 j_k^2 + beta/2 (z_k - z_ref_k)^2 + gamma/2 (c_k + d - c_p_ref_k)^2          eq. (4)
    ZMP    z_k = c_k + c_e - c''_k / w^2  (c_e = 0 in nominal mode)                              eq. (1), (7)
    equal  sum_i s_ki w_ki p_ki = z_k,  sum_i s_ki w_ki = 1                                      eq. (5)
    bounds w_min <= w_ki <= w_max for all 4N weights (a swing foot's s_ki = 0 removes it)        eq. (5), (6)
           on three feet, the swing leg's diagonal partner w_ki >= w_min_tipping (not in the paper, see below)
z_ref_k = centre of the stance feet unless the problem gives another (`zmp_reference_xy_m`; the planner's lead in
four-feet phases), c_p_ref_k = centre of all four feet, d = CoM-to-pelvis vector (constant).
The cost does not depend on the weights, so H is singular in them: jerks and ZMPs are unique, weights need not be.

On three feet the robot tips over the diagonal of the two feet beside the swinging leg, lifting the swing leg's
diagonal partner; that foot's weight is the ZMP's distance inside that diagonal as a share of the foot's own distance
from it (0.49 m for CENTAURO's stance). With the paper's w_min = 0.1 the plan keeps the ZMP 4.9 cm inside, and while
a front leg swings with the payload ahead it sits there (the gamma term pulls the pelvis, and with it the payload's
CoM, towards the swinging corner); the real robot then tipped onto the diagonal (measured, test-1 reactive).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.prediction import JerkPrediction
from centauro_payload_walk.qp_solver import QpData

N_LEGS = 4
DIAGONAL_PARTNER = np.array([3, 2, 1, 0])  # LEG_KEYS lf, rf, lh, rh -> rh, lh, rf, lf


@dataclass(frozen=True)
class MpcProblem:
    """What changes between solves: initial state, offsets, contact schedule and footholds over the horizon."""

    initial_state: np.ndarray = field(repr=False)  # (3, 2): rows c [m], c' [m/s], c'' [m/s^2]; columns x, y
    com_offset_xy_m: np.ndarray = field(repr=False)  # (2,) c_e in world (zero in nominal mode)
    com_to_pelvis_xy_m: np.ndarray = field(repr=False)  # (2,) d in world
    stance: np.ndarray = field(repr=False)  # (N, 4) bool s_ki
    footholds_xy_m: np.ndarray = field(repr=False)  # (N, 4, 2) p_ki (used where s_ki)
    all_feet_centre_xy_m: np.ndarray = field(repr=False)  # (N, 2) c_p_ref_k
    zmp_reference_xy_m: np.ndarray | None = field(default=None, repr=False)  # (N, 2) z_ref_k; None = stance centre

    def __post_init__(self) -> None:
        n = np.asarray(self.stance).shape[0]
        shapes = {
            "initial_state": (3, 2),
            "com_offset_xy_m": (2,),
            "com_to_pelvis_xy_m": (2,),
            "stance": (n, N_LEGS),
            "footholds_xy_m": (n, N_LEGS, 2),
            "all_feet_centre_xy_m": (n, 2),
            "zmp_reference_xy_m": (n, 2),
        }
        if self.zmp_reference_xy_m is None:
            del shapes["zmp_reference_xy_m"]
        for name, shape in shapes.items():
            array = np.array(getattr(self, name), dtype=bool if name == "stance" else float)
            if array.shape != shape:
                raise InputError(f"MpcProblem.{name} has shape {array.shape}, expected {shape}")
            if name != "stance" and not np.all(np.isfinite(array)):
                raise InputError(f"MpcProblem.{name} contains NaN or inf")
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if not np.all(self.stance.sum(axis=1) >= 1):
            raise InputError("every MPC step needs at least one stance foot")
        if self.zmp_reference_xy_m is None:
            reference = self.stance_centre_xy_m
            reference.setflags(write=False)
            object.__setattr__(self, "zmp_reference_xy_m", reference)

    @property
    def stance_centre_xy_m(self) -> np.ndarray:  # (N, 2)
        return stance_centre_xy_m(self.stance, self.footholds_xy_m)


def stance_centre_xy_m(stance: np.ndarray, footholds_xy_m: np.ndarray) -> np.ndarray:
    """(N, 2) the centre of each step's stance feet: stance (N, 4) bool, footholds (N, 4, 2), one stance foot or more
    per step."""
    return np.asarray(np.einsum("ki,kia->ka", stance, footholds_xy_m) / stance.sum(axis=1, keepdims=True))


@dataclass(frozen=True)
class MpcSolution:
    """The plan in physical terms; row k is time (k + 1) T after the initial state."""

    jerk_mps3: np.ndarray = field(repr=False)  # (N, 2)
    vertex_weights: np.ndarray = field(repr=False)  # (N, 4)
    com_xy_m: np.ndarray = field(repr=False)  # (N, 2) nominal CoM
    zmp_xy_m: np.ndarray = field(repr=False)  # (N, 2) z_k, including c_e


class MpcQp:
    """Builds the QP for one (prediction, gains, bounds); H, C, l, u are built once, g, A, b per problem."""

    def __init__(
        self,
        prediction: JerkPrediction,
        alpha: float,
        beta: float,
        gamma: float,
        w_min: float,
        w_max: float,
        w_min_tipping: float | None = None,
    ) -> None:
        self.prediction = prediction
        self.w_min_tipping = w_min if w_min_tipping is None else w_min_tipping
        self.alpha, self.beta, self.gamma = alpha, beta, gamma
        n = prediction.horizon_steps
        self.n_steps = n
        self.n_variables = 6 * n
        self.n_eq = 3 * n
        self.n_in = N_LEGS * n  # the weights' bounds
        uz, up = prediction.jerk_to_zmp, prediction.jerk_to_position
        hessian_axis = alpha * np.eye(n) + beta * uz.T @ uz + gamma * up.T @ up  # (N, N), same for x and y
        self.H = np.zeros((self.n_variables, self.n_variables))
        self.H[:n, :n] = hessian_axis
        self.H[n : 2 * n, n : 2 * n] = hessian_axis
        self.C = np.zeros((self.n_in, self.n_variables))
        self.C[: N_LEGS * n, 2 * n :] = np.eye(N_LEGS * n)
        self.lower = np.full(N_LEGS * n, w_min)
        self.upper = np.full(N_LEGS * n, w_max)
        # Equality rows 3k, 3k+1 (ZMP x, y) have -U_z in the jerk block; 3k+2 is the weight sum.
        self._a_template = np.zeros((self.n_eq, self.n_variables))
        self._a_template[0::3, :n] = -uz
        self._a_template[1::3, n : 2 * n] = -uz
        for array in (self.H, self.C, self.lower, self.upper, self._a_template):
            array.setflags(write=False)

    def build(self, problem: MpcProblem) -> QpData:
        n = self.n_steps
        if problem.stance.shape[0] != n:
            raise InputError(f"problem has {problem.stance.shape[0]} steps, the QP {n}")
        pred = self.prediction
        s0 = problem.initial_state  # (3, 2)
        zmp_free = pred.state_to_zmp @ s0 + problem.com_offset_xy_m  # (N, 2) ZMP with zero jerk
        com_free = pred.state_to_position @ s0  # (N, 2)
        zmp_error = zmp_free - problem.zmp_reference_xy_m
        pelvis_error = com_free + problem.com_to_pelvis_xy_m - problem.all_feet_centre_xy_m
        g = np.zeros(self.n_variables)
        grad = self.beta * pred.jerk_to_zmp.T @ zmp_error + self.gamma * pred.jerk_to_position.T @ pelvis_error
        g[:n], g[n : 2 * n] = grad[:, 0], grad[:, 1]

        a = self._a_template.copy()
        stance = problem.stance.astype(float)  # (N, 4)
        weighted = stance[:, :, None] * problem.footholds_xy_m  # (N, 4, 2)
        rows = np.arange(n)
        columns = 2 * n + N_LEGS * rows[:, None] + np.arange(N_LEGS)[None, :]  # (N, 4)
        a[3 * rows[:, None], columns] = weighted[:, :, 0]
        a[3 * rows[:, None] + 1, columns] = weighted[:, :, 1]
        a[3 * rows[:, None] + 2, columns] = stance
        b = np.empty(self.n_eq)
        b[0::3], b[1::3], b[2::3] = zmp_free[:, 0], zmp_free[:, 1], 1.0
        lower = self.lower.copy()
        weights_lower = lower[: N_LEGS * n].reshape(n, N_LEGS)
        three = problem.stance.sum(axis=1) == 3
        swinging = np.argmin(problem.stance, axis=1)
        weights_lower[three, DIAGONAL_PARTNER[swinging[three]]] = self.w_min_tipping
        return QpData(H=self.H, g=g, A=a, b=b, C=self.C, lower=lower, upper=self.upper)

    def solution(self, problem: MpcProblem, x: np.ndarray) -> MpcSolution:
        n, pred = self.n_steps, self.prediction
        jerk = np.stack([x[:n], x[n : 2 * n]], axis=1)  # (N, 2)
        s0 = problem.initial_state
        com = pred.state_to_position @ s0 + pred.jerk_to_position @ jerk
        zmp = pred.state_to_zmp @ s0 + pred.jerk_to_zmp @ jerk + problem.com_offset_xy_m
        return MpcSolution(
            jerk_mps3=jerk, vertex_weights=x[2 * n :].reshape(n, N_LEGS).copy(), com_xy_m=com, zmp_xy_m=zmp
        )


def shift_solution(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, n_steps: int, shift: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Primal x and duals y (equalities), z (inequalities: the weights' bounds) of a solve moved `shift` steps
    earlier, the tail repeating the last step: the warm start for a solve `shift` steps later (layout of MpcQp)."""

    def shifted(values: np.ndarray, per_step: int) -> np.ndarray:
        blocks = values.reshape(n_steps, per_step)
        return np.concatenate([blocks[shift:], np.repeat(blocks[-1:], shift, axis=0)]).ravel()

    n = n_steps
    x_new = np.concatenate([shifted(x[:n], 1), shifted(x[n : 2 * n], 1), shifted(x[2 * n :], N_LEGS)])
    return x_new, shifted(y, 3), shifted(z, N_LEGS)
