"""Online payload identification from the CoM estimator's outputs (ROS-free): how much is carried, and where.

Inputs per estimator step (a ComEstimate): the eq. (9) contact forces, the measured vertical CoM acceleration, the
Kalman filter's CoM offset c_e, the filtered nominal CoM, the pelvis orientation and the hand centres of the nominal
model. No ground truth.

Mass. The vertical contact forces carry robot + payload as they accelerate: m_raw = sum f_z / (g + c_z'') - M
(M = nominal model mass, c_z'' the estimator's measured vertical CoM acceleration). While walking a single sample
is off by up to +-15 kg (swing dynamics break eq. (9)'s slow-motion assumption; four-foot phases read low,
three-foot phases high), but the mean over two strides (3 s) is within 0.4 kg (measured in test-1, 2026-12-16):
the estimate is the mean of m_raw over the last `window_s` since the last detected change. The c_z'' term matters
when the CoM moves up and down within the window, e.g. the controller's front_swing_lowering_m (4 cm per front
swing): with sum f_z / g, payload-pickup's left/right split after the pick-up was 2.74 kg off (median), with it
1.83 kg (docs/tracking_history.md, "bent front landings as the default").

Change. When the mean of the last `change_window_s` differs from the mean of the `window_s` before it by more than
`change_threshold_kg`, the payload changed: the window restarts from the newest `change_window_s / 2`.

Where. With the hands' candidate positions h_L, h_R (relative to the pelvis), the nominal CoM c_n and the offset
c_e in the horizontal heading frame, the payload's first moment gives
    m_L (h_L - c_n - c_e) + m_R (h_R - c_n - c_e) = M c_e          (x and y)
and the force sum m_L + m_R = m. These three rows, weighted by their standard deviations, give the left/right
split (non-negative least squares). The point location is the free point p = c_n + (M + m) / m c_e (xy); its
height is not observable from a horizontal CoM offset, so p_z is the split-weighted height of the hands.

Confidence, each in [0, 1]:
- mass: settled x quiet x steady. settled = time since the last change (or start) / window_s, so "just after a
  change" is low. quiet = 1 - (batch-means standard error of the window: 4 blocks) / mass_tolerance_kg, which is
  low while the robot walks (the blocks of a half stride differ) or the forces are noisy. steady = 1 - |mean of
  the newest change_window_s - mean of the window before| / change_threshold_kg: it falls while a change is under
  way, before it is detected.
- location: mass confidence x (1 - sigma_p / location_tolerance_m), sigma_p = (M + m) / m x offset_std_m, the
  location's standard deviation from c_e's error: a light payload cannot be located; 0 below min_mass_kg.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from centauro_payload_walk.errors import ConfigError, InputError
from centauro_payload_walk.estimator.base_state import rotation_from_xyzw
from centauro_payload_walk.estimator.estimate import ComEstimate
from centauro_payload_walk.geometry2d import yaw_rad
from centauro_payload_walk.robot_model import GRAVITY_MPS2, HAND_FRAMES
from centauro_payload_walk.validation import finite_array

HAND_SIDES = tuple(HAND_FRAMES)  # ("left", "right")
_BLOCKS = 4  # batch means of the window for the standard error
_MIN_LOADED_SHARE = 0.5  # a force sum below this share of the nominal weight: airborne / falling, sample skipped
_MIN_GRAVITY_SHARE = 0.5  # g + c_z'' floored at this share of g: a landing's impact spike must not divide by ~0
_MIN_MASS_STD_KG = 0.1  # floor of the mass row's weight in the split

# Valid ranges (the node's parameter descriptors use them too); names as in config/com_estimator.yaml.
RANGES: dict[str, tuple[float, float]] = {
    "payload_window_s": (0.2, 60.0),
    "payload_change_window_s": (0.1, 30.0),
    "payload_change_threshold_kg": (0.1, 100.0),
    "payload_mass_tolerance_kg": (0.01, 100.0),
    "payload_offset_std_m": (1e-4, 0.5),
    "payload_location_tolerance_m": (1e-3, 5.0),
    "payload_min_mass_kg": (0.0, 100.0),
}


@dataclass(frozen=True)
class PayloadIdConfig:
    window_s: float  # averaging window of the force-sum mass [s]
    change_window_s: float  # recent span compared with the window before it to detect a change [s]
    change_threshold_kg: float  # a change larger than this restarts the window [kg]
    mass_tolerance_kg: float  # standard error at which the mass confidence reaches 0 [kg]
    offset_std_m: float  # standard deviation of the filter's c_e (measured CoM-offset error) [m]
    location_tolerance_m: float  # location standard deviation at which its confidence reaches 0 [m]
    min_mass_kg: float  # below this no payload is located [kg]

    def __post_init__(self) -> None:
        for name, (low, high) in RANGES.items():
            value = getattr(self, name.removeprefix("payload_"))
            if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= high):
                raise ConfigError(name, f"must be in [{low}, {high}], got {value}")
        if self.change_window_s >= self.window_s:
            raise ConfigError("payload_change_window_s",
                              f"must be shorter than payload_window_s ({self.window_s} s), got {self.change_window_s}")

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> PayloadIdConfig:
        """From the com_estimator's parameters (payload_* names of config/com_estimator.yaml)."""
        fields = {}
        for name in RANGES:
            if name not in values:
                raise ConfigError(name, "missing")
            value = values[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(name, f"must be a number, got {value!r}")
            fields[name.removeprefix("payload_")] = float(value)
        return cls(**fields)


@dataclass(frozen=True)
class PayloadEstimate:
    """One identification step. Frames: `location_m` in the pelvis frame; masses in kg."""

    stamp_s: float
    mass_kg: float  # total payload mass, >= 0
    mass_std_kg: float  # batch-means standard error of the window mean (inf with fewer than 2 blocks)
    hand_mass_kg: Mapping[str, float]  # "left" / "right" -> payload at that hand, >= 0, sums to ~mass_kg
    location_m: np.ndarray = field(repr=False)  # (3,) payload centre in the pelvis frame
    mass_confidence: float  # [0, 1]: 0 = not usable (just changed / started, or too noisy)
    location_confidence: float  # [0, 1]: also 0 for a payload too light to be located
    last_change_s: float | None  # stamp at which the last change was detected (None: none since start)

    def __post_init__(self) -> None:
        object.__setattr__(self, "location_m", finite_array("payload location", self.location_m, (3,)))
        values = (self.stamp_s, self.mass_kg, *self.hand_mass_kg.values(), self.mass_confidence,
                  self.location_confidence)
        if not all(math.isfinite(v) for v in values) or set(self.hand_mass_kg) != set(HAND_SIDES):
            raise InputError(f"payload estimate not finite or without both hands: {self}")


class _Samples:
    """The recent samples as rows of one numpy buffer: stamp, mass, c_e (2), nominal CoM (3), hands (2 x 3), all in
    the heading frame relative to the pelvis origin. Appending and forgetting are O(1) amortised."""

    T, MASS, OFFSET, COM, HANDS, WIDTH = 0, 1, slice(2, 4), slice(4, 7), slice(7, 13), 13

    def __init__(self, capacity: int = 4096) -> None:
        self._rows = np.empty((capacity, self.WIDTH))
        self._first = self._end = 0

    def __len__(self) -> int:
        return self._end - self._first

    @property
    def rows(self) -> np.ndarray:  # (n, WIDTH) view, oldest first
        return self._rows[self._first:self._end]

    def append(self, row: np.ndarray) -> None:
        if self._end == len(self._rows):  # full: move the kept rows to the front
            kept = self.rows.copy()
            self._rows[: len(kept)] = kept
            self._first, self._end = 0, len(kept)
            if self._end == len(self._rows):
                self._rows = np.vstack([self._rows, np.empty_like(self._rows)])
        self._rows[self._end] = row
        self._end += 1

    def forget_before(self, stamp_s: float) -> None:
        self._first += int(np.searchsorted(self.rows[:, self.T], stamp_s, side="left"))

    def clear(self) -> None:
        self._first = self._end = 0


class PayloadIdentifier:
    """Feed every ComEstimate to `step`; it returns the current PayloadEstimate (None until a usable sample)."""

    def __init__(self, config: PayloadIdConfig, nominal_mass_kg: float) -> None:
        if not nominal_mass_kg > 0.0:
            raise ConfigError("nominal_mass_kg", f"must be > 0, got {nominal_mass_kg}")
        self._nominal_mass_kg = nominal_mass_kg
        self._samples = _Samples()
        self._start_s: float | None = None  # start of the current window (start-up or the last change)
        self._last_change_s: float | None = None
        self._jump_kg = 0.0  # how far the newest samples are from the window: a change under way
        self.config = config

    def set_config(self, config: PayloadIdConfig) -> None:
        """New thresholds; the samples are kept."""
        self.config = config

    def reset(self) -> None:
        self._samples.clear()
        self._start_s = None
        self._last_change_s = None
        self._jump_kg = 0.0

    def step(self, estimate: ComEstimate) -> PayloadEstimate | None:
        row = self._sample(estimate)
        if row is None:  # nothing loaded: airborne or fallen
            return self._estimate(estimate, loaded=False) if len(self._samples) else None
        now_s = estimate.stamp_s
        if self._start_s is None:
            self._start_s = now_s
        self._samples.append(row)
        self._samples.forget_before(now_s - self.config.window_s - self.config.change_window_s)
        self._jump_kg = self._detect_change(now_s)
        return self._estimate(estimate, loaded=True)

    # --- samples -----------------------------------------------------------------------------------------------
    def _sample(self, estimate: ComEstimate) -> np.ndarray | None:
        """The estimate as a _Samples row; None when the forces carry less than half the nominal weight."""
        if set(estimate.hand_position_m) != set(HAND_SIDES):
            raise InputError("the estimate has no hand positions (ComEstimate.hand_position_m)")
        force_z = float(sum(f[2] for f in estimate.contact_force_n.values()))
        if force_z < _MIN_LOADED_SHARE * self._nominal_mass_kg * GRAVITY_MPS2:
            return None
        gravity_plus_accel = max(GRAVITY_MPS2 + float(estimate.com_acceleration_mps2[2]),
                                 _MIN_GRAVITY_SHARE * GRAVITY_MPS2)
        heading_R_world = _heading_rotation(estimate.pelvis_orientation_xyzw).T
        row = np.empty(_Samples.WIDTH)
        row[_Samples.T] = estimate.stamp_s
        row[_Samples.MASS] = force_z / gravity_plus_accel - self._nominal_mass_kg
        row[_Samples.OFFSET] = (heading_R_world @ estimate.com_offset_m)[:2]
        row[_Samples.COM] = heading_R_world @ (estimate.com_nominal_m - estimate.pelvis_position_m)
        row[_Samples.HANDS] = np.concatenate([heading_R_world @ estimate.hand_position_m[side] for side in HAND_SIDES])
        return row

    def _detect_change(self, now_s: float) -> float:
        """Restarts the window on a change; returns |recent mean - window mean| [kg] (0 while the window fills)."""
        config = self.config
        rows = self._samples.rows
        stamps, masses = rows[:, _Samples.T], rows[:, _Samples.MASS]
        recent = stamps > now_s - config.change_window_s
        start_s = self._start_s if self._start_s is not None else -math.inf
        before = ~recent & (stamps >= max(start_s, now_s - config.change_window_s - config.window_s))
        # compare only with a well-filled window before: right after a change the window is still filling
        if not before.any() or stamps[before][-1] - stamps[before][0] < 0.5 * config.window_s:
            return 0.0
        jump = abs(float(masses[recent].mean() - masses[before].mean()))
        if jump > config.change_threshold_kg:
            self._start_s = now_s - 0.5 * config.change_window_s
            self._last_change_s = now_s
            return 0.0
        return jump

    # --- estimate ----------------------------------------------------------------------------------------------
    def _estimate(self, estimate: ComEstimate, loaded: bool) -> PayloadEstimate:
        config = self.config
        now_s = estimate.stamp_s
        rows = self._samples.rows
        start_s = max(self._start_s if self._start_s is not None else -math.inf, now_s - config.window_s)
        window = rows[rows[:, _Samples.T] >= start_s]
        if not len(window):
            window = rows[-1:]
        masses = window[:, _Samples.MASS]
        mass = float(masses.mean())
        std = _batch_means_error(window[:, _Samples.T], masses, _BLOCKS)
        started_s = self._start_s if self._start_s is not None else now_s
        settled = min(1.0, max(0.0, (now_s - started_s) / config.window_s)) if loaded else 0.0
        quiet = max(0.0, 1.0 - std / config.mass_tolerance_kg) if math.isfinite(std) else 0.0
        steady = max(0.0, 1.0 - self._jump_kg / config.change_threshold_kg)
        mass_confidence = settled * quiet * steady

        means = window.mean(axis=0)
        offset, com = means[_Samples.OFFSET], means[_Samples.COM]
        hands = means[_Samples.HANDS].reshape(2, 3)
        split = self._split(max(mass, 0.0), std, offset, com, hands)
        located_mass = max(mass, config.min_mass_kg, 1e-3)
        weights = split / split.sum() if split.sum() > 0.0 else np.full(2, 0.5)
        if mass >= config.min_mass_kg:
            point_xy = com[:2] + (self._nominal_mass_kg + located_mass) / located_mass * offset
            point_heading = np.append(point_xy, weights @ hands[:, 2])
        else:  # no payload to locate: the candidates' midpoint, with confidence 0
            point_heading = hands.mean(axis=0)
        pelvis_R_heading = rotation_from_xyzw(estimate.pelvis_orientation_xyzw).T @ _heading_rotation(
            estimate.pelvis_orientation_xyzw)
        location_std = (self._nominal_mass_kg + located_mass) / located_mass * config.offset_std_m
        conditioning = max(0.0, 1.0 - location_std / config.location_tolerance_m)
        location_confidence = mass_confidence * conditioning if mass >= config.min_mass_kg else 0.0
        return PayloadEstimate(
            stamp_s=now_s,
            mass_kg=max(mass, 0.0),
            mass_std_kg=std,
            hand_mass_kg={side: float(m) for side, m in zip(HAND_SIDES, split)},
            location_m=pelvis_R_heading @ point_heading,
            mass_confidence=mass_confidence,
            location_confidence=location_confidence,
            last_change_s=self._last_change_s,
        )

    def _split(self, mass: float, mass_std: float, offset: np.ndarray, com: np.ndarray,
               hands: np.ndarray) -> np.ndarray:
        """(left, right) >= 0: weighted non-negative least squares of the mass row and the two moment rows."""
        moment_std = self._nominal_mass_kg * self.config.offset_std_m
        mass_std = max(mass_std if math.isfinite(mass_std) else self.config.mass_tolerance_kg, _MIN_MASS_STD_KG)
        lever = (hands[:, :2] - com[:2] - offset).T  # (2 axes, 2 hands)
        a = np.vstack([np.ones((1, 2)) / mass_std, lever / moment_std])  # (3, 2)
        b = np.concatenate([[mass / mass_std], self._nominal_mass_kg * offset / moment_std])  # (3,)
        normal = a.T @ a  # (2, 2); singular only if both hands coincide with the CoM
        solution = np.linalg.solve(normal, a.T @ b) if abs(np.linalg.det(normal)) > 1e-12 else np.zeros(2)
        if np.all(solution >= 0.0):
            return solution
        best = np.zeros(2)
        for i in range(2):  # one hand empty: 1-D least squares for the other
            column = a[:, i]
            value = max(0.0, float(column @ b / (column @ column)))
            candidate = np.zeros(2)
            candidate[i] = value
            if np.linalg.norm(a @ candidate - b) < np.linalg.norm(a @ best - b):
                best = candidate
        return best


def _batch_means_error(stamps_s: np.ndarray, values: np.ndarray, blocks: int) -> float:
    """Standard error of the mean from `blocks` equal time blocks' means (inf if fewer than two are filled)."""
    if len(values) < 2 or stamps_s[-1] <= stamps_s[0]:
        return math.inf
    edges = np.linspace(stamps_s[0], stamps_s[-1] + 1e-9, blocks + 1)
    index = np.clip(np.searchsorted(edges, stamps_s, side="right") - 1, 0, blocks - 1)
    counts = np.bincount(index, minlength=blocks)
    filled = counts > 0
    if np.count_nonzero(filled) < 2:
        return math.inf
    means = np.bincount(index, weights=values, minlength=blocks)[filled] / counts[filled]
    return float(np.std(means, ddof=1) / math.sqrt(len(means)))


def _heading_rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    """world_R_heading (3, 3): rotation about world z by the body's yaw (gravity-aligned heading frame)."""
    c, s = math.cos(yaw_rad(quat_xyzw)), math.sin(yaw_rad(quat_xyzw))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
