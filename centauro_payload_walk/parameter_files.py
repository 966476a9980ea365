"""ROS 2 parameter files read, merged and written the way rcl and rclpy treat them (ROS-free).

How rcl 9.2 (Jazzy) and rclpy 7.1 resolve parameter overrides, read in their sources (rcl/src/rcl/arguments.c,
rcl_yaml_param_parser/src/parse.c and namespace.c, rclpy/src/rclpy/node.cpp) and checked against the installed
rclpy by test/test_parameter_files.py:

1. One table per process. Every `--params-file FILE` and `-p [node:]name:=value` is parsed, in command-line order,
   into one table of entries keyed by the node key exactly as written: `/**`, `/*`, `sim_bridge`, `/sim_bridge` and
   `ns/sim_bridge` are five different entries. A key met again, in the same file or a later one, adds to (and
   overwrites values in) the entry created where that key FIRST appeared; the entry does not move. `-p name:=value`
   without a node prefix goes into the `/**` entry.
2. A node (rclpy `Node.__init__`) walks the entries in creation order and applies each one whose key matches its
   fully qualified name (`/sim_bridge`): a missing leading `/` is added, `/*` becomes the regex `(/\\w+)` (so `/**`
   becomes `(/\\w+)*`) and the whole name must match; `/*` thus matches only nodes directly under `/`, `/**` every
   node. A later applying entry overwrites the values of an earlier one. Arguments given to `rclpy.init` are walked
   before the node's own `cli_args`.
   So the entry CREATED last wins, not the file given last. With config/shared.yaml (`/**`) passed first and
   config/sim_bridge.yaml (`sim_bridge`) second, every later `/**` value (launch_ros writes a `parameters=[{...}]`
   dict under `/**`; `-p payload_mass_left:=10.0`) lands in the first entry and loses to `sim_bridge:`; passed
   without shared.yaml before it, the same `/**` file would have won.
3. Scalars are typed by rcl's own rules, neither YAML 1.1 (PyYAML) nor YAML 1.2: quoted or tagged `!!str` ->
   string; otherwise bool if the text is one of Y y yes Yes YES true True TRUE on On ON (N n no No NO false False
   FALSE off Off OFF); else int if C `strtoll(text, base 0)` takes all of it and fits int64 (`010` is 8, `0x1F` 31);
   else double if C `strtod` takes all of it without a range error (`1e-6`, `08`, `inf`, `nan`, `0x1p3`; `1e400` and
   `1e-310` are not); else string (`~`, `null`, `1_000`, `2001-12-14`, `tRue`). PyYAML reads `1e-6`, `08` and `y`
   as strings, `~` as None and `1_000` as 1000, so a parameter file must never be read with `yaml.safe_load`.
   A sequence must be non-empty (`[]` leaves the parameter unset) and of one type (`[1, 2.5]` is an error).
   Nested maps under `ros__parameters` become dotted names (`a: {b: 1}` is `a.b`).

This module reads files with those rules into `ParameterLayer`s, resolves layers for one node, and writes a node's
resolved parameters as one file that rcl and YAML 1.1 read back to the same values and types.
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml
from yaml.composer import Composer
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner

from centauro_payload_walk.errors import ConfigError

ParameterValue = bool | int | float | str | list[bool] | list[int] | list[float] | list[str]

PARAMS_KEY = "ros__parameters"
_STR_TAG = "tag:yaml.org,2002:str"
_UNTAGGED = "!untagged-plain-scalar"  # marks scalars without an explicit tag, which rcl types itself
_TRUE = frozenset("Y y yes Yes YES true True TRUE on On ON".split())
_FALSE = frozenset("N n no No NO false False FALSE off Off OFF".split())
_YAML_SPECIAL_DOUBLES = {  # rcl checks these first, then hands the letters to strtod
    **{s: math.nan for s in (".nan", ".NaN", ".NAN")},
    **{p + s: math.inf for p in ("", "+") for s in (".inf", ".Inf", ".INF")},
    **{"-" + s: -math.inf for s in (".inf", ".Inf", ".INF")},
}
_SPACE = r"[ \t\n\v\f\r]*"  # what strtoll / strtod skip before the number
_STRTOLL = re.compile(_SPACE + r"(?P<sign>[+-]?)(?:0[xX](?P<hex>[0-9a-fA-F]+)|(?P<oct>0[0-7]*)|(?P<dec>[1-9][0-9]*))")
_STRTOD = re.compile(
    _SPACE + r"(?P<number>[+-]?(?:"
    r"(?P<mantissa>[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
    r"|(?P<hex>0[xX](?P<hexmantissa>[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?)"
    r"|(?P<inf>(?i:inf(?:inity)?))|(?P<nan>(?i:nan(?:\([0-9A-Za-z_]*\))?))))"
)
_INT64 = (-(2**63), 2**63 - 1)
_NODE_SEGMENT = re.compile(r"\*\*?|[A-Za-z_][A-Za-z0-9_]*")
_PARAMETER_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*")


def rcl_scalar(text: str, quoted: bool = False) -> bool | int | float | str:
    """The value rcl gives the scalar `text` (`quoted`: quoted in the file or tagged !!str)."""
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    integer = _strtoll(text)
    if integer is not None:
        return integer
    double = _strtod(text)
    return text if double is None else double


def _strtoll(text: str) -> int | None:
    match = _STRTOLL.fullmatch(text)
    if match is None:
        return None
    if match["hex"] is not None:
        magnitude = int(match["hex"], 16)
    elif match["oct"] is not None:
        magnitude = int(match["oct"], 8)
    else:
        magnitude = int(match["dec"])
    value = -magnitude if match["sign"] == "-" else magnitude
    return value if _INT64[0] <= value <= _INT64[1] else None  # out of range: strtoll sets ERANGE


def _strtod(text: str) -> float | None:
    if text in _YAML_SPECIAL_DOUBLES:
        return _YAML_SPECIAL_DOUBLES[text]
    match = _STRTOD.fullmatch(text)
    if match is None:
        return None
    number = match["number"]
    negative = number.startswith("-")
    if match["inf"] is not None:
        return -math.inf if negative else math.inf
    if match["nan"] is not None:
        return math.nan
    value = float.fromhex(number) if match["hex"] is not None else float(number)
    digits = match["hexmantissa"] if match["hex"] is not None else match["mantissa"]
    nonzero = any(c not in "0." for c in digits)
    if math.isinf(value) or (nonzero and abs(value) < sys.float_info.min):
        return None  # overflow or underflow: strtod sets ERANGE and rcl keeps the text as a string
    return value


class _Composer(Reader, Scanner, Parser, Composer, BaseResolver):
    """PyYAML up to the node graph only, with scalars left untyped (rcl_scalar types them)."""

    def __init__(self, stream: str) -> None:
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        BaseResolver.__init__(self)

    def resolve(self, kind: type, value: object, implicit: object) -> str:
        return _UNTAGGED if kind is ScalarNode else str(super().resolve(kind, value, implicit))


@dataclass(frozen=True)
class ParameterLayer:
    """One source of parameters: node key -> {parameter: value}, in the order the keys first appear (rcl's)."""

    source: str  # for messages: a file path or what the values are
    entries: tuple[tuple[str, Mapping[str, ParameterValue]], ...]

    def for_node(self, node_fqn: str) -> dict[str, ParameterValue]:
        """What this layer alone gives the node `node_fqn` (e.g. '/sim_bridge'), as rclpy would apply it."""
        values: dict[str, ParameterValue] = {}
        for key, entry in self.entries:
            if node_key_matches(key, node_fqn):
                values.update(entry)
        return values


def node_key_matches(node_key: str, node_fqn: str) -> bool:
    """rclpy's rule: leading '/' added, `/*` -> `(/\\w+)`, `/**` -> `(/\\w+)*`, the whole name must match."""
    segments = node_key.lstrip("/").split("/")
    pattern = "".join({"**": r"(/\w+)*", "*": r"(/\w+)"}.get(s, "/" + re.escape(s)) for s in segments)
    return re.fullmatch(pattern, node_fqn, re.ASCII) is not None


def read_parameter_file(path: Path | str) -> ParameterLayer:
    """A ROS 2 parameter file as rcl parses it; ConfigError (naming the file and the key) if rcl would refuse it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(path), f"cannot read the parameter file: {err.strerror or err}") from err
    return parse_parameter_text(text, str(path))


def parse_parameter_text(text: str, source: str) -> ParameterLayer:
    try:
        document = yaml.compose(text, Loader=_Composer)  # type: ignore[arg-type]
    except yaml.YAMLError as err:
        raise ConfigError(source, f"not valid YAML: {err}") from err
    entries: dict[str, dict[str, ParameterValue]] = {}
    if document is not None and not (isinstance(document, ScalarNode) and document.value == ""):
        if not isinstance(document, MappingNode):
            raise ConfigError(source, "a parameter file is a mapping of node names to 'ros__parameters'")
        _collect_nodes(document, [], entries, source)
    return ParameterLayer(source, tuple(entries.items()))


def _collect_nodes(mapping: MappingNode, namespace: list[str], entries: dict[str, dict[str, ParameterValue]],
                   source: str) -> None:
    for key_node, value_node in mapping.value:
        key = _key(key_node, source)
        if key.startswith(PARAMS_KEY):  # rcl compares only the prefix
            if not namespace:
                raise ConfigError(source, f"no node name before '{PARAMS_KEY}'")
            node_key = _node_key(namespace, source)
            values = entries.setdefault(node_key, {})  # a key met again merges into its first entry
            if not _is_empty(value_node):
                if not isinstance(value_node, MappingNode):
                    raise ConfigError(f"{source}: {node_key}", f"'{PARAMS_KEY}' must be a mapping of parameters")
                _collect_parameters(value_node, "", values, f"{source}: {node_key}")
        elif isinstance(value_node, MappingNode):
            _collect_nodes(value_node, [*namespace, key], entries, source)
        else:
            raise ConfigError(f"{source}: {'/'.join([*namespace, key])}", f"a value before '{PARAMS_KEY}'")


def _collect_parameters(mapping: MappingNode, prefix: str, values: dict[str, ParameterValue], where: str) -> None:
    for key_node, value_node in mapping.value:
        name = prefix + _key(key_node, where)
        if isinstance(value_node, MappingNode):
            _collect_parameters(value_node, name + ".", values, where)
        else:
            values[name] = _value(value_node, f"{where}.{name}")


def _value(node: Node, where: str) -> ParameterValue:
    if isinstance(node, ScalarNode):
        return _scalar(node)
    if isinstance(node, SequenceNode):
        items = []
        for item in node.value:
            if not isinstance(item, ScalarNode):
                raise ConfigError(where, "sequence items must be scalars")
            items.append(_scalar(item))
        return _uniform_list(items, where)
    raise ConfigError(where, "unsupported YAML node")


def _scalar(node: ScalarNode) -> bool | int | float | str:
    return rcl_scalar(node.value, quoted=node.style in ("'", '"') or node.tag == _STR_TAG)


def _uniform_list(items: Sequence[object], where: str) -> ParameterValue:
    if not items:
        raise ConfigError(where, "an empty sequence leaves a ROS parameter unset; give at least one value")
    kind = type(items[0])
    if kind not in (bool, int, float, str) or any(type(item) is not kind for item in items):
        raise ConfigError(where, f"sequence items must all have one type (bool, int, float or str), got {list(items)}")
    return list(items)  # type: ignore[return-value]


def _key(node: Node, where: str) -> str:
    if not isinstance(node, ScalarNode):
        raise ConfigError(where, "keys must be scalars")
    return str(node.value)


def _is_empty(node: Node) -> bool:
    return isinstance(node, ScalarNode) and node.value == "" and node.style is None


def _node_key(namespace: list[str], where: str) -> str:
    key = ""
    for part in namespace:  # rcl joins with '/', without doubling a '/' the previous part ends with
        key = part if not key else key + ("" if key.endswith("/") else "/") + part
    segments = key.lstrip("/").split("/")
    if not all(_NODE_SEGMENT.fullmatch(s) for s in segments):
        raise ConfigError(f"{where}: {key}", "not a node name: use letters, digits, '_', or the wildcards /* and /**")
    return key


def values_layer(source: str, node_key: str, values: Mapping[str, object]) -> ParameterLayer:
    """A layer from Python values (ConfigError if one has no ROS parameter type)."""
    checked = {name: _check_value(value, f"{source}: {node_key}.{name}") for name, value in values.items()}
    return ParameterLayer(source, ((node_key, checked),))


def _check_value(value: object, where: str) -> ParameterValue:
    """`value` if it has a ROS 2 parameter type (bool, int, float, str, or a non-empty list of one of them)."""
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return _uniform_list(value, where)
    raise ConfigError(where, f"{value!r} ({type(value).__name__}) is not a ROS parameter value")


def resolve(node_fqn: str, layers: Iterable[ParameterLayer]) -> dict[str, ParameterValue]:
    """The node's parameters: each layer as rclpy would apply it alone, a later layer overriding an earlier one."""
    values: dict[str, ParameterValue] = {}
    for layer in layers:
        values.update(layer.for_node(node_fqn))
    return values


def parameter_file_text(node_fqn: str, values: Mapping[str, ParameterValue]) -> str:
    """One file, keyed by the node's fully qualified name, that rcl and YAML 1.1 both read back to `values`."""
    lines = [f"{node_fqn}:", f"  {PARAMS_KEY}:"]
    for name, value in values.items():
        if not _PARAMETER_NAME.fullmatch(name):
            raise ConfigError(f"{node_fqn}.{name}", "not a parameter name")
        lines.append(f"    {name}: {_yaml_text(value, f'{node_fqn}.{name}')}")
    return "\n".join(lines) + "\n"


def _yaml_text(value: object, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        return text if "." in text or "e" not in text else text.replace("e", ".0e")  # 1e-06 -> 1.0e-06 (YAML 1.1)
    if isinstance(value, str):
        return json.dumps(value)  # double-quoted: a string to rcl whatever it looks like
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_text(item, where) for item in _uniform_list(value, where)) + "]"  # type: ignore
    raise ConfigError(where, f"{value!r} ({type(value).__name__}) is not a ROS parameter value")
