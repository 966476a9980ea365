"""The CoM planner's configuration (paper Sec. III-A, Table III) and its parameter ranges (ROS-free).

Default values live only in config/com_planner.yaml; `default_config()` reads them from there, so the node and
the headless runner start from the same numbers. `PARAMETER_RANGES` is the one table of ranges: the node turns it
into parameter descriptors and `PlannerConfig` enforces it, so a value the node would reject never reaches the core.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import yaml

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.resources import config_file
from centauro_payload_walk.robot_model import GRAVITY_MPS2

NODE_NAME = "com_planner"
REPLAN_PERIOD_S = 0.1  # MPC at 10 Hz of sim time (paper Fig. 2)
REFERENCE_PERIOD_S = 0.01  # references at 100 Hz
# A node's first joint state later than this (sim time): it joins a running graph (restarted), not the start
JOINING_AFTER_S = 2.0 * REFERENCE_PERIOD_S
# A planner joining a running graph starts from the estimated pelvis; if none comes for this long (sim time), from
# the controller's model pelvis instead: a restarted estimator that has not joined yet waits for this planner's
# reference, and the two waited for each other for good (measured, docs/faults_history.md)
JOIN_WAIT_FOR_ESTIMATE_S = 1.0
# Eqs. (1)-(6) have no terminal constraint: a horizon that does not reach well into the four-feet phase after the
# swing it sees lets the unstable LIPM mode grow unnoticed and the plan diverges (found by simulation: one stride
# + 0.25 s holds for the gaits in range; one stride alone, or T > 0.1 s, can diverge at full step length).
HORIZON_MARGIN_S = 0.25  # N T >= t_s + t_c + this
MAX_HORIZON_S = 8.0
MIN_FOOT_FRONT_X_M = 0.2  # also walking backwards (backward_front_foot_shift_m)

# parameter name -> (field, min, max, description). Booleans have no range (None).
PARAMETER_RANGES: dict[str, tuple[str, float | None, float | None, str]] = {
    "alpha": ("alpha", 0.0, 1.0e3, "jerk weight alpha of eq. (4) [s^6/m^2 per step]"),
    "beta": ("beta", 0.0, 1.0e3, "ZMP-to-stance-centre weight beta of eq. (4) [1/m^2]"),
    "gamma": ("gamma", 0.0, 1.0e3, "pelvis-to-all-feet-centre weight gamma of eq. (4) [1/m^2]"),
    "w_min": ("w_min", 0.0, 1.0, "lower bound of the vertex weights, eq. (5); need 4 w_min <= 1"),
    "w_max": ("w_max", 0.0, 1.0, "upper bound of the vertex weights, eq. (5); need 3 w_max >= 1"),
    "w_min_tipping": ("w_min_tipping", 0.0, 1.0, "lower bound of the weight of the swinging leg's diagonal partner "
                      "(the foot a tip over the diagonal would lift): the ZMP's margin inside that diagonal as a share "
                      "of the foot's distance from it (w_min if lower); max(w_min, w_min_tipping) + 2 w_min <= 1"),
    "use_estimated_offset": ("use_estimated_offset", None, None, "true = reactive mode (c_e from the estimator), "
                             "false = nominal mode (c_e = 0)"),
    "backward_crawl": ("backward_crawl", None, None, "true = walking backwards (vx < 0) the crawl order has front "
                       "and hind swapped, LH RF RH LF (planner.gait); false = the paper's LF RH RF LH always"),
    "backward_ramp_s": ("backward_ramp_s", 0.0, 20.0, "walking backwards, the gait frame's speed ramps linearly up to "
                        "the command over this long after walking starts or the command reverses [s]; 0 = at once"),
    "backward_contact_zmp_blend": ("backward_contact_zmp_blend", 0.0, 1.0, "walking backwards, in a four-feet phase "
                                  "eq. (4)'s ZMP reference is blended by this share with the line from the centre of "
                                  "the swing before's three stance feet to the swing after's; 0 = the paper's (the "
                                  "four feet's centre)"),
    "backward_front_foot_shift_m": ("backward_front_foot_shift_m", 0.0, 0.2, "walking backwards, the front feet's "
                                    "mid-stance x (nominal_foot_front_x_m) is this much further back, so that the "
                                    "front foot that lifts next is still within its leg's reach [m]; 0 = as forward"),
    "front_reach_ahead_m": ("front_reach_ahead_m", 0.0, 1.5, "walking forward, the pelvis that eq. (4)'s gamma term "
                            "aims at is moved forward, late in a front swing, to at most this far behind the "
                            "swinging foot's foothold along the heading at its planned touchdown (and one MPC step "
                            "after), to bring the bent front leg nearer its reach there [m]; 0 = off (the paper's "
                            "all-feet centre)"),
    "horizon_steps": ("horizon_steps", 5, 100, "MPC horizon N [steps]; t_s + t_c + 0.25 s <= N T <= 8 s"),
    "sample_time_s": ("sample_time_s", 0.02, 0.1, "MPC step T [s]; at most the 0.1 s replanning period (longer "
                      "steps leave the plan diverging)"),
    "t_swing_s": ("t_swing_s", 0.5, 2.0, "swing phase t_s of one stride [s]"),
    "t_contact_s": ("t_contact_s", 0.3, 2.0, "four-feet contact phase t_c of one stride [s] (the ZMP crosses a "
                    "diagonal in it)"),
    "max_step_length_m": ("max_step_length_m", 0.05, 0.6, "farthest a foot moves per swing [m]; faster commands "
                          "are scaled down (all three components alike) to this"),
    "max_lateral_step_m": ("max_lateral_step_m", 0.05, 0.6, "farthest a foot moves sideways (pelvis y) per swing "
                           "[m]; a faster sideways command is scaled down (all three components alike) to this"),
    "step_height_m": ("step_height_m", 0.02, 0.3, "swing apex above the higher of lift-off and touchdown [m]"),
    "com_height_m": ("com_height_m", 0.4, 1.0, "CoM height h above the stance feet, omega = sqrt(g / h) [m]"),
    "nominal_foot_front_x_m": ("foot_front_x_m", MIN_FOOT_FRONT_X_M, 0.8,
                               "front feet x in the pelvis frame at mid-stance [m]"),
    "nominal_foot_hind_x_m": ("foot_hind_x_m", -0.6, 0.1, "hind feet x in the pelvis frame at mid-stance [m]"),
    "nominal_foot_half_width_m": ("foot_half_width_m", 0.15, 0.6, "feet |y| in the pelvis frame at mid-stance [m]"),
}


@dataclass(frozen=True)
class PlannerConfig:
    """Validated planner settings; every field is a node parameter (see PARAMETER_RANGES for names)."""

    alpha: float
    beta: float
    gamma: float
    w_min: float
    w_max: float
    w_min_tipping: float
    use_estimated_offset: bool
    backward_crawl: bool
    backward_ramp_s: float
    backward_contact_zmp_blend: float
    backward_front_foot_shift_m: float
    front_reach_ahead_m: float
    horizon_steps: int
    sample_time_s: float
    t_swing_s: float
    t_contact_s: float
    max_step_length_m: float
    max_lateral_step_m: float
    step_height_m: float
    com_height_m: float
    foot_front_x_m: float
    foot_hind_x_m: float
    foot_half_width_m: float

    def __post_init__(self) -> None:
        for name, (field_name, low, high, _) in PARAMETER_RANGES.items():
            if low is None or high is None:
                continue
            value = getattr(self, field_name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ConfigError(name, f"must be in [{low}, {high}], got {value}")
        if self.alpha + self.beta + self.gamma <= 0.0:
            raise ConfigError("alpha", "alpha, beta and gamma are all zero: the QP has no cost")
        if self.w_min >= self.w_max:
            raise ConfigError("w_min", f"must be below w_max ({self.w_max}), got {self.w_min}")
        # A convex combination of k stance feet with weights in [w_min, w_max] exists iff k w_min <= 1 <= k w_max;
        # the crawl has 3 or 4 stance feet.
        if 4.0 * self.w_min > 1.0:
            raise ConfigError("w_min", f"4 w_min must be <= 1 (four stance feet), got w_min = {self.w_min}")
        if 3.0 * self.w_max < 1.0:
            raise ConfigError("w_max", f"3 w_max must be >= 1 (three stance feet), got w_max = {self.w_max}")
        if self.w_min_tipping > self.w_max:
            raise ConfigError("w_min_tipping", f"must be <= w_max ({self.w_max}), got {self.w_min_tipping}")
        if self.tipping_weight_bound + 2.0 * self.w_min > 1.0:
            raise ConfigError("w_min_tipping", f"max(w_min, w_min_tipping) + 2 w_min must be <= 1 (three stance "
                              f"feet), got w_min_tipping = {self.w_min_tipping}, w_min = {self.w_min}")
        horizon_s = self.horizon_steps * self.sample_time_s
        shortest = self.stride_s + HORIZON_MARGIN_S
        if not shortest - 1e-9 <= horizon_s <= MAX_HORIZON_S + 1e-9:
            raise ConfigError(
                "horizon_steps",
                f"horizon N * T = {self.horizon_steps} * {self.sample_time_s} = {horizon_s:.3f} s must be in "
                f"[t_s + t_c + {HORIZON_MARGIN_S} = {shortest:.3f}, {MAX_HORIZON_S}] s",
            )
        if self.foot_front_x_m - self.foot_hind_x_m < 0.3:
            raise ConfigError("nominal_foot_front_x_m", "front and hind feet must be at least 0.3 m apart")
        backward_front_x_m = self.foot_front_x_m - self.backward_front_foot_shift_m
        if backward_front_x_m < MIN_FOOT_FRONT_X_M or backward_front_x_m - self.foot_hind_x_m < 0.3:
            raise ConfigError("backward_front_foot_shift_m", f"walking backwards the front feet would be at x = "
                              f"{backward_front_x_m:.3f} m, below the front feet's range or within 0.3 m of the hind")

    def backward_footing(self) -> PlannerConfig:
        """This configuration with the nominal footholds of walking backwards (the front feet
        backward_front_foot_shift_m further back, the stance centre with them)."""
        return replace(self, foot_front_x_m=self.foot_front_x_m - self.backward_front_foot_shift_m,
                       backward_front_foot_shift_m=0.0)

    @property
    def tipping_weight_bound(self) -> float:
        """Lower bound of the swinging leg's diagonal partner's weight: w_min_tipping, never below w_min."""
        return max(self.w_min, self.w_min_tipping)

    @property
    def omega_radps(self) -> float:
        """LIPM natural frequency w = sqrt(g / h)."""
        return math.sqrt(GRAVITY_MPS2 / self.com_height_m)

    @property
    def stride_s(self) -> float:
        return self.t_swing_s + self.t_contact_s

    @property
    def stance_duration_s(self) -> float:
        """How long a foot stays down between two of its swings: the other three swings and four contact phases."""
        return 4.0 * self.stride_s - self.t_swing_s

    @property
    def stance_centre_xy_m(self) -> np.ndarray:
        """(2,) The point of the pelvis above the centre of its nominal footholds, in the pelvis frame.

        The paper's gamma term pulls "the geometric centre of the pelvis" over the all-feet centre so that the legs
        are evenly stretched. For CENTAURO the legs are evenly stretched (at their nominal offsets) when this point,
        not the hip centre (the pelvis frame origin), is over the feet: the nominal footholds are 0.127 m ahead of
        the hips. With the hip centre, beta and gamma disagree by that much at standstill and the planned CoM sits
        6 cm ahead of the support centre even without payload, which tips the crawl forward on every front swing.
        """
        return np.array([(self.foot_front_x_m + self.foot_hind_x_m) / 2.0, 0.0])

    def nominal_foot_xy_m(self, leg: str) -> tuple[float, float]:
        """The leg's mid-stance contact point in the pelvis frame."""
        x = self.foot_front_x_m if leg[1] == "f" else self.foot_hind_x_m
        y = self.foot_half_width_m if leg[0] == "l" else -self.foot_half_width_m
        return x, y

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> PlannerConfig:
        """From the node's parameter values (names as in PARAMETER_RANGES / config/com_planner.yaml)."""
        fields: dict[str, Any] = {}
        for name, (field_name, low, _, _) in PARAMETER_RANGES.items():
            if name not in values:
                raise ConfigError(name, "missing")
            value = values[name]
            if low is None:
                if not isinstance(value, bool):
                    raise ConfigError(name, f"must be a bool, got {value!r}")
                fields[field_name] = value
            elif field_name == "horizon_steps":
                if isinstance(value, bool) or not isinstance(value, int):
                    raise ConfigError(name, f"must be an integer, got {value!r}")
                fields[field_name] = value
            else:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ConfigError(name, f"must be a number, got {value!r}")
                fields[field_name] = float(value)
        return cls(**fields)


def default_parameters() -> dict[str, Any]:
    """The `ros__parameters` of config/com_planner.yaml."""
    with open(config_file(NODE_NAME), encoding="utf-8") as stream:
        document = yaml.safe_load(stream) or {}
    return dict(document[NODE_NAME]["ros__parameters"])


def default_config() -> PlannerConfig:
    return PlannerConfig.from_parameters(default_parameters())
