"""Discrete Kalman filter of the LIPM with a CoM offset, paper eq. (7)-(8) (ROS-free).

State x = [c, c', c_e] (6,), input u = CoP u_c (2,), measurement y = [c, c''] (4,), all xy in the world frame,
with c'' = omega^2 (c + c_e - u_c). Filter states are immutable values, so a caller can compute a step and
commit it only when everything else in that step succeeded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.errors import ConfigError, InputError

_I2 = np.eye(2)
_Z2 = np.zeros((2, 2))


@dataclass(frozen=True)
class LipmOffsetModel:
    """The matrices of eq. (8): x+ = A x + B u, y = C x + D u."""

    a: np.ndarray = field(repr=False)  # (6, 6)
    b: np.ndarray = field(repr=False)  # (6, 2)
    c: np.ndarray = field(repr=False)  # (4, 6)
    d: np.ndarray = field(repr=False)  # (4, 2)


def lipm_offset_model(omega_radps: float, period_s: float) -> LipmOffsetModel:
    w2, ts = omega_radps**2, period_s
    a = np.block(
        [
            [(1.0 + 0.5 * w2 * ts**2) * _I2, ts * _I2, 0.5 * w2 * ts**2 * _I2],
            [w2 * ts * _I2, _I2, w2 * ts * _I2],
            # The paper prints w^2 T_s I here (a misprint): c_e is a constant offset driven only by process noise.
            [_Z2, _Z2, _I2],
        ]
    )
    b = np.vstack([-0.5 * w2 * ts**2 * _I2, -w2 * ts * _I2, _Z2])
    c = np.block([[_I2, _Z2, _Z2], [w2 * _I2, _Z2, w2 * _I2]])
    d = np.vstack([_Z2, -w2 * _I2])
    return LipmOffsetModel(a=a, b=b, c=c, d=d)


@dataclass(frozen=True)
class FilterState:
    x: np.ndarray = field(repr=False)  # (6,) [c, c', c_e]
    p: np.ndarray = field(repr=False)  # (6, 6) covariance

    @property
    def com_xy_m(self) -> np.ndarray:
        return self.x[0:2]

    @property
    def com_velocity_xy_mps(self) -> np.ndarray:
        return self.x[2:4]

    @property
    def offset_xy_m(self) -> np.ndarray:
        return self.x[4:6]


class OffsetKalmanFilter:
    """Predict / update of eq. (8) with diagonal Q (6,) and R (4,); Joseph-form covariance update."""

    def __init__(
        self, omega_radps: float, period_s: float, q_diag: Sequence[float], r_diag: Sequence[float]
    ) -> None:
        self.model = lipm_offset_model(omega_radps, period_s)
        self.q = np.diag(np.asarray(q_diag, dtype=float))  # (6, 6)
        self.r = np.diag(np.asarray(r_diag, dtype=float))  # (4, 4)
        if self.q.shape != (6, 6) or self.r.shape != (4, 4):
            raise ConfigError("q_diag/r_diag", f"need 6 and 4 entries, got {len(q_diag)} and {len(r_diag)}")

    @staticmethod
    def initial_state(com_xy_m: np.ndarray, std_diag: Sequence[float],
                      offset_xy_m: np.ndarray | None = None) -> FilterState:
        """At rest at the measured CoM, offset `offset_xy_m` (default 0), covariance diag(std^2)."""
        x = np.zeros(6)
        x[0:2] = com_xy_m
        if offset_xy_m is not None:
            x[4:6] = offset_xy_m
        return FilterState(x=x, p=np.diag(np.square(np.asarray(std_diag, dtype=float))))

    def predict(self, state: FilterState, u_xy_m: np.ndarray) -> FilterState:
        m = self.model
        p = m.a @ state.p @ m.a.T + self.q
        return FilterState(x=m.a @ state.x + m.b @ u_xy_m, p=0.5 * (p + p.T))

    def innovation(self, state: FilterState, y: np.ndarray, u_xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Innovation (4,) and its covariance S (4, 4)."""
        m = self.model
        return y - m.c @ state.x - m.d @ u_xy_m, m.c @ state.p @ m.c.T + self.r

    def update(self, state: FilterState, y: np.ndarray, u_xy_m: np.ndarray) -> FilterState:
        m = self.model
        nu, s = self.innovation(state, y, u_xy_m)
        gain = np.linalg.solve(s, m.c @ state.p).T  # (6, 4) = P C^T S^-1 (S and P symmetric)
        i_kc = np.eye(6) - gain @ m.c
        p = i_kc @ state.p @ i_kc.T + gain @ self.r @ gain.T  # Joseph form: stays symmetric positive definite
        p = 0.5 * (p + p.T)
        x = state.x + gain @ nu
        if not (np.isfinite(x).all() and np.isfinite(p).all()):
            raise InputError("Kalman update produced a non-finite state")
        return FilterState(x=x, p=p)
