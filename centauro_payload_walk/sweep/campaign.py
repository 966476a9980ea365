"""A campaign file (YAML) as validated, frozen data, and its expansion into cases (ROS-free).

    name: capacity                   # optional, default: the file's stem
    scenario: test-1                 # the base scenario (name or path to a scenario YAML)
    duration_s: 30                   # optional, default: the scenario's duration
    sample: grid                     # grid (every combination) or random
    samples: 20                      # random only: number of cases
    sample_seed: 0                   # random only: the sampler's seed (same seed = same cases)
    parameters:                      # name -> list of values (grid axis / random choice) or {min, max} (random)
      payload_per_hand_kg: [5, 10, 15]
      gamma: [0.0, 1.0]
      mode: [reactive, nominal]
      seed: [0, 1]

Every parameter name is one of PARAMETERS; every value is checked against its range here, and every case's node
configuration is built once (PlannerConfig, EstimatorConfig, SimConfig), so a bad file fails before anything runs
with one CampaignError naming the field.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.estimator.config import PRESETS, EstimatorConfig
from centauro_payload_walk.planner.config import PARAMETER_RANGES, PlannerConfig
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.scenario import ArmPoseStep, Scenario, VelocityStep, arm_pose_table, load_scenario
from centauro_payload_walk.terrain import Terrain

MAX_CASES = 100_000
MODES = ("reactive", "nominal")
SAMPLINGS = ("grid", "random")


class CampaignError(ConfigError):
    """A campaign file is malformed; `field` names the culprit (e.g. "parameters.gamma[1]")."""


def _number(low: float, high: float, integer: bool = False) -> Callable[[Any], Any]:
    def check(value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"must be a number, got {value!r}")
        if integer and value != int(value):
            raise ValueError(f"must be an integer, got {value!r}")
        if not low <= value <= high:
            raise ValueError(f"must be in [{low:g}, {high:g}], got {value!r}")
        return int(value) if integer else float(value)
    return check


def _choice(options: Callable[[], tuple[str, ...]]) -> Callable[[Any], Any]:
    def check(value: Any) -> Any:
        if value not in options():
            raise ValueError(f"must be one of {list(options())}, got {value!r}")
        return str(value)
    return check


def _planner_range(name: str) -> Callable[[Any], Any]:
    _, low, high, _ = PARAMETER_RANGES[name]
    assert low is not None and high is not None
    return _number(low, high)


# name -> (what it sets, value check). Numbers in SI units as the names say.
PARAMETERS: dict[str, tuple[str, Callable[[Any], Any]]] = {
    "payload_per_hand_kg": ("scenario: both hands' payload from the start", _number(0.0, 30.0)),
    "payload_left_kg": ("scenario: left hand's payload from the start", _number(0.0, 30.0)),
    "payload_right_kg": ("scenario: right hand's payload from the start", _number(0.0, 30.0)),
    "arm_pose": ("scenario: the arm pose throughout (scenarios/arm_poses.yaml)",
                 _choice(lambda: tuple(arm_pose_table()))),
    "step_height_m": ("scenario: terrain step height; 0 = flat ground", _number(0.0, 0.3)),
    "step_x_m": ("scenario: x of the step's front edge", _number(-5.0, 20.0)),
    "vx_mps": ("scenario: every non-zero forward command of the velocity profile", _number(-0.2, 0.2)),
    "alpha": ("com_planner alpha", _planner_range("alpha")),
    "beta": ("com_planner beta", _planner_range("beta")),
    "gamma": ("com_planner gamma", _planner_range("gamma")),
    "w_min": ("com_planner w_min", _planner_range("w_min")),
    "w_max": ("com_planner w_max", _planner_range("w_max")),
    "preset": ("com_estimator Q/R preset", _choice(lambda: tuple(PRESETS))),
    "mode": ("reactive (planner uses c_e) or nominal", _choice(lambda: MODES)),
    "seed": ("sim_bridge seed (the torque noise's random generator)", _number(0, 2**31 - 1, integer=True)),
    "torque_noise_std_nm": ("sim_bridge torque_noise_std: measured-torque noise", _number(0.0, 50.0)),
}
_PLANNER = ("alpha", "beta", "gamma", "w_min", "w_max")


@dataclass(frozen=True)
class Range:
    """A random-sampling range {min, max} (uniform)."""

    low: float
    high: float


@dataclass(frozen=True)
class Case:
    """One run of a campaign: the base scenario, the duration and the parameter values."""

    scenario: str
    duration_s: float
    inputs: tuple[tuple[str, Any], ...]  # (name, value) in the campaign's parameter order

    @property
    def case_id(self) -> str:
        """Stable over runs, machines and campaigns: a hash of the inputs only."""
        canonical = json.dumps({"scenario": self.scenario, "duration_s": self.duration_s,
                                "inputs": dict(sorted(self.inputs))}, sort_keys=True)
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]

    @property
    def values(self) -> dict[str, Any]:
        return dict(self.inputs)

    @property
    def reactive(self) -> bool:
        return self.values.get("mode", "reactive") == "reactive"

    def overrides(self) -> dict[str, dict[str, Any]]:
        """Node parameter overrides for the headless runner's RunConfig (node name -> {parameter: value})."""
        values = self.values
        overrides: dict[str, dict[str, Any]] = {
            "com_planner": {name: values[name] for name in _PLANNER if name in values},
            "com_estimator": {"preset": values["preset"]} if "preset" in values else {},
            "sim_bridge": ({"torque_noise_std": values["torque_noise_std_nm"]}
                           if "torque_noise_std_nm" in values else {}),
        }
        return {node: params for node, params in overrides.items() if params}

    @property
    def seed(self) -> int:
        return int(self.values.get("seed", 0))

    def build_scenario(self, base: Scenario) -> Scenario:
        """The base scenario with this case's scenario parameters applied."""
        v = self.values
        left = v.get("payload_left_kg", v.get("payload_per_hand_kg", base.initial_payload_kg[0]))
        right = v.get("payload_right_kg", v.get("payload_per_hand_kg", base.initial_payload_kg[1]))
        scenario = replace(base, initial_payload_kg=(float(left), float(right)), duration_s=self.duration_s)
        if "arm_pose" in v:
            pose = ArmPoseStep(0.0, v["arm_pose"], arm_pose_table()[v["arm_pose"]])
            scenario = replace(scenario, arm_poses=(pose,))
        if "step_height_m" in v or "step_x_m" in v:
            height = float(v.get("step_height_m", base.terrain.step_height_m if base.terrain.step_enabled else 0.0))
            terrain = Terrain(step_enabled=height > 0.0, step_x_m=float(v.get("step_x_m", base.terrain.step_x_m)),
                              step_height_m=height if height > 0.0 else Terrain.step_height_m)
            scenario = replace(scenario, terrain=terrain)
        if "vx_mps" in v:
            scenario = replace(scenario, velocity_profile=tuple(
                replace(step, vx_mps=float(v["vx_mps"])) if step.vx_mps != 0.0 else step
                for step in base.velocity_profile) or (VelocityStep(0.0, float(v["vx_mps"])),))
        return scenario


