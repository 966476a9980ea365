"""Scenario definitions (scenarios/*.yaml) as validated, frozen data, and their timelines (ROS-free).

A scenario is data: the commanded velocity profile, the hand payloads (initial and changes), the arm-pose sequence,
the terrain, and planner parameter overrides. The driver node and the headless runner both play it from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.resources import share_dir
from centauro_payload_walk.robot_model import ARM_JOINTS
from centauro_payload_walk.terrain import Terrain


@dataclass(frozen=True)
class VelocityStep:
    """From `t_s` on, command body-frame (vx, vy, yaw rate)."""

    t_s: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    yaw_rate_radps: float = 0.0


@dataclass(frozen=True)
class PayloadStep:
    t_s: float
    left_kg: float
    right_kg: float


@dataclass(frozen=True)
class ArmPoseStep:
    t_s: float
    pose: str
    positions_rad: tuple[float, ...]  # in ARM_JOINTS order


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration_s: float
    initial_payload_kg: tuple[float, float]
    velocity_profile: tuple[VelocityStep, ...]
    arm_poses: tuple[ArmPoseStep, ...]
    payload_changes: tuple[PayloadStep, ...] = ()
    terrain: Terrain = field(default_factory=Terrain)
    planner_overrides: dict[str, Any] = field(default_factory=dict)

    def node_parameters(self, reactive: bool) -> dict[str, dict[str, Any]]:
        """What nodes must start with for this scenario, beyond config/*.yaml (node name -> {parameter: value}).

        The one place that says it: `payload_walk up`, the launch file and the headless runner all use it.
        """
        terrain = {"terrain_step_enabled": self.terrain.step_enabled, "terrain_step_x_m": self.terrain.step_x_m,
                   "terrain_step_height_m": self.terrain.step_height_m}
        left_kg, right_kg = self.initial_payload_kg
        return {
            "sim_bridge": {**terrain, "payload_mass_left": left_kg, "payload_mass_right": right_kg},
            "com_planner": {**terrain, **self.planner_overrides, "use_estimated_offset": reactive},
        }

    def velocity_at(self, t_s: float) -> VelocityStep:
        current = VelocityStep(0.0)
        for step in self.velocity_profile:
            if step.t_s <= t_s:
                current = step
        return current

    def arm_pose_at(self, t_s: float) -> ArmPoseStep | None:
        current = None
        for step in self.arm_poses:
            if step.t_s <= t_s:
                current = step
        return current

    def payload_at(self, t_s: float) -> tuple[float, float]:
        current = self.initial_payload_kg
        for step in self.payload_changes:
            if step.t_s <= t_s:
                current = (step.left_kg, step.right_kg)
        return current


def scenario_dir() -> Path:
    return share_dir() / "scenarios"


def available_scenarios() -> list[str]:
    return sorted(p.stem for p in scenario_dir().glob("*.yaml") if p.stem != "arm_poses")


def arm_pose_table() -> dict[str, tuple[float, ...]]:
    with open(scenario_dir() / "arm_poses.yaml", encoding="utf-8") as stream:
        table = yaml.safe_load(stream)
    for name, values in table.items():
        if len(values) != len(ARM_JOINTS):
            raise ConfigError(f"arm_poses.{name}", f"needs {len(ARM_JOINTS)} joint angles, got {len(values)}")
    return {name: tuple(float(v) for v in values) for name, values in table.items()}


def load_scenario(name_or_path: str) -> Scenario:
    """A scenario by name (scenarios/<name>.yaml) or by path to a YAML file of the same format."""
    path = Path(name_or_path)
    if not path.suffix:
        path = scenario_dir() / f"{name_or_path}.yaml"
    if not path.is_file():
        raise ConfigError("scenario", f"no scenario '{name_or_path}'; available: {available_scenarios()}")
    with open(path, encoding="utf-8") as stream:
        data = yaml.safe_load(stream) or {}
    return parse_scenario(path.stem, data, arm_pose_table())


def parse_scenario(name: str, data: dict[str, Any], poses: dict[str, tuple[float, ...]]) -> Scenario:
    known = {"description", "duration_s", "payload_kg", "payload_changes", "arm_poses", "cmd_vel", "terrain", "planner"}
    unknown = set(data) - known
    if unknown:
        raise ConfigError(f"scenario {name}", f"unknown keys {sorted(unknown)}; known: {sorted(known)}")
    duration = float(data.get("duration_s", 0.0))
    if not 0.0 < duration <= 3600.0:
        raise ConfigError(f"scenario {name}.duration_s", f"must be in (0, 3600] s, got {duration}")
    payload = data.get("payload_kg", {})
    initial = (float(payload.get("left", 0.0)), float(payload.get("right", 0.0)))
    velocity = tuple(
        VelocityStep(float(s["t"]), float(s.get("vx", 0.0)), float(s.get("vy", 0.0)), float(s.get("wz", 0.0)))
        for s in data.get("cmd_vel", [])
    )
    arm = []
    for step in data.get("arm_poses", []):
        if step["pose"] not in poses:
            raise ConfigError(f"scenario {name}.arm_poses", f"unknown pose '{step['pose']}'; known: {sorted(poses)}")
        arm.append(ArmPoseStep(float(step["t"]), step["pose"], poses[step["pose"]]))
    changes = tuple(
        PayloadStep(float(s["t"]), float(s["left"]), float(s["right"])) for s in data.get("payload_changes", [])
    )
    for label, times in (("cmd_vel", [s.t_s for s in velocity]), ("arm_poses", [s.t_s for s in arm]),
                         ("payload_changes", [s.t_s for s in changes])):
        if list(times) != sorted(times) or any(t < 0.0 for t in times):
            raise ConfigError(f"scenario {name}.{label}", "times must be non-negative and increasing")
    for mass in (*initial, *(m for s in changes for m in (s.left_kg, s.right_kg))):
        if not 0.0 <= mass <= 30.0:
            raise ConfigError(f"scenario {name}.payload", f"masses must be in [0, 30] kg, got {mass}")
    if any(not np.isfinite([s.vx_mps, s.vy_mps, s.yaw_rate_radps]).all() for s in velocity):
        raise ConfigError(f"scenario {name}.cmd_vel", "velocities must be finite")
    terrain_data = data.get("terrain", {})
    terrain = Terrain(
        step_enabled=bool(terrain_data.get("step_enabled", False)),
        step_x_m=float(terrain_data.get("step_x_m", Terrain.step_x_m)),
        step_height_m=float(terrain_data.get("step_height_m", Terrain.step_height_m)),
    )
    return Scenario(
        name=name,
        description=str(data.get("description", "")),
        duration_s=duration,
        initial_payload_kg=initial,
        velocity_profile=velocity,
        arm_poses=tuple(arm),
        payload_changes=changes,
        terrain=terrain,
        planner_overrides=dict(data.get("planner", {})),
    )
