"""PlannerConfig: defaults from config/com_planner.yaml, and every rejection the node relies on (core, no ROS)."""

from __future__ import annotations

import pytest

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.planner.config import PARAMETER_RANGES, PlannerConfig, default_parameters


def test_defaults_are_table_iii() -> None:
    cfg = PlannerConfig.from_parameters(default_parameters())
    assert (cfg.sample_time_s, cfg.horizon_steps, cfg.alpha, cfg.beta, cfg.gamma) == (0.1, 20, 1e-6, 1.0, 1.0)
    assert (cfg.w_min, cfg.w_max, cfg.t_swing_s, cfg.t_contact_s) == (0.10, 0.80, 1.0, 0.5)
    assert cfg.use_estimated_offset
    assert cfg.stance_duration_s == pytest.approx(5.0)
    # node only: the lockstep wait and the liveness of its inputs (degraded modes)
    assert set(default_parameters()) == set(PARAMETER_RANGES) | {"input_wait_s", "estimate_missed_periods",
                                                                "controller_missed_periods", "held_replan_periods"}


@pytest.mark.parametrize(
    ("changes", "culprit"),
    [
        ({"alpha": -1e-6}, "alpha"),
        ({"beta": -1.0}, "beta"),
        ({"gamma": -0.1}, "gamma"),
        ({"alpha": 0.0, "beta": 0.0, "gamma": 0.0}, "alpha"),
        ({"w_min": -0.01}, "w_min"),
        ({"w_max": 1.2}, "w_max"),
        ({"w_min": 0.2, "w_max": 0.2}, "w_min"),
        ({"w_min": 0.26}, "w_min"),  # four stance feet need 4 w_min <= 1
        ({"w_min": 0.05, "w_max": 0.3}, "w_max"),  # three stance feet need 3 w_max >= 1
        ({"horizon_steps": 2}, "horizon_steps"),
        ({"horizon_steps": 500}, "horizon_steps"),
        ({"horizon_steps": 5, "sample_time_s": 0.05}, "horizon_steps"),  # 0.25 s horizon
        ({"sample_time_s": 0.0}, "sample_time_s"),
        ({"sample_time_s": 0.15, "horizon_steps": 20}, "sample_time_s"),  # longer than the replanning period
        ({"horizon_steps": 17}, "horizon_steps"),  # 1.7 s < t_s + t_c + 0.25 s
        ({"t_swing_s": 2.0, "horizon_steps": 25}, "horizon_steps"),  # the shortest horizon grows with the stride
        ({"t_swing_s": 2.5, "horizon_steps": 40}, "t_swing_s"),
        ({"t_contact_s": 0.2}, "t_contact_s"),
        ({"t_swing_s": 0.0}, "t_swing_s"),
        ({"com_height_m": 2.0}, "com_height_m"),
        ({"nominal_foot_front_x_m": 0.2, "nominal_foot_hind_x_m": 0.05}, "nominal_foot_front_x_m"),
        ({"backward_front_foot_shift_m": 0.25}, "backward_front_foot_shift_m"),
        ({"nominal_foot_front_x_m": 0.3, "backward_front_foot_shift_m": 0.15}, "backward_front_foot_shift_m"),
        ({"nominal_foot_front_x_m": 0.4, "nominal_foot_hind_x_m": 0.05, "backward_front_foot_shift_m": 0.1},
         "backward_front_foot_shift_m"),  # backwards the front feet would be 0.25 m ahead of the hind
        ({"front_reach_ahead_m": -0.1}, "front_reach_ahead_m"),
        ({"front_reach_ahead_m": 2.0}, "front_reach_ahead_m"),
        ({"front_reach_ahead_m": float("nan")}, "front_reach_ahead_m"),
        ({"horizon_steps": 20.0}, "horizon_steps"),  # wrong type
        ({"use_estimated_offset": 1}, "use_estimated_offset"),
        ({"alpha": float("nan")}, "alpha"),
    ],
)
def test_invalid_values_are_rejected_naming_the_parameter(changes: dict[str, object], culprit: str) -> None:
    values = default_parameters()
    values.update(changes)
    with pytest.raises(ConfigError) as error:
        PlannerConfig.from_parameters(values)
    assert error.value.field == culprit
    assert error.value.reason


@pytest.mark.parametrize(
    "changes",
    [
        {"w_min": 0.25, "w_max": 0.34},
        {"w_min": 0.0},
        {"gamma": 0.0},
        {"horizon_steps": 18},
        {"horizon_steps": 80},
        {"sample_time_s": 0.05, "horizon_steps": 40},
        {"t_swing_s": 2.0, "t_contact_s": 2.0, "horizon_steps": 43},
    ],
)
def test_edge_values_are_accepted(changes: dict[str, object]) -> None:
    values = default_parameters()
    values.update(changes)
    PlannerConfig.from_parameters(values)


def test_missing_parameter_is_named() -> None:
    values = default_parameters()
    del values["beta"]
    with pytest.raises(ConfigError, match="beta"):
        PlannerConfig.from_parameters(values)
