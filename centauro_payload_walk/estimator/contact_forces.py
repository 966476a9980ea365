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
# A leg whose (3, 3) normal equations may be worse conditioned than this is solved by the stacked least squares
# (`ContactForceSolver`); walking test-1 the legs' are 16-130 (their Jacobians' condition numbers 4-11, squared)
MAX_LEG_GRAM_CONDITION = 1000.0


class ContactForceSolver:
    """f = pinv(W J_c^T) W (h - S^T tau), W = diag(base_row_weight * I_6, I_n), over a chosen set of contacts.

    `leg_columns` (k, n): the velocity indices of the joints that move each contact (its leg: base to contact
    frame), no joint in two. With base_row_weight 0 the weighted system then splits exactly: each contact's force
    is the least squares of its own leg's n joint rows, (n, 3), and no other row holds any of its columns. Those are
    solved at once through their normal equations (3 x 3 each), a few times cheaper than the two stacked least
    squares a tick (a third of the base state's time walking test-1: docs/timing_history.md). Their error grows
    with the square of a leg's condition number (4-11 walking test-1: ~1e-14 of the largest force), so a leg
    nearer a singular pose than MAX_LEG_GRAM_CONDITION sends the whole solve to the stacked least squares
    (test_estimator_core: within 1e-12 either way). A contact's force then does not depend on the others in the
    set, so the stance set's forces are the all-contacts ones, zero elsewhere (`restrict`).
    """

    def __init__(self, base_row_weight: float, leg_columns: np.ndarray | None = None) -> None:
        if not 0.0 <= base_row_weight <= 1.0:
            raise ConfigError("contact_base_row_weight", f"must be in [0, 1], got {base_row_weight}")
        self.base_row_weight = base_row_weight
        split = leg_columns is not None and base_row_weight == 0.0
        self._leg_columns = np.asarray(leg_columns, dtype=int) if split else None
        self._legs = np.arange(len(self._leg_columns))[:, None] if self._leg_columns is not None else None

    def solve(
        self, jacobians: np.ndarray, h: np.ndarray, tau_nm: np.ndarray, in_contact: np.ndarray
    ) -> np.ndarray:
        """Forces (k, 3) in the world frame; zero for contacts not in `in_contact`.

        jacobians: (k, 3, nv) world-aligned linear Jacobians of the contact points; h: (nv,) nonlinear effects;
        tau_nm: (nv - 6,) measured joint torques; in_contact: (k,) bool.
        """
        if self._leg_columns is not None:
            split = self._split(jacobians, h, tau_nm)
            if split is not None:
                return np.where(in_contact[:, None], split, 0.0)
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

    def restrict(self, forces: np.ndarray, jacobians: np.ndarray, h: np.ndarray, tau_nm: np.ndarray,
                 in_contact: np.ndarray) -> np.ndarray:
        """The forces over `in_contact` of the inputs that gave `forces` over every contact (`solve`)."""
        if self._leg_columns is not None:  # (the stacked fallback's minimum-norm solution splits by leg alike)
            return np.where(in_contact[:, None], forces, 0.0)
        return self.solve(jacobians, h, tau_nm, in_contact)

    def _split(self, jacobians: np.ndarray, h: np.ndarray, tau_nm: np.ndarray) -> np.ndarray | None:
        """(k, 3) each contact's least squares over its own leg's joint rows (normal equations); None if a leg is
        too near a singular pose for them (the stacked least squares then answers, as it did before the split)."""
        rhs = h.copy()
        rhs[6:] -= tau_nm
        columns = self._leg_columns
        a = jacobians[self._legs, :, columns]  # (k, n, 3): contact i's rows J_i[:, columns_i]^T
        a_t = a.transpose(0, 2, 1)
        gram = a_t @ a  # (k, 3, 3)
        # cond(gram) <= trace^3 / (4 det) (its largest eigenvalue is below the trace, the product of the other two
        # below (trace / 2)^2); the normal equations' error is ~3 eps cond(gram): < 1e-12 of the force at the bound
        trace = gram.trace(axis1=1, axis2=2)
        if (trace ** 3 > 4.0 * MAX_LEG_GRAM_CONDITION * np.linalg.det(gram)).any():
            return None
        solution: np.ndarray = np.linalg.solve(gram, a_t @ rhs[columns][:, :, None])[:, :, 0]
        if not np.isfinite(solution).all():
            raise InputError("contact-force least squares produced a non-finite result")
        return solution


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


def zmp_on_plane(
    cop_m: np.ndarray, foot_positions_m: np.ndarray, forces_n: np.ndarray, in_stance: np.ndarray
) -> np.ndarray:
    """The stance forces' ZMP (3,) on the horizontal plane at the height of their CoP `cop_m` (center_of_pressure's,
    not None: computed once per step by the caller).

    On feet at different heights the horizontal forces have a moment too: the legs push against each other
    (front feet braked, hind feet pushed, 44-86 N each walking) and at a 15 cm step that moves the resultant's
    crossing 1-2 cm from the force-weighted mean (test-3 reactive across the step: the offset estimate 1.2-2.7 cm
    short in x with the mean, 0.2-1.7 with this). The LIPM's pivot is that crossing; on one height both are one.
    """
    weights = np.where(in_stance, np.maximum(forces_n[:, 2], 0.0), 0.0)
    loaded = weights > 0.0
    heights = foot_positions_m[loaded, 2] - cop_m[2]
    pivot = cop_m.copy()
    pivot[:2] -= heights @ forces_n[loaded, :2] / float(weights.sum())
    return pivot
