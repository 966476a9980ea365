"""The CoM-offset Kalman filter on synthetic LIPM data (no robot model, no ROS)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy import stats

from centauro_payload_walk.estimator.config import ESTIMATOR_PERIOD_S, PRESETS, default_config
from centauro_payload_walk.estimator.kalman import OffsetKalmanFilter, lipm_offset_model
from centauro_payload_walk.robot_model import GRAVITY_MPS2

TS = ESTIMATOR_PERIOD_S
OMEGA = float(np.sqrt(GRAVITY_MPS2 / default_config().com_height_m))
TRUE_OFFSET = np.array([0.10, 0.00])


def sway_data(duration_s: float, r_diag: tuple[float, ...], seed: int) -> dict[str, np.ndarray]:
    """Continuous LIPM c'' = w^2 (c + c_e - u): a lateral/forward sway of the nominal CoM, CoP u from the dynamics.

    Measurements [c, c''] carry noise drawn from R; the CoP input is exact.
    """
    t = np.arange(1, int(round(duration_s / TS)) + 1) * TS
    amp, freq = np.array([0.04, 0.06]), 2 * np.pi * np.array([0.2, 0.33])
    c = amp * np.sin(np.outer(t, freq))  # (n, 2)
    c_dd = -(freq**2) * c
    u = c + TRUE_OFFSET - c_dd / OMEGA**2
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(t.size, 4)) * np.sqrt(np.asarray(r_diag))
    y = np.hstack([c, c_dd]) + noise
    return {"t": t, "u": u, "y": y}


def run_filter(kf: OffsetKalmanFilter, data: dict[str, np.ndarray], offset_std_m: float) -> np.ndarray:
    """Offset estimates (n, 2), filtering the data like ComEstimator does (predict with the previous CoP)."""
    y, u = data["y"], data["u"]
    r = np.diag(kf.r)
    state = kf.initial_state(y[0, :2], (np.sqrt(r[0]), np.sqrt(r[1]), 0.05, 0.05, offset_std_m, offset_std_m))
    offsets = np.empty((len(y), 2))
    for k in range(len(y)):
        if k:
            state = kf.predict(state, u[k - 1])
        state = kf.update(state, y[k], u[k])
        offsets[k] = state.offset_xy_m
    return offsets


def make_filter(preset: str) -> OffsetKalmanFilter:
    q_diag, r_diag = PRESETS[preset]
    return OffsetKalmanFilter(OMEGA, TS, q_diag, r_diag)


def test_matrices_follow_the_paper_with_identity_offset_row() -> None:
    m = lipm_offset_model(OMEGA, TS)
    np.testing.assert_array_equal(m.a[4:6], np.hstack([np.zeros((2, 4)), np.eye(2)]))
    # c'' = C x + D u must be w^2 (c + c_e - u) for any state and input.
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=6), rng.normal(size=2)
    np.testing.assert_allclose((m.c @ x + m.d @ u)[2:], OMEGA**2 * (x[0:2] + x[4:6] - u))
    np.testing.assert_allclose((m.c @ x + m.d @ u)[:2], x[0:2])
    # A, B discretise the continuous LIPM: they agree with the exact zero-order-hold solution to O(w^2 T_s^2).
    f = np.zeros((8, 8))
    f[0:2, 2:4] = np.eye(2)
    f[2:4, 0:2] = f[2:4, 4:6] = OMEGA**2 * np.eye(2)
    f[2:4, 6:8] = -(OMEGA**2) * np.eye(2)
    exact = scipy.linalg.expm(f * TS)
    assert np.max(np.abs(m.a - exact[:6, :6])) < OMEGA**2 * TS**2
    assert np.max(np.abs(m.b - exact[:6, 6:8])) < OMEGA**2 * TS**2


def test_offset_converges_within_1cm_in_under_5s() -> None:
    data = sway_data(8.0, PRESETS["param-1"][1], seed=1)
    offsets = run_filter(make_filter("param-1"), data, default_config().initial_offset_std_m)
    error = np.linalg.norm(offsets - TRUE_OFFSET, axis=1)  # the prior is c_e = 0, 10 cm off
    outside = np.flatnonzero(error >= 0.01)
    settling_s = data["t"][outside[-1]] if outside.size else 0.0
    assert settling_s < 5.0, f"error still {error[outside[-1]]:.4f} m at {settling_s:.2f} s"


def test_nees_is_consistent_with_the_covariance() -> None:
    """Monte Carlo on the filter's own model (process noise from Q, measurement noise from R).

    Per time step, the mean NEES over M runs times M is chi-square with 6 M dof. A filter with a wrongly small R
    on the same data must fail the same bounds, which shows the check has power.
    """
    runs, steps = 30, 400
    q_diag, r_diag = PRESETS["param-1"]
    kf = make_filter("param-1")
    overconfident = OffsetKalmanFilter(OMEGA, TS, q_diag, tuple(r / 100 for r in r_diag))
    m = kf.model
    rng = np.random.default_rng(7)
    p0_std = np.array([1e-3, 1e-3, 0.05, 0.05, 0.15, 0.15])
    nees = np.zeros((2, runs, steps))
    for run in range(runs):
        x = np.concatenate([[0.1, 0.0, 0.0, 0.0], TRUE_OFFSET]) + rng.normal(size=6) * p0_std
        states = [f.initial_state(np.zeros(2), p0_std) for f in (kf, overconfident)]
        states = [type(s)(x=np.concatenate([[0.1, 0.0, 0.0, 0.0], np.zeros(2)]), p=s.p) for s in states]
        u_previous = np.zeros(2)
        for k in range(steps):
            if k:
                x = m.a @ x + m.b @ u_previous + rng.normal(size=6) * np.sqrt(q_diag)
            # Stabilising CoP (known to the filter as input): c'' = -4 c - 3 c'.
            u = x[0:2] + x[4:6] + (4.0 * x[0:2] + 3.0 * x[2:4]) / OMEGA**2
            y = m.c @ x + m.d @ u + rng.normal(size=4) * np.sqrt(r_diag)
            for i, f in enumerate((kf, overconfident)):
                state = f.predict(states[i], u_previous) if k else states[i]
                states[i] = f.update(state, y, u)
                error = x - states[i].x
                nees[i, run, k] = error @ np.linalg.solve(states[i].p, error)
            u_previous = u
    low, high = stats.chi2.ppf([0.005, 0.995], 6 * runs) / runs
    inside = (nees.mean(axis=1) >= low) & (nees.mean(axis=1) <= high)  # (2, steps)
    assert inside[0].mean() >= 0.95, f"only {inside[0].mean():.0%} of steps inside [{low:.2f}, {high:.2f}]"
    assert 0.85 * 6 < nees[0].mean() < 1.15 * 6
    assert inside[1].mean() < 0.5


@pytest.mark.parametrize("preset", ["param-2", "param-3"])
def test_offset_is_noisier_than_param_1(preset: str) -> None:
    """Fig. 3: param-2 (larger Q of c_e) and param-3 (smaller R of c'') give more rapidly varying estimates."""
    data = sway_data(30.0, PRESETS["param-1"][1], seed=3)
    settled = data["t"] >= 10.0
    std = {
        name: np.std(run_filter(make_filter(name), data, 0.15)[settled], axis=0).max()
        for name in ("param-1", preset)
    }
    assert std[preset] > 1.5 * std["param-1"], std


def test_covariance_stays_symmetric_positive_definite() -> None:
    """Joseph form: even with a nearly noise-free accelerometer model the covariance stays SPD."""
    kf = OffsetKalmanFilter(OMEGA, TS, (1e-12,) * 6, (1e-6, 1e-6, 1e-10, 1e-10))
    data = sway_data(20.0, (1e-6, 1e-6, 1e-10, 1e-10), seed=5)
    state = kf.initial_state(data["y"][0, :2], (1.0,) * 6)
    for k in range(len(data["y"])):
        state = kf.update(kf.predict(state, data["u"][k - 1]) if k else state, data["y"][k], data["u"][k])
        np.testing.assert_array_equal(state.p, state.p.T)
        assert np.linalg.eigvalsh(state.p).min() > 0.0
