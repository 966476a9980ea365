"""The terrain both the simulator and the planner know: flat ground with an optional step (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from centauro_payload_walk.errors import ConfigError


@dataclass(frozen=True)
class Terrain:
    """Flat ground at z = 0; if `step_enabled`, a block of height `step_height_m` for all x >= `step_x_m`."""

    step_enabled: bool = False
    step_x_m: float = 1.2
    step_height_m: float = 0.15

    def __post_init__(self) -> None:
        if not 0.0 < self.step_height_m <= 0.3:
            raise ConfigError("terrain_step_height_m", f"must be in (0, 0.3] m, got {self.step_height_m}")
        if not -5.0 <= self.step_x_m <= 20.0:
            raise ConfigError("terrain_step_x_m", f"must be in [-5, 20] m, got {self.step_x_m}")

    def height_at(self, x_m: float, y_m: float = 0.0) -> float:
        """Ground height [m] under the point (x, y)."""
        if self.step_enabled and x_m >= self.step_x_m:
            return self.step_height_m
        return 0.0

    @classmethod
    def from_parameters(cls, values: dict[str, Any]) -> Terrain:
        """From the shared `terrain_*` parameters (config/shared.yaml)."""
        return cls(
            step_enabled=bool(values["terrain_step_enabled"]),
            step_x_m=float(values["terrain_step_x_m"]),
            step_height_m=float(values["terrain_step_height_m"]),
        )