@dataclass(frozen=True)
class Campaign:
    name: str
    scenario: str
    duration_s: float | None
    sample: str
    parameters: tuple[tuple[str, tuple[Any, ...] | Range], ...]  # grid/choice values, or a random range
    samples: int = 0
    sample_seed: int = 0
    source: str = ""

    def __post_init__(self) -> None:
        if not self.name or not all(c.isalnum() or c in "-_." for c in self.name):
            raise CampaignError("name", f"must be non-empty letters, digits, '-', '_', '.', got {self.name!r}")
        if self.sample not in SAMPLINGS:
            raise CampaignError("sample", f"must be one of {list(SAMPLINGS)}, got {self.sample!r}")
        if self.duration_s is not None and not 0.0 < self.duration_s <= 3600.0:
            raise CampaignError("duration_s", f"must be in (0, 3600] s, got {self.duration_s}")
        if self.sample == "random" and not 1 <= self.samples <= MAX_CASES:
            raise CampaignError("samples", f"random sampling needs samples in [1, {MAX_CASES}], got {self.samples}")
        names = [name for name, _ in self.parameters]
        if "payload_per_hand_kg" in names and {"payload_left_kg", "payload_right_kg"} & set(names):
            raise CampaignError("parameters", "payload_per_hand_kg excludes payload_left_kg / payload_right_kg")

    @property
    def base_scenario(self) -> Scenario:
        return load_scenario(self.scenario)

    @cached_property
    def cases(self) -> tuple[Case, ...]:
        """Every case, in a deterministic order (grid: the parameters' order; random: the sampler's); expanded and
        checked once, at parse time, so what runs is what was validated."""
        base = self.base_scenario
        duration = float(self.duration_s if self.duration_s is not None else base.duration_s)
        names = [name for name, _ in self.parameters]
        if self.sample == "grid":
            axes = [values for _, values in self.parameters if not isinstance(values, Range)]
            combos = list(itertools.product(*axes))
        else:
            rng = np.random.default_rng(self.sample_seed)
            combos = [tuple(_draw(rng, name, spec) for name, spec in self.parameters) for _ in range(self.samples)]
        if len(combos) > MAX_CASES:
            raise CampaignError("parameters", f"{len(combos)} cases, more than {MAX_CASES}")
        cases = [Case(self.scenario, duration, tuple(zip(names, combo))) for combo in combos]
        for case in cases:
            _check_case(case, base)
        return tuple(cases)


