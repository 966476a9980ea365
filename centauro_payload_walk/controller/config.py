"""Tunable settings of the whole-body controller (Table II weights, task gains, limits), validated.

Default values live only in config/whole_body_controller.yaml (and config/shared.yaml for those every node shares);
`default_config()` reads them from there, so the node and the headless runner start from the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.robot_model import JOINT_GAIN_RANGE, SERVO_GAIN_PARAMETERS, joint_group

NODE_NAME = "whole_body_controller"
# (min, max) of every field; the node's parameter descriptors use the same ranges.
RANGES: dict[str, tuple[float, float]] = {
    "control_period_s": (1e-3, 0.05),
    "weight_com": (1e-6, 1e3),
    "weight_pelvis_orientation": (1e-6, 1e3),
    "weight_legs": (0.0, 1e3),
    "weight_arms": (0.0, 1e3),
    "weight_upper_body": (0.0, 1e3),
    "gain_com": (0.0, 100.0),
    "gain_pelvis_orientation": (0.0, 100.0),
    "gain_legs": (0.0, 100.0),
    "gain_arms": (0.0, 100.0),
    "gain_upper_body": (0.0, 100.0),
    "damping": (1e-10, 1.0),
    "velocity_limit_scale": (0.01, 1.0),
    "reference_timeout_s": (0.005, 10.0),
    "arm_velocity_cap_radps": (0.01, 3.0),
    "alignment_gain": (0.0, 100.0),
    "rocking_damping": (0.0, 5.0),
    "sway_damping": (0.0, 5.0),
    "front_landing_knee_rad": (0.0, 1.2),
    "front_swing_lowering_m": (0.0, 0.1),
    "front_swing_lowering_ramp_s": (0.01, 5.0),
    "early_landing_height_m": (0.0, 0.3),
    "zmp_feedback_gain": (0.0, 20.0),
    "zmp_feedback_highpass_s": (0.01, 10.0),
    "odometry_full_load_n": (0.0, 1e4),
    **dict.fromkeys(SERVO_GAIN_PARAMETERS, JOINT_GAIN_RANGE),
}
GAINS = ("gain_com", "gain_pelvis_orientation", "gain_legs", "gain_arms", "gain_upper_body", "alignment_gain")


@dataclass(frozen=True)
class ControllerConfig:
    """Weights w and gains K [1/s] of x_dot = v_ref + K (x_ref - x) per task, damping lambda, limits.

    Level-1 weights must be positive: a level-1 task with zero weight would still bind level 2 through J_1.
    A gain times the control period must stay below 1, or the discrete feedback would overshoot.
    """

    control_period_s: float  # integration step = the simulator's control tick
    weight_com: float
    weight_pelvis_orientation: float
    weight_legs: float
    weight_arms: float
    weight_upper_body: float
    gain_com: float
    gain_pelvis_orientation: float
    gain_legs: float
    gain_arms: float
    gain_upper_body: float
    damping: float  # lambda of lambda |dq|^2, both levels
    velocity_limit_scale: float  # fraction of the URDF joint velocity limits the QP may use
    reference_timeout_s: float  # a reference older than this (sim time) is stale: hold the posture
    arm_velocity_cap_radps: float  # fastest joint rate of the smoothed arm target
    alignment_gain: float  # [1/s] rate at which the model is moved onto the measured stance feet; 0 = open loop
    rocking_damping: float  # share of the measured roll / pitch rate beyond the commanded one the pelvis turns against
    sway_damping: float  # share of the measured horizontal CoM velocity beyond the commanded one the CoM moves against
    front_landing_knee_rad: float  # front knees kept this bent from lift-off until loaded again, held there; 0 = off
    front_swing_lowering_m: float  # CoM target this far below the plan while a front foot is up or not loaded yet
    front_swing_lowering_ramp_s: float  # time the lowering takes to come in and to go out (rate-limited)
    # a foot loaded again in its planned swing's descent within this of its lift-off height is held there in x, y
    early_landing_height_m: float  # 0 = off (the foot follows the rest of its swing)
    # [1/s] the CoM reference's offset moves at this times the measured CoP's high-passed lead over the plan's ZMP
    zmp_feedback_gain: float  # 0 = off
    zmp_feedback_highpass_s: float  # [s] time constant of the error's high-pass and of the offset's leak
    odometry_full_load_n: float  # a stance foot counts in the leg odometry by its load up to this; 0 = all alike
    # The joints' position servos (config/shared.yaml, the simulator's): stiffness [N m/rad], damping [N m s/rad];
    # a controller restarted mid-walk reads the setpoint its predecessor left from the measured torques with them
    kp_leg: float
    kd_leg: float
    kp_ankle: float
    kd_ankle: float
    kp_wheel: float
    kd_wheel: float
    kp_torso: float
    kd_torso: float
    kp_arm: float
    kd_arm: float
    kp_wrist: float
    kd_wrist: float
    kp_head: float
    kd_head: float

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(item.name, f"must be a finite number, got {value!r}")
            low, high = RANGES[item.name]
            if not low <= value <= high:
                raise ConfigError(item.name, f"must be in [{low:g}, {high:g}], got {value:g}")
            object.__setattr__(self, item.name, float(value))
        for name in GAINS:
            if getattr(self, name) * self.control_period_s >= 1.0:
                raise ConfigError(name, f"gain x control_period_s must be < 1, got {getattr(self, name):g} /s")
        if self.zmp_feedback_highpass_s < self.control_period_s:
            raise ConfigError("zmp_feedback_highpass_s", "must be at least one control period")
        if self.reference_timeout_s < self.control_period_s:
            raise ConfigError("reference_timeout_s", "must be at least one control period")

    def servo_gains(self, joint_names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(kp [N m/rad], kd [N m s/rad]) of each joint's position servo, in the order of `joint_names`."""
        groups = [joint_group(name) for name in joint_names]
        return (np.array([getattr(self, f"kp_{g}") for g in groups]),
                np.array([getattr(self, f"kd_{g}") for g in groups]))

    @classmethod
    def from_parameters(cls, values: dict[str, Any]) -> ControllerConfig:
        """From {parameter name: value}; the names are the field names (config/whole_body_controller.yaml)."""
        missing = [item.name for item in fields(cls) if item.name not in values]
        if missing:
            raise ConfigError(", ".join(missing), "missing")
        return cls(**{item.name: values[item.name] for item in fields(cls)})


def default_parameters() -> dict[str, Any]:
    """The node's parameter defaults (config/shared.yaml overlaid by config/whole_body_controller.yaml)."""
    return parameter_defaults(NODE_NAME)


def default_config() -> ControllerConfig:
    return ControllerConfig.from_parameters(default_parameters())
