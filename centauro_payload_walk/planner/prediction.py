"""The per-axis jerk model of the CoM and its condensed prediction over the MPC horizon (ROS-free).

State s = (c, c', c'') of one horizontal axis, input = the jerk, held constant over each step of T:
s_{k+1} = A s_k + B j_k. Stacking k = 1..N gives c = P_p s_0 + U_p j (and likewise for c', c''), and the ZMP of the
LIPM, z = c - c'' / w^2, gives P_z = P_p - P_a / w^2, U_z = U_p - U_a / w^2 (the offset c_e is added by the QP).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from centauro_payload_walk.errors import ConfigError


def jerk_transition(sample_time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(A (3, 3), B (3,)) of the exact discretisation of c''' = j over one step."""
    t = sample_time_s
    a = np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    b = np.array([t**3 / 6.0, 0.5 * t * t, t])
    return a, b


def integrate_jerk(state: np.ndarray, jerk: np.ndarray, duration_s: float) -> np.ndarray:
    """Exact state after `duration_s` of constant jerk. state (3, m) or (3,), jerk (m,) or scalar."""
    t = duration_s
    c, v, a = state[0], state[1], state[2]
    return np.array(
        [
            c + v * t + 0.5 * a * t * t + jerk * t**3 / 6.0,
            v + a * t + 0.5 * jerk * t * t,
            a + jerk * t,
        ]
    )


@dataclass(frozen=True)
class JerkPrediction:
    """Condensed prediction matrices for N steps of T at LIPM frequency w; rows k = 0..N-1 are times (k + 1) T."""

    horizon_steps: int
    sample_time_s: float
    omega_radps: float
    state_to_position: np.ndarray = field(repr=False)  # (N, 3) P_p
    jerk_to_position: np.ndarray = field(repr=False)  # (N, N) U_p, lower triangular
    state_to_velocity: np.ndarray = field(repr=False)  # (N, 3)
    jerk_to_velocity: np.ndarray = field(repr=False)  # (N, N)
    state_to_acceleration: np.ndarray = field(repr=False)  # (N, 3)
    jerk_to_acceleration: np.ndarray = field(repr=False)  # (N, N)
    state_to_zmp: np.ndarray = field(repr=False)  # (N, 3) P_z
    jerk_to_zmp: np.ndarray = field(repr=False)  # (N, N) U_z

    @property
    def times_s(self) -> np.ndarray:  # (N,) relative to the initial state
        return self.sample_time_s * np.arange(1, self.horizon_steps + 1)


@lru_cache(maxsize=16)
def jerk_prediction(horizon_steps: int, sample_time_s: float, omega_radps: float) -> JerkPrediction:
    """Built once per (N, T, w) and cached; the arrays are read-only."""
    if horizon_steps < 1 or sample_time_s <= 0.0 or omega_radps <= 0.0:
        raise ConfigError("horizon_steps", f"need N >= 1, T > 0, w > 0; got {horizon_steps}, {sample_time_s}, "
                          f"{omega_radps}")
    n = horizon_steps
    a, b = jerk_transition(sample_time_s)
    powers = [np.eye(3)]
    for _ in range(n):
        powers.append(a @ powers[-1])
    state = np.stack([powers[k + 1] for k in range(n)])  # (N, 3, 3): s_{k+1} = A^{k+1} s_0 + ...
    inputs = np.zeros((n, n, 3))  # inputs[k, i] = A^{k-i} B for i <= k
    for k in range(n):
        for i in range(k + 1):
            inputs[k, i] = powers[k - i] @ b
    w2 = omega_radps**2
    matrices = {
        "state_to_position": state[:, 0, :],
        "jerk_to_position": inputs[:, :, 0],
        "state_to_velocity": state[:, 1, :],
        "jerk_to_velocity": inputs[:, :, 1],
        "state_to_acceleration": state[:, 2, :],
        "jerk_to_acceleration": inputs[:, :, 2],
    }
    matrices["state_to_zmp"] = matrices["state_to_position"] - matrices["state_to_acceleration"] / w2
    matrices["jerk_to_zmp"] = matrices["jerk_to_position"] - matrices["jerk_to_acceleration"] / w2
    for name, array in matrices.items():
        matrices[name] = np.ascontiguousarray(array)
        matrices[name].setflags(write=False)
    return JerkPrediction(horizon_steps=n, sample_time_s=sample_time_s, omega_radps=omega_radps, **matrices)
