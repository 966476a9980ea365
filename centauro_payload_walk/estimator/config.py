"""The CoM estimator's configuration: noise presets of the paper (Table I, Fig. 3) and contact thresholds (ROS-free).

Default values live only in config/com_estimator.yaml; `default_config()` reads them from there (through
resources.parameter_defaults, like the node), so the node and the headless runner start from the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.resources import parameter_defaults

NODE_NAME = "com_estimator"
ESTIMATOR_PERIOD_S = 0.01  # 100 Hz (paper Fig. 2); T_s of the filter matrices
CUSTOM_PRESET = "custom"

_Q_TABLE_I = (1e-8, 1e-8, 1e-4, 1e-4, 1e-8, 1e-8)  # state [c, c', c_e] (x, y each)
_R_TABLE_I = (1e-6, 1e-6, 1e-2, 1e-2)  # measurement [c, c''] (x, y each)
# name -> (Q diagonal (6,), R diagonal (4,))
PRESETS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "param-1": (_Q_TABLE_I, _R_TABLE_I),
    "param-2": ((*_Q_TABLE_I[:4], 1e-6, 1e-6), _R_TABLE_I),
    "param-3": (_Q_TABLE_I, (*_R_TABLE_I[:2], 1e-4, 1e-4)),
}
# Valid ranges of the scalar settings (the node's parameter descriptors use them too).
RANGES: dict[str, tuple[float, float]] = {
    "com_height_m": (0.2, 2.0),
    "contact_force_on_n": (1.0, 5000.0),
    "contact_force_off_n": (0.0, 5000.0),
    "contact_base_row_weight": (0.0, 1.0),
    "max_imu_age_s": (1e-4, 1.0),
    "initial_offset_std_m": (1e-4, 2.0),
    "odometry_full_load_n": (0.0, 1e4),
    "period_s": (1e-4, 1.0),
}


@dataclass(frozen=True)
class EstimatorConfig:
    """Validated estimator settings. `q_diag` / `r_diag` are used only when `preset` is "custom"."""

    preset: str
    q_diag: tuple[float, ...]  # (6,) process noise for [c_x, c_y, c'_x, c'_y, c_e_x, c_e_y]
    r_diag: tuple[float, ...]  # (4,) measurement noise for [c_x, c_y, c''_x, c''_y]
    com_height_m: float
    contact_force_on_n: float
    contact_force_off_n: float
    contact_base_row_weight: float
    max_imu_age_s: float
    initial_offset_std_m: float
    odometry_full_load_n: float  # leg odometry: a stance foot counts by its load up to this (base_state.load_weights)
    # True: the first step after a start or reset takes c_e from the force balance (CoP - nominal CoM) instead of
    # 0, so an estimator restarted under a payload does not start from a zero offset
    initial_offset_from_forces: bool = True
    period_s: float = ESTIMATOR_PERIOD_S

    def __post_init__(self) -> None:
        if self.preset != CUSTOM_PRESET and self.preset not in PRESETS:
            raise ConfigError("preset", f"unknown preset '{self.preset}'; known: {[*PRESETS, CUSTOM_PRESET]}")
        object.__setattr__(self, "q_diag", _positive_vector("q_diag", self.q_diag, 6))
        object.__setattr__(self, "r_diag", _positive_vector("r_diag", self.r_diag, 4))
        for name, (low, high) in RANGES.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ConfigError(name, f"must be in [{low}, {high}], got {value}")
        if not isinstance(self.initial_offset_from_forces, bool):
            raise ConfigError("initial_offset_from_forces", f"must be a bool, got {self.initial_offset_from_forces!r}")
        if self.contact_force_off_n >= self.contact_force_on_n:
            raise ConfigError(
                "contact_force_off_n",
                f"must be below contact_force_on_n ({self.contact_force_on_n} N) for hysteresis, "
                f"got {self.contact_force_off_n} N",
            )

    @property
    def process_noise_diag(self) -> tuple[float, ...]:
        """The Q diagonal in effect (the preset's, or q_diag when custom)."""
        return self.q_diag if self.preset == CUSTOM_PRESET else PRESETS[self.preset][0]

    @property
    def measurement_noise_diag(self) -> tuple[float, ...]:
        """The R diagonal in effect (the preset's, or r_diag when custom)."""
        return self.r_diag if self.preset == CUSTOM_PRESET else PRESETS[self.preset][1]

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> EstimatorConfig:
        """From the node's parameter values (names as in config/com_estimator.yaml)."""
        try:
            fields: dict[str, Any] = {
                "preset": str(values["preset"]),
                "q_diag": tuple(values["q_diag"]),
                "r_diag": tuple(values["r_diag"]),
                "com_height_m": float(values["com_height_m"]),
                "contact_force_on_n": float(values["contact_force_on_n"]),
                "contact_force_off_n": float(values["contact_force_off_n"]),
                "contact_base_row_weight": float(values["contact_base_row_weight"]),
                "max_imu_age_s": float(values["max_imu_age_s"]),
                "initial_offset_std_m": float(values["initial_offset_std_m"]),
                "odometry_full_load_n": float(values["odometry_full_load_n"]),
                "initial_offset_from_forces": values["initial_offset_from_forces"],
            }
        except KeyError as err:
            raise ConfigError(str(err.args[0]), "missing") from None
        except (TypeError, ValueError) as err:
            raise ConfigError("parameters", f"wrong type: {err}") from None
        return cls(**fields)


def default_parameters() -> dict[str, Any]:
    """The node's parameter defaults (config/shared.yaml overlaid by config/com_estimator.yaml)."""
    return parameter_defaults(NODE_NAME)


def default_config() -> EstimatorConfig:
    return EstimatorConfig.from_parameters(default_parameters())


def _positive_vector(name: str, values: Sequence[float], size: int) -> tuple[float, ...]:
    if len(values) != size:
        raise ConfigError(name, f"needs {size} entries, got {len(values)}")
    try:
        vector = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(name, f"entries must be numbers, got {list(values)}") from None
    if not all(math.isfinite(v) and v > 0.0 for v in vector):
        raise ConfigError(name, f"entries must be finite and positive, got {list(vector)}")
    return vector

