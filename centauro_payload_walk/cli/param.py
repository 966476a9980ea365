"""`payload_walk param {list,get,set,dump}`: ros2 param for pip users (no ros2cli wheels exist).

Same output format and exit codes as Jazzy's `ros2 param`: 'Node not found' / 'Parameter not set' on stderr with
exit code 1; a refused set prints 'Setting parameter failed: <reason>' on stderr and, like ros2 param, exits 0.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import yaml

PARAMETER_LABELS = {  # rcl_interfaces/ParameterType -> (ros2 param get label, ParameterValue field)
    1: ("Boolean value is:", "bool_value"),
    2: ("Integer value is:", "integer_value"),
    3: ("Double value is:", "double_value"),
    4: ("String value is:", "string_value"),
    5: ("Byte values are:", "byte_array_value"),
    6: ("Boolean values are:", "bool_array_value"),
    7: ("Integer values are:", "integer_array_value"),
    8: ("Double values are:", "double_array_value"),
    9: ("String values are:", "string_array_value"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    verbs = parser.add_subparsers(dest="verb", required=True)
    list_parser = verbs.add_parser("list", help="list the parameters of a node")
    list_parser.add_argument("node_name")
    list_parser.add_argument("--param-type", action="store_true", help="print types with the names")
    get_parser = verbs.add_parser("get", help="get a parameter")
    get_parser.add_argument("node_name")
    get_parser.add_argument("parameter_name")
    get_parser.add_argument("--hide-type", action="store_true")
    set_parser = verbs.add_parser("set", help="set one or more parameters: name value [name value ...]")
    set_parser.add_argument("node_name")
    set_parser.add_argument("params_and_values", nargs="+", metavar="name value")
    set_parser.add_argument("--atomic", action="store_true", help="all or nothing (SetParametersAtomically)")
    dump_parser = verbs.add_parser("dump", help="print a node's parameters as a params file")
    dump_parser.add_argument("node_name")
    for verb_parser in (list_parser, get_parser, set_parser, dump_parser):
        verb_parser.add_argument("--timeout", type=float, default=5.0, help="wait this long for the node [s]")


def run(args: argparse.Namespace) -> int:
    from centauro_payload_walk.ros_env import apply_local_dds_defaults

    apply_local_dds_defaults()
    import rclpy
    from rclpy.parameter_client import AsyncParameterClient

    node_name = args.node_name if args.node_name.startswith("/") else f"/{args.node_name}"
    rclpy.init()
    node = rclpy.create_node("payload_walk_param", start_parameter_services=False)
    try:
        client = AsyncParameterClient(node, node_name)
        if not client.wait_for_services(timeout_sec=args.timeout):
            print("Node not found", file=sys.stderr)
            return 1
        return _VERBS[args.verb](node, client, node_name, args)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _wait(node: Any, future: Any, timeout_s: float) -> Any:
    import rclpy

    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    if not future.done():
        raise TimeoutError("no response from the parameter service")
    return future.result()


def _list(node: Any, client: Any, node_name: str, args: argparse.Namespace) -> int:
    names = sorted(_wait(node, client.list_parameters(), args.timeout).result.names)
    types: dict[str, int] = {}
    if args.param_type:
        descriptors = _wait(node, client.describe_parameters(names), args.timeout).descriptors
        types = {d.name: d.type for d in descriptors}
    for name in names:
        print(f"  {name} (type: {_type_name(types[name])})" if args.param_type else f"  {name}")
    return 0


def _get(node: Any, client: Any, node_name: str, args: argparse.Namespace) -> int:
    values = _wait(node, client.get_parameters([args.parameter_name]), args.timeout).values
    if not values or values[0].type == 0:
        print("Parameter not set", file=sys.stderr)
        return 1
    label, field = PARAMETER_LABELS[values[0].type]
    value = _plain(getattr(values[0], field))
    print(value if args.hide_type else f"{label} {value}")
    return 0


def _set(node: Any, client: Any, node_name: str, args: argparse.Namespace) -> int:
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rclpy.parameter import Parameter

    tokens = args.params_and_values
    if len(tokens) % 2:
        print(f"Parameters must be provided as name/value pairs: name value [name value ...]. "
              f"Got {len(tokens)} argument(s).", file=sys.stderr)
        return 1
    pairs = list(zip(tokens[::2], tokens[1::2]))
    messages = [ParameterMsg(name=name, value=_parameter_value(text)) for name, text in pairs]
    parameters = [Parameter.from_parameter_msg(m) for m in messages]
    if args.atomic:
        result = _wait(node, client.set_parameters_atomically(parameters), args.timeout).result
        ok_text, bad_text = "Set parameters atomically successful", "Setting parameters atomically failed"
        _report(ok_text if result.successful else bad_text, result.reason, result.successful, None)
        return 0
    results = _wait(node, client.set_parameters(parameters), args.timeout).results
    for (name, _), result in zip(pairs, results):
        text = "Set parameter successful" if result.successful else "Setting parameter failed"
        _report(text, result.reason, result.successful, name if len(pairs) > 1 else None)
    return 0


def _dump(node: Any, client: Any, node_name: str, args: argparse.Namespace) -> int:
    names = sorted(_wait(node, client.list_parameters(), args.timeout).result.names)
    values = _wait(node, client.get_parameters(names), args.timeout).values
    parameters = {
        name: _plain(getattr(value, PARAMETER_LABELS[value.type][1]))
        for name, value in zip(names, values) if value.type in PARAMETER_LABELS
    }
    print(yaml.safe_dump({node_name: {"ros__parameters": parameters}}, default_flow_style=False), end="")
    return 0


def _report(text: str, reason: str, successful: bool, name: str | None) -> None:
    message = f"{text}: {reason}" if reason else text
    if name is not None:
        message = f"{name}: {message}"
    print(message, file=sys.stdout if successful else sys.stderr)


def _parameter_value(text: str) -> Any:
    """A command-line string as a typed ParameterValue, the way ros2 param reads it (YAML)."""
    from rclpy.parameter import Parameter

    value = yaml.safe_load(text) if text != "" else ""
    if isinstance(value, list) and not value:
        value = text
    try:
        return Parameter("value", value=value).get_parameter_value()
    except TypeError:
        return Parameter("value", value=text).get_parameter_value()


def _plain(value: Any) -> Any:
    return list(value) if not isinstance(value, str | bool | int | float) else value


def _type_name(type_id: int) -> str:
    return {1: "boolean", 2: "integer", 3: "double", 4: "string", 5: "byte array", 6: "boolean array",
            7: "integer array", 8: "double array", 9: "string array"}.get(type_id, "not set")


_VERBS = {"list": _list, "get": _get, "set": _set, "dump": _dump}
