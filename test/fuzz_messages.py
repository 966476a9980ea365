"""Hypothesis strategies for random, malformed and extreme ROS messages, and the tally of what the nodes did with them.

Every message starts from a real one of a standing robot carrying 2 x 10 kg (HeadlessRunner after 0.5 s) and is
then broken in the ways a stray publisher or a bad bag breaks it: arrays of the wrong size or empty, NaN, inf,
huge and denormal values, unknown, duplicate, missing and shuffled joint names, stamps that repeat, go back or jump
far ahead, truncated or garbage raw bytes. Shared by the pure fuzz (test_fuzz_inputs.py) and its DDS slice
(test_fuzz_nodes.py), which both convert them as the nodes do: serialised, through the raw-path converters
(RawInputs).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState

from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.ros import from_msg
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample

EXTREME_FLOATS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e12, -1e12, 5e-324, 0.0, -0.0]),
    st.floats(allow_nan=True, allow_infinity=True),
)
NAME_TEXT = st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=12)
INT32 = st.integers(-(2**31), 2**31 - 1)
UINT32 = st.integers(0, 2**32 - 1)


class RawInputs:
    """The raw subscriptions' converters of one node (ros/from_msg.py Raw*), each kept for the node's life as the
    node keeps it, fed a message as the node gets it: its CDR bytes."""

    def __init__(self, known_names: frozenset[str]) -> None:
        self.joint_states = from_msg.RawJointStates(known_names)
        self.commands = from_msg.RawJointStates(known_names)
        self.imus = from_msg.RawImu()
        self.references = from_msg.RawControllerReference()

    def joint_state(self, msg: JointState) -> JointStateSample:
        return self.joint_states.sample(serialize_message(msg))

    def joint_command(self, msg: JointState) -> JointCommand:
        return self.commands.command(serialize_message(msg))

    def imu(self, msg: Imu) -> ImuSample:
        return self.imus.sample(serialize_message(msg))

    def reference(self, msg: Any, in_contact: dict[str, bool] | None = None) -> ControllerReference:
        return self.references.reference(serialize_message(msg), in_contact)

    @property
    def fast_reads(self) -> int:
        return sum(d.fast_reads for d in (self.joint_states, self.commands, self.imus, self.references))


class Tally:
    """Cases per node: accepted (output checked finite) and rejected (InputError), by input and reason."""

    def __init__(self) -> None:
        self.accepted: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.reasons: Counter[tuple[str, str]] = Counter()

    def accept(self, node: str) -> None:
        self.accepted[node] += 1

    def reject(self, node: str, what: str, reason: str) -> None:
        self.rejected[node] += 1
        self.reasons[(node, what + ": " + _reason_kind(reason))] += 1

    def table(self) -> str:
        lines = ["| node | inputs accepted (outputs finite) | rejected, counted | crashes | non-finite outputs |",
                 "|---|---:|---:|---:|---:|"]
        for node in sorted(set(self.accepted) | set(self.rejected)):
            lines.append(f"| {node} | {self.accepted[node]} | {self.rejected[node]} | 0 | 0 |")
        return "\n".join(lines)


def _reason_kind(reason: str) -> str:
    """The reason without its numbers, to group rejections."""
    kind = reason.split("[")[0].split("(")[0].split(";")[0]
    return " ".join("".join(c for c in kind if not c.isdigit() and c != ".").split())[:70]


def float_array(base: Sequence[float]) -> st.SearchStrategy[list[float]]:
    """`base` as is (half the time: a message mostly right reaches the core), with some entries replaced by extreme
    values (NaN, inf, 1e308, denormals: finite extremes pass the converters), or of another length (incl. empty)."""
    base = [float(v) for v in base]

    @st.composite
    def replaced(draw: Any) -> list[float]:
        values = list(base)
        for index in draw(st.lists(st.integers(0, max(len(values) - 1, 0)), min_size=1, max_size=3)):
            if values:
                values[index] = draw(EXTREME_FLOATS)
        return values

    resized = st.integers(0, len(base) + 3).flatmap(
        lambda n: st.lists(st.one_of(EXTREME_FLOATS, st.floats(-10.0, 10.0)), min_size=n, max_size=n))
    kind = st.sampled_from(["base"] * 5 + ["replaced"] * 3 + ["resized", "short", "empty"])
    return kind.flatmap(lambda k: {"base": st.just(base), "replaced": replaced(), "resized": resized,
                                   "short": st.just(base[:-1]), "empty": st.just([])}[k])


def joint_names(base: Sequence[str]) -> st.SearchStrategy[list[str]]:
    """`base` (most often), shuffled, a prefix, one unknown or duplicated name, or arbitrary text."""
    base = list(base)
    return st.one_of(
        st.just(base), st.just(base), st.just(base), st.permutations(base),
        st.integers(0, len(base)).map(lambda k: base[:k]),
        st.tuples(st.integers(0, len(base) - 1), NAME_TEXT).map(lambda p: [*base[:p[0]], p[1], *base[p[0] + 1:]]),
        st.integers(1, len(base) - 1).map(lambda k: [*base[:k], base[0], *base[k + 1:]]),
        st.lists(NAME_TEXT, max_size=4),
    )


@st.composite
def stamp_after(draw: Any, previous_s: float) -> tuple[int, int]:
    """(sec, nanosec) of a header stamp: the next tick, the same, an earlier one, a far jump or anything."""
    kind = draw(st.sampled_from(["next", "next", "next", "same", "back", "jump", "any"]))
    if kind == "any":
        return draw(INT32), draw(UINT32)
    delta = {"next": 0.005, "same": 0.0, "back": -draw(st.floats(0.001, 100.0)), "jump": 1e6}[kind]
    t = max(previous_s + delta, 0.0)
    return int(t), int(round((t - int(t)) * 1e9)) % 1_000_000_000


def set_stamp(header: Any, stamp: tuple[int, int]) -> None:
    header.stamp.sec, header.stamp.nanosec = stamp


def non_finite_numbers(msg: Any) -> list[float]:
    """Every float of a message (recursively) that is NaN or inf."""
    bad: list[float] = []
    if isinstance(msg, float):
        return [msg] if not math.isfinite(msg) else []
    if isinstance(msg, (list, tuple)) or (hasattr(msg, "__len__") and hasattr(msg, "typecode")):
        for value in msg:
            bad.extend(non_finite_numbers(value))
        return bad
    if isinstance(msg, np.ndarray):
        return [float(v) for v in msg.ravel() if not math.isfinite(float(v))]
    if hasattr(msg, "get_fields_and_field_types"):
        for name in msg.get_fields_and_field_types():
            bad.extend(non_finite_numbers(getattr(msg, name)))
    return bad


@st.composite
def joint_state_msgs(draw: Any, base: JointState, previous_s: float) -> JointState:
    broken = draw(st.sampled_from(["nothing", "name", "position", "velocity", "effort", "everything"]))

    def part(name: str, strategy: st.SearchStrategy[Any]) -> Any:
        return draw(strategy) if broken in (name, "everything") else list(getattr(base, name))

    msg = JointState(name=part("name", joint_names(list(base.name))))
    set_stamp(msg.header, draw(stamp_after(previous_s)))
    msg.position = part("position", float_array(list(base.position)))
    msg.velocity = part("velocity", float_array(list(base.velocity)))
    msg.effort = part("effort", float_array(list(base.effort)))
    return msg


@st.composite
def imu_msgs(draw: Any, base: Imu, previous_s: float) -> Imu:
    msg = Imu()
    set_stamp(msg.header, draw(stamp_after(previous_s)))
    o = draw(float_array([base.orientation.x, base.orientation.y, base.orientation.z, base.orientation.w]))
    w = draw(float_array([base.angular_velocity.x, base.angular_velocity.y, base.angular_velocity.z]))
    a = draw(float_array([base.linear_acceleration.x, base.linear_acceleration.y, base.linear_acceleration.z]))
    for target, values in ((msg.orientation, o), (msg.angular_velocity, w), (msg.linear_acceleration, a)):
        for axis, value in zip("xyzw", values):  # a short array leaves the rest at the message default
            if hasattr(target, axis):
                setattr(target, axis, value)
    return msg


@st.composite
def reference_msgs(draw: Any, base: Any, previous_s: float) -> Any:
    """The planner's reference with entries dropped, duplicated, renamed or extreme, points or velocities cut."""
    msg = type(base)()
    msg.header.frame_id = base.header.frame_id
    set_stamp(msg.header, draw(stamp_after(previous_s)))
    msg.joint_names = draw(joint_names(list(base.joint_names)))
    point = type(base.points[0])()
    point.transforms = [type(tf)(translation=tf.translation, rotation=tf.rotation) for tf in base.points[0].transforms]
    point.velocities = list(base.points[0].velocities)
    for _ in range(draw(st.integers(0, 3))):
        if not point.transforms:
            break
        target = draw(st.sampled_from(point.transforms))
        part = draw(st.sampled_from(["translation", "rotation"]))
        axis = draw(st.sampled_from("xyz" if part == "translation" else "xyzw"))
        setattr(getattr(target, part), axis, draw(EXTREME_FLOATS))
    cut = draw(st.sampled_from(["none", "none", "transforms", "velocities", "points"]))
    if cut == "transforms":
        point.transforms = point.transforms[: draw(st.integers(0, len(point.transforms) - 1))]
    elif cut == "velocities":
        point.velocities = point.velocities[: draw(st.integers(0, len(point.velocities) - 1))]
    point.time_from_start.sec = draw(st.sampled_from([0, 0, 0, 1, -5, 2**31 - 1]))
    msg.points = [] if cut == "points" else [point]
    return msg