def _draw(rng: np.random.Generator, name: str, spec: Any) -> Any:
    if isinstance(spec, Range):
        value = rng.uniform(spec.low, spec.high)
        return int(round(value)) if name == "seed" else round(float(value), 6)
    return spec[int(rng.integers(len(spec)))]


def _check_case(case: Case, base: Scenario) -> None:
    """Builds the case's scenario and node configurations, as the runner will: a clash fails now."""
    try:
        case.build_scenario(base)
        overrides = case.overrides()
        planner = {**parameter_defaults("com_planner"), **base.planner_overrides, **overrides.get("com_planner", {})}
        PlannerConfig.from_parameters(planner)
        EstimatorConfig.from_parameters({**parameter_defaults("com_estimator"), **overrides.get("com_estimator", {})})
    except ConfigError as err:
        fields = ", ".join(f"{k}={v!r}" for k, v in case.inputs)
        raise CampaignError("parameters", f"case ({fields}) is invalid: {err}") from None


def parse_campaign(data: Any, name: str = "campaign", source: str = "") -> Campaign:
    """A Campaign from the YAML document `data`; CampaignError names the first bad field."""
    if not isinstance(data, Mapping):
        raise CampaignError("campaign", f"must be a mapping of keys, got {type(data).__name__}")
    known = {"name", "scenario", "duration_s", "sample", "samples", "sample_seed", "parameters"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise CampaignError(str(unknown[0]), f"unknown key; known: {sorted(known)}")
    if "scenario" not in data:
        raise CampaignError("scenario", "missing (a scenario name such as test-1, or a path)")
    scenario = data["scenario"]
    try:
        load_scenario(str(scenario))
    except ConfigError as err:
        raise CampaignError("scenario", err.reason) from None
    sample = data.get("sample", "grid")
    parameters = data.get("parameters")
    if not isinstance(parameters, Mapping) or not parameters:
        raise CampaignError("parameters", "must be a non-empty mapping of parameter name -> values")
    specs: list[tuple[str, tuple[Any, ...] | Range]] = []
    for key, raw in parameters.items():
        field = f"parameters.{key}"
        if key not in PARAMETERS:
            raise CampaignError(field, f"unknown parameter; known: {sorted(PARAMETERS)}")
        check = PARAMETERS[key][1]
        if isinstance(raw, Mapping):
            if sample != "random":
                raise CampaignError(field, "a {min, max} range needs sample: random (grid takes a list of values)")
            if set(raw) != {"min", "max"}:
                raise CampaignError(field, f"a range has exactly the keys min and max, got {sorted(raw)}")
            try:
                low, high = check(raw["min"]), check(raw["max"])
            except ValueError as err:
                raise CampaignError(field, str(err)) from None
            if isinstance(low, str) or not low <= high:
                raise CampaignError(field, f"needs numbers with min <= max, got {raw['min']!r}, {raw['max']!r}")
            specs.append((str(key), Range(float(low), float(high))))
            continue
        values = raw if isinstance(raw, list) else [raw]
        if not values:
            raise CampaignError(field, "needs at least one value")
        checked = []
        for i, value in enumerate(values):
            try:
                checked.append(check(value))
            except ValueError as err:
                raise CampaignError(f"{field}[{i}]", str(err)) from None
        specs.append((str(key), tuple(checked)))
    try:
        duration = None if data.get("duration_s") is None else float(data["duration_s"])
        samples, sample_seed = int(data.get("samples", 0)), int(data.get("sample_seed", 0))
    except (TypeError, ValueError) as err:
        raise CampaignError("duration_s / samples / sample_seed", f"must be numbers: {err}") from None
    campaign = Campaign(name=str(data.get("name", name)), scenario=str(scenario), duration_s=duration,
                        sample=str(sample), parameters=tuple(specs),
                        samples=samples, sample_seed=sample_seed, source=source)
    _ = campaign.cases  # every case's configuration is built once: a clash fails here, naming the case
    return campaign


def load_campaign(path: Path | str) -> Campaign:
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as stream:
            data = yaml.safe_load(stream)
    except OSError as err:
        raise CampaignError("campaign", f"cannot read {path}: {err.strerror or err}") from None
    except yaml.YAMLError as err:
        raise CampaignError("campaign", f"{path} is not valid YAML: {err}") from None
    return parse_campaign(data, path.stem, str(path))
