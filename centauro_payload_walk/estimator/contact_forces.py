"""Contact forces from joint torques, paper eq. (9), stance detection and the CoP (ROS-free).

Slow-motion assumption: M(q) q'' ~ 0, so J_c^T f = h(q, q') - S^T tau over the stacked stance contacts, solved in
the least-squares sense (pseudo-inverse). The first six rows (unactuated base) contain the nominal model's total
weight and moment, which an unknown payload makes wrong; they are scaled by `base_row_weight` (0 = forces from the
leg joint torques only, 1 = eq. (9) as printed). The leg joint rows involve only leg links and measured torques.
"""

from __future__ import annotations

import numpy as np

from centauro_payload_walk.errors import ConfigError, InputError

MIN_TOTAL_NORMAL_FORCE_N = 1.0  # below this the robot is airborne and the CoP undefined


class ContactForceSolver:
    """f = pinv(W J_c^T) W (h - S^T tau), W = diag(base_row_weight * I_6, I_n), over a chosen set of contacts."""

    def __init__(self, base_row_weight: float) -> None:
        if not 0.0 <= base_row_weight <= 1.0:
            raise ConfigError("contact_base_row_weight", f"must be in [0, 1], got {base_row_weight}")
        self.base_row_weight = base_row_weight

    def solve(
        self, jacobians: np.ndarray, h: np.ndarray, tau_nm: np.ndarray, in_contact: np.ndarray
    ) -> np.ndarray:
        """Forces (k, 3) in the world frame; zero for contacts not in `in_contact`.

        jacobians: (k, 3, nv) world-aligned linear Jacobians of the contact points; h: (nv,) nonlinear effects;
        tau_nm: (nv - 6,) measured joint torques; in_contact: (k,) bool.
        """
        forces = np.zeros((jacobians.shape[0], 3))
        if not in_contact.any():
            return forces
        jc_t = jacobians[in_contact].reshape(-1, jacobians.shape[2]).T  # (nv, 3 m)
        rhs = h.copy()
        rhs[6:] -= tau_nm
        jc_t[:6] *= self.base_row_weight
        rhs[:6] *= self.base_row_weight
        solution, *_ = np.linalg.lstsq(jc_t, rhs, rcond=None)
        if not np.isfinite(solution).all():
            raise InputError("contact-force least squares produced a non-finite result")
        forces[in_contact] = solution.reshape(-1, 3)
        return forces


def update_stance(
    previous: np.ndarray, normal_force_n: np.ndarray, on_threshold_n: float, off_threshold_n: float
) -> np.ndarray:
    """Hysteresis per foot: a swing foot enters stance above `on`, a stance foot leaves it below `off`."""
    return np.where(previous, normal_force_n >= off_threshold_n, normal_force_n > on_threshold_n)


def center_of_pressure(
    foot_positions_m: np.ndarray, normal_force_n: np.ndarray, in_stance: np.ndarray
) -> np.ndarray | None:
    """Force-weighted mean (3,) of the stance contact points (k, 3); None when (almost) nothing is loaded."""
    weights = np.where(in_stance, np.maximum(normal_force_n, 0.0), 0.0)
    total = float(weights.sum())
    if total < MIN_TOTAL_NORMAL_FORCE_N:
        return None
    return weights @ foot_positions_m / total
