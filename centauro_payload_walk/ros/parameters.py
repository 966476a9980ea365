"""Parameters as one frozen config: descriptors with ranges, validate-only on-set, apply on post-set.

Defaults come from config/<node>.yaml (the one source of truth); `--params-file` overrides them as usual.
A set of several parameters is validated as one candidate config, so multi-parameter sets are atomic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.resources import parameter_defaults

ConfigT = TypeVar("ConfigT")


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, what it means (with unit), and its range (None = unbounded)."""

    name: str
    description: str
    min_value: float | None = None
    max_value: float | None = None
    read_only: bool = False

    def descriptor(self, default: Any) -> ParameterDescriptor:
        descriptor = ParameterDescriptor(name=self.name, description=self.description, read_only=self.read_only)
        if self.min_value is not None and self.max_value is not None:
            if isinstance(default, bool):
                pass
            elif isinstance(default, int):
                descriptor.integer_range = [
                    IntegerRange(from_value=int(self.min_value), to_value=int(self.max_value), step=0)
                ]
            elif isinstance(default, float):
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(self.min_value), to_value=float(self.max_value), step=0.0)
                ]
        return descriptor


class ConfigParameters(Generic[ConfigT]):
    """Declares `specs` on `node` and keeps `self.config` = build(values) in sync with them.

    The defaults are config/shared.yaml overlaid by config/<config_name>.yaml: the node's own name, not its runtime
    one (`-r __node:=left_planner` or a launch `name=` renames the node, not its defaults).

    `build` turns a {name: value} dict into the node's frozen config and raises ConfigError to reject.
    `on_applied` runs after a successful set with the new config (e.g. to hand it to the core).
    """

    def __init__(
        self,
        node: Node,
        config_name: str,
        specs: Sequence[ParamSpec],
        build: Callable[[dict[str, Any]], ConfigT],
        on_applied: Callable[[ConfigT], None] | None = None,
    ) -> None:
        self._node = node
        self._build = build
        self._on_applied = on_applied
        defaults = parameter_defaults(config_name)  # shared keys a node does not declare are simply unused
        missing = [spec.name for spec in specs if spec.name not in defaults]
        if missing:
            raise ConfigError(", ".join(missing), f"no default in config/{config_name}.yaml")
        for spec in specs:
            node.declare_parameter(spec.name, defaults[spec.name], spec.descriptor(defaults[spec.name]))
        self._names = tuple(spec.name for spec in specs)
        self.config: ConfigT = build(self.values())  # a bad --params-file fails at start-up, loudly
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def values(self) -> dict[str, Any]:
        return {name: self._node.get_parameter(name).value for name in self._names}

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        candidate = self.values()
        candidate.update({p.name: p.value for p in parameters if p.name in candidate})
        try:
            self._build(candidate)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply(self, parameters: list[Parameter]) -> None:
        if not any(p.name in self._names for p in parameters):
            return
        self.config = self._build(self.values())
        if self._on_applied is not None:
            self._on_applied(self.config)
