"""EstimatorConfig: paper presets, YAML defaults and rejection of bad values (ROS-free)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from centauro_payload_walk.controller.config import default_config as controller_default_config
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.estimator.com_estimator import contact_thresholds
from centauro_payload_walk.estimator.config import (
    CUSTOM_PRESET,
    PRESETS,
    EstimatorConfig,
    default_config,
    default_parameters,
)


def test_default_is_param_1_table_i() -> None:
    config = default_config()
    assert config.preset == "param-1"
    assert config.process_noise_diag == (1e-8, 1e-8, 1e-4, 1e-4, 1e-8, 1e-8)
    assert config.measurement_noise_diag == (1e-6, 1e-6, 1e-2, 1e-2)
    assert config.period_s == pytest.approx(0.01)
    # The YAML's explicit diagonals are Table I too, so switching to "custom" starts from the paper values.
    assert tuple(default_parameters()["q_diag"]) == config.process_noise_diag
    assert tuple(default_parameters()["r_diag"]) == config.measurement_noise_diag


def test_the_leg_odometry_load_weight_reaches_the_base_state_the_controllers_value() -> None:
    shared = controller_default_config().odometry_full_load_n
    assert shared > 0.0 and contact_thresholds(default_config()).odometry_full_load_n == shared  # config/shared.yaml
    config = EstimatorConfig.from_parameters(default_parameters() | {"odometry_full_load_n": 0.0})
    assert contact_thresholds(config).odometry_full_load_n == 0.0


def test_presets_change_only_the_documented_entries() -> None:
    q1, r1 = PRESETS["param-1"]
    q2, r2 = PRESETS["param-2"]
    q3, r3 = PRESETS["param-3"]
    assert q2[:4] == q1[:4] and q2[4:] == (1e-6, 1e-6) and r2 == r1
    assert q3 == q1 and r3[:2] == r1[:2] and r3[2:] == (1e-4, 1e-4)


def test_named_preset_overrides_explicit_diagonals_custom_uses_them() -> None:
    explicit = replace(default_config(), q_diag=(1.0,) * 6, r_diag=(2.0,) * 4)
    assert replace(explicit, preset="param-2").process_noise_diag == PRESETS["param-2"][0]
    custom = replace(explicit, preset=CUSTOM_PRESET)
    assert custom.process_noise_diag == (1.0,) * 6 and custom.measurement_noise_diag == (2.0,) * 4


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"q_diag": (1e-8,) * 5}, "q_diag"),
        ({"r_diag": (1e-6,) * 5}, "r_diag"),
        ({"q_diag": (1e-8,) * 5 + (0.0,)}, "q_diag"),
        ({"r_diag": (1e-6, -1e-6, 1e-2, 1e-2)}, "r_diag"),
        ({"r_diag": (1e-6, math.nan, 1e-2, 1e-2)}, "r_diag"),
        ({"preset": "param-4"}, "preset"),
        ({"com_height_m": 0.0}, "com_height_m"),
        ({"contact_force_off_n": 200.0}, "contact_force_off_n"),
        ({"contact_base_row_weight": 1.5}, "contact_base_row_weight"),
        ({"max_imu_age_s": math.inf}, "max_imu_age_s"),
        ({"odometry_full_load_n": -1.0}, "odometry_full_load_n"),
    ],
)
def test_bad_values_are_rejected_naming_the_field(change: dict[str, object], field: str) -> None:
    parameters = default_parameters() | change
    with pytest.raises(ConfigError) as err:
        EstimatorConfig.from_parameters(parameters)
    assert err.value.field == field


def test_missing_or_mistyped_parameter_is_a_config_error() -> None:
    parameters = default_parameters()
    del parameters["com_height_m"]
    with pytest.raises(ConfigError, match="com_height_m"):
        EstimatorConfig.from_parameters(parameters)
    with pytest.raises(ConfigError):
        EstimatorConfig.from_parameters(default_parameters() | {"q_diag": 1e-8})
    with pytest.raises(ConfigError):
        EstimatorConfig.from_parameters(default_parameters() | {"q_diag": ["a"] * 6})
