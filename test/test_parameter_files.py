"""parameter_files against the real rcl parser and rclpy's override resolution (nodes created in this process with
`--params-file` arguments and automatically declared overrides): what the module's docstring claims about rcl."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
import yaml

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.graph_parameters import graph_starts
from centauro_payload_walk.parameter_files import (
    node_key_matches,
    parameter_file_text,
    parse_parameter_text,
    read_parameter_file,
    resolve,
)
from centauro_payload_walk.scenario import available_scenarios

# scalar text -> what rcl gives it (written by hand from rcl's parse.c; the test also asks rcl)
SCALARS = {
    "1e-6": 1e-6, "1.0e-6": 1e-6, "1E5": 1e5, "-.5e-3": -5e-4, ".5": 0.5, "5.": 5.0, "0.": 0.0, "0x1p3": 8.0,
    "08": 8.0, "9223372036854775808": 9.223372036854775808e18,
    "1": 1, "-3": -3, "+4": 4, "010": 8, "0x1F": 31, "-0x10": -16, "00": 0, "9223372036854775807": 2**63 - 1,
    "inf": math.inf, "-inf": -math.inf, "Infinity": math.inf, ".inf": math.inf, "-.Inf": -math.inf, "nan": math.nan,
    ".nan": math.nan,
    "y": True, "Y": True, "yes": True, "on": True, "True": True, "TRUE": True, "n": False, "No": False, "OFF": False,
    "tRue": "tRue", "~": "~", "null": "null", "1_000": "1_000", "2001-12-14": "2001-12-14", "12:30": "12:30",
    "0o17": "0o17", "0b11": "0b11", "1e": "1e", "1e400": "1e400", "1e-400": "1e-400", "1e-310": "1e-310",
    "abc": "abc", "'5'": "5", '"true"': "true", "''": "", "!!str 5": "5", "!!float 1": 1, "|\n      5": "5\n",
}


@pytest.fixture()
def rcl(rclpy_session: None) -> Iterator[Any]:
    """rcl_parameters(files, node_name, namespace, extra_args): what a node started with these arguments gets."""
    from rclpy.node import Node

    nodes = []

    def parameters(files: Sequence[Path], node_name: str = "probe", namespace: str | None = None,
                   extra_args: Sequence[str] = ()) -> dict[str, Any]:
        args = ["--ros-args", *(a for f in files for a in ("--params-file", str(f))), *extra_args]
        node = Node(node_name, namespace=namespace, cli_args=args, use_global_arguments=False,
                    automatically_declare_parameters_from_overrides=True)
        nodes.append(node)
        values = {n: p.value for n, p in node.get_parameters_by_prefix("").items()}
        return {n: v.tolist() if hasattr(v, "tolist") else v for n, v in values.items()
                if n not in ("use_sim_time", "start_type_description_service")}

    yield parameters
    for node in nodes:
        node.destroy_node()


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return type(a) is type(b) and a == b


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_scalars_are_typed_as_rcl_types_them(rcl: Any, tmp_path: Path) -> None:
    names = {f"k{i}": text for i, text in enumerate(SCALARS)}
    body = "".join(f"    {name}: {text}\n" for name, text in names.items())
    path = _write(tmp_path / "scalars.yaml", "/**:\n  ros__parameters:\n" + body)
    ours = read_parameter_file(path).for_node("/probe")
    theirs = rcl([path])
    wrong = {text: (ours[n], theirs[n], SCALARS[text]) for n, text in names.items()
             if not (_same(ours[n], theirs[n]) and _same(ours[n], SCALARS[text]))}
    assert wrong == {}  # text: (ours, rcl's, expected)


def test_a_later_file_does_not_override_an_earlier_node_entry(rcl: Any, tmp_path: Path) -> None:
    """Why graph_parameters resolves the layers itself: rcl orders entries by the first appearance of their key."""
    shared = _write(tmp_path / "shared.yaml", "/**:\n  ros__parameters: {x: 1, y: 1}\n")
    node = _write(tmp_path / "node.yaml", "probe:\n  ros__parameters: {x: 2}\n")
    later = _write(tmp_path / "later.yaml", "/**:\n  ros__parameters: {x: 3, y: 3}\n")
    slash = _write(tmp_path / "slash.yaml", "/probe:\n  ros__parameters: {x: 4}\n")
    star = _write(tmp_path / "star.yaml", "/*:\n  ros__parameters: {x: 5}\n")
    assert rcl([shared, node, later]) == {"x": 2, "y": 3}  # the later /** merges into the first entry: loses
    assert rcl([node, later]) == {"x": 3, "y": 3}  # without an earlier /**, the same file wins
    assert rcl([shared, node, slash]) == {"x": 4, "y": 1}  # '/probe' and 'probe' are different entries
    assert rcl([shared, slash, node]) == {"x": 2, "y": 1}
    assert rcl([shared, node, star]) == {"x": 5, "y": 1}
    assert rcl([shared, node], extra_args=["-p", "x:=9"]) == {"x": 2, "y": 1}  # -p goes into the /** entry
    assert rcl([node], extra_args=["-p", "x:=9"]) == {"x": 9}
    assert rcl([shared, node], extra_args=["-p", "probe:x:=9"]) == {"x": 9, "y": 1}
    assert rcl([star], namespace="/ns") == {}  # '/*' only matches nodes directly under '/'
    assert rcl([shared], namespace="/ns") == {"x": 1, "y": 1}


def test_one_file_applies_to_a_node_as_rcl_applies_it(rcl: Any, tmp_path: Path) -> None:
    path = _write(tmp_path / "mixed.yaml", (
        "probe:\n  ros__parameters: {a: 1, b: 1, nested: {c: 1}}\n"
        "/**:\n  ros__parameters: {a: 2, d: 2}\n"
        "/probe:\n  ros__parameters: {b: 3}\n"
        "ns:\n  probe:\n    ros__parameters: {e: 4}\n"
        "/ns/*:\n  ros__parameters: {f: 5}\n"
        "/**/probe:\n  ros__parameters: {g: 6}\n"
        "probe:\n  ros__parameters: {a: 7, 'quoted.key': x}\n"  # merges into the first 'probe' entry
        "other:\n  ros__parameters: {a: 8}\n"))
    layer = read_parameter_file(path)
    for node, namespace in (("probe", None), ("probe", "/ns"), ("other", None)):
        fqn = (namespace or "") + "/" + node
        assert layer.for_node(fqn) == rcl([path], node, namespace), fqn
    assert layer.for_node("/probe") == {"a": 2, "b": 3, "nested.c": 1, "quoted.key": "x", "d": 2, "g": 6}


@pytest.mark.parametrize(("key", "fqn", "matches"), [
    ("/**", "/a/b", True), ("/*", "/a", True), ("/*", "/a/b", False), ("a", "/a", True), ("/a", "/a", True),
    ("a", "/ns/a", False), ("/ns/*", "/ns/a", True), ("/**/a", "/a", True), ("/**/a", "/x/y/a", True),
    ("/**/a", "/x/b", False),
])
def test_node_keys_match_as_in_rclpy(key: str, fqn: str, matches: bool) -> None:
    assert node_key_matches(key, fqn) is matches


def test_written_files_read_back_identically_by_rcl_and_yaml(rcl: Any, tmp_path: Path) -> None:
    """Every value a node of any run gets, plus the awkward ones, survives the file (rcl and YAML 1.1 alike)."""
    values: dict[str, Any] = {"tiny": 1e-6, "huge": 1e16, "neg": -2.5e-300, "inf": math.inf, "ninf": -math.inf,
                              "nan": math.nan, "yes_string": "y", "number_string": "1e-6", "empty": "", "tilde": "~",
                              "quote": 'say "hi"\n', "ints": [1, -2], "doubles": [1e-8, 0.5], "bools": [True, False],
                              "strings": ["a", "08"], "big": 2**62}
    for scenario in available_scenarios():
        for mode in ("reactive", "nominal"):
            for start in graph_starts(scenario, mode, bag_path=""):
                values.update({f"{start.name}_{scenario}_{mode}_{k}".replace("-", "_"): v
                               for k, v in start.parameters.items()})
    path = _write(tmp_path / "written.yaml", parameter_file_text("/probe", values))
    from_rcl = rcl([path])
    from_yaml = yaml.safe_load(path.read_text())["/probe"]["ros__parameters"]
    assert [k for k, v in values.items() if not (_same(from_rcl[k], v) and _same(from_yaml[k], v))] == []
    assert resolve("/probe", [read_parameter_file(path)]).keys() == values.keys()


@pytest.mark.parametrize(("text", "message"), [
    ("probe:\n  ros__parameters: {k: [1, 2.5]}\n", "one type"),
    ("probe:\n  ros__parameters: {k: []}\n", "empty sequence"),
    ("probe: {k: 1}\n", "a value before 'ros__parameters'"),
    ("pro-be:\n  ros__parameters: {k: 1}\n", "not a node name"),
    ("- a\n- b\n", "mapping of node names"),
    ("probe:\n  ros__parameters: {k: [[1]]}\n", "scalars"),
    ("probe:\n  ros__parameters: {k: 1\n", "not valid YAML"),
])
def test_files_rcl_would_refuse_are_refused_with_the_culprit(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as caught:
        parse_parameter_text(text, "my.yaml")
    assert str(caught.value).startswith("my.yaml")


def test_a_missing_file_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope.yaml: cannot read the parameter file"):
        read_parameter_file(tmp_path / "nope.yaml")
