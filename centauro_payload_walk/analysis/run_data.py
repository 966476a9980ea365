"""A recorded run as numpy time series, keyed by the topic contract (msg_defs/topics.yaml).

Stamps are the messages' header stamps (sim time). Topics without a header (UInt32, Float64MultiArray) get their
log time mapped onto the header clock through a stamped reference topic, so every series shares one time axis
whether the recorder ran on the sim clock or on wall time.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from centauro_payload_walk.analysis.bag_reader import ProgressCallback, read_bag
from centauro_payload_walk.contract import FOOT_KEYS, topic

SERIES_KEYS = (
    "gt_com",
    "gt_com_offset",
    "gt_cop",
    "gt_zmp",
    "gt_odom",
    "gt_non_foot_contacts",
    "gt_payload_mass",
    "gt_payload_location",
    "est_com",
    "est_com_offset",
    "est_payload_mass",
    "est_payload_location",
    "est_payload_hands",
    "est_payload_confidence",
    *(f"gt_contact_force_{foot}" for foot in FOOT_KEYS),
    *(f"est_contact_force_{foot}" for foot in FOOT_KEYS),
    "wbc_model_odom",  # the controller model's pelvis pose
    "cmd_vel",  # [vx, vy, yaw rate] as commanded
    "planner_contacts",  # planned stance flag per foot, FOOT_KEYS order
)
POLYGON_KEY = "gt_support_polygon"
DIAGNOSTICS_KEY = "diagnostics"
CLOCK_KEY = "clock"
_HEADERLESS_TYPES = ("std_msgs/msg/UInt32", "std_msgs/msg/Float64MultiArray", "std_msgs/msg/UInt8MultiArray",
                     "geometry_msgs/msg/Twist")


@dataclass(frozen=True)
class Series:
    stamp_s: np.ndarray  # (n,) sorted
    values: np.ndarray  # (n, k)

    def __post_init__(self) -> None:
        if self.values.ndim != 2 or len(self.values) != len(self.stamp_s):
            raise ValueError(f"values {self.values.shape} do not match {len(self.stamp_s)} stamps")

    def __len__(self) -> int:
        return len(self.stamp_s)


@dataclass(frozen=True)
class PolygonSeries:
    stamp_s: np.ndarray  # (n,) sorted
    vertices: tuple[np.ndarray, ...]  # n arrays (k_i, 3): xy + contact height z

    def __len__(self) -> int:
        return len(self.stamp_s)


@dataclass(frozen=True)
class NodeDiagnostics:
    """One node's /diagnostics status over time: numeric key/values (NaN where a sample lacks the key)."""

    name: str
    stamp_s: np.ndarray  # (n,)
    values: Mapping[str, np.ndarray]  # key -> (n,)


@dataclass(frozen=True)
class RunData:
    label: str
    source: Path
    series: Mapping[str, Series]  # contract key -> series, only for topics with samples
    support_polygon: PolygonSeries | None
    diagnostics: Mapping[str, NodeDiagnostics]  # node fully qualified name -> its statuses
    missing: Mapping[str, str]  # contract key -> why it has no data
    warnings: tuple[str, ...] = ()
    topic_types: Mapping[str, str] = field(default_factory=dict)

    @property
    def start_s(self) -> float:
        """Earliest stamp of the run: plots and reported times are relative to it."""
        starts = [float(s.stamp_s[0]) for s in self.series.values()]
        if self.support_polygon is not None:
            starts.append(float(self.support_polygon.stamp_s[0]))
        return min(starts) if starts else 0.0

    def unavailable(self, *keys: str) -> str | None:
        """Why one of `keys` has no data (None if all have)."""
        for key in keys:
            if key in self.missing:
                return self.missing[key]
        return None


def load_run(path: Path | str, label: str, progress: ProgressCallback | None = None) -> RunData:
    """Reads the bag at `path` (directory or .mcap) into a RunData; BagError if it is unreadable."""
    keys = (*SERIES_KEYS, POLYGON_KEY, DIAGNOSTICS_KEY, CLOCK_KEY)
    specs = {key: topic(key) for key in keys}
    contents = read_bag(path, [spec.name for spec in specs.values()], progress)
    missing: dict[str, str] = {}
    warnings = list(contents.warnings)
    messages: dict[str, tuple[tuple[int, Any], ...]] = {}
    for key, spec in specs.items():
        found_type = contents.topic_types.get(spec.name)
        if found_type is None:
            missing[key] = f"topic {spec.name} is not in the bag"
        elif found_type != spec.type:
            missing[key] = f"topic {spec.name} has type {found_type}, expected {spec.type}"
        elif not contents.messages.get(spec.name):
            missing[key] = f"topic {spec.name} has no readable messages"
        else:
            messages[key] = contents.messages[spec.name]

    stamped_keys = [key for key in SERIES_KEYS if specs[key].type not in _HEADERLESS_TYPES]
    log_to_stamp = _log_time_mapping(messages, stamped_keys)
    series: dict[str, Series] = {}
    for key in SERIES_KEYS:
        if key not in messages:
            continue
        extract = _EXTRACTORS[specs[key].type]
        has_header = key in stamped_keys
        samples = [(_stamp_s(m) if has_header else np.nan, extract(m), log_ns) for log_ns, m in messages[key]]
        built = _build_series(samples, log_to_stamp)
        if built is None:
            missing[key] = f"topic {specs[key].name} has no finite samples"
            continue
        dropped = len(messages[key]) - len(built)
        if dropped:
            warnings.append(f"{specs[key].name}: {dropped} sample(s) with NaN/inf or a wrong length dropped")
        series[key] = built

    polygon = _polygons(messages.get(POLYGON_KEY, ()))
    if polygon is None and POLYGON_KEY not in missing:
        missing[POLYGON_KEY] = f"topic {specs[POLYGON_KEY].name} has no finite polygons"
    diagnostics = _diagnostics(messages.get(DIAGNOSTICS_KEY, ()))
    return RunData(
        label=label,
        source=Path(path),
        series=series,
        support_polygon=polygon,
        diagnostics=diagnostics,
        missing=missing,
        warnings=tuple(warnings),
        topic_types=contents.topic_types,
    )


def _stamp_s(msg: Any) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


def _xyz(v: Any) -> list[float]:
    return [v.x, v.y, v.z]


_EXTRACTORS: dict[str, Callable[[Any], list[float]]] = {
    "geometry_msgs/msg/PointStamped": lambda m: _xyz(m.point),
    "geometry_msgs/msg/Vector3Stamped": lambda m: _xyz(m.vector),
    "geometry_msgs/msg/WrenchStamped": lambda m: _xyz(m.wrench.force),
    "geometry_msgs/msg/InertiaStamped": lambda m: [m.inertia.m, *_xyz(m.inertia.com)],
    "nav_msgs/msg/Odometry": lambda m: [*_xyz(m.pose.pose.position), *_quat(m.pose.pose.orientation)],
    "std_msgs/msg/UInt32": lambda m: [float(m.data)],
    "std_msgs/msg/Float64MultiArray": lambda m: [float(v) for v in m.data],
    "std_msgs/msg/UInt8MultiArray": lambda m: [float(v) for v in m.data],
    "geometry_msgs/msg/Twist": lambda m: [m.linear.x, m.linear.y, m.angular.z],
}


def _quat(q: Any) -> list[float]:
    return [q.x, q.y, q.z, q.w]


def _log_time_mapping(
    messages: Mapping[str, tuple[tuple[int, Any], ...]], stamped_keys: list[str]
) -> Callable[[np.ndarray], np.ndarray]:
    """log time [ns] -> header clock [s], interpolated over a reference topic's (log time, stamp) pairs.

    The reference is /clock (its content is the sim time) or else the stamped topic with the most samples.
    """
    if CLOCK_KEY in messages:
        pairs = [(log_ns, m.clock.sec + 1e-9 * m.clock.nanosec) for log_ns, m in messages[CLOCK_KEY]]
    else:
        stamped = [k for k in stamped_keys if k in messages]
        if not stamped:
            return lambda log_ns: np.asarray(log_ns, dtype=float) * 1e-9
        reference = max(stamped, key=lambda k: len(messages[k]))
        pairs = [(log_ns, _stamp_s(m)) for log_ns, m in messages[reference]]
    pairs.sort()
    log_s = np.array([p[0] for p in pairs], dtype=float) * 1e-9
    stamp_s = np.maximum.accumulate(np.array([p[1] for p in pairs], dtype=float))
    if len(pairs) == 1:
        offset = stamp_s[0] - log_s[0]
        return lambda log_ns: np.asarray(log_ns, dtype=float) * 1e-9 + offset
    return lambda log_ns: np.interp(np.asarray(log_ns, dtype=float) * 1e-9, log_s, stamp_s)


def _build_series(
    samples: list[tuple[float, list[float], int]], log_to_stamp: Callable[[np.ndarray], np.ndarray]
) -> Series | None:
    width = max((len(values) for _, values, _ in samples), default=0)
    if width == 0:
        return None
    rows = [(stamp, values, log_ns) for stamp, values, log_ns in samples if len(values) == width]
    stamps = np.array([r[0] for r in rows], dtype=float)
    values = np.array([r[1] for r in rows], dtype=float).reshape(len(rows), width)
    headerless = np.isnan(stamps)
    if headerless.any():
        stamps[headerless] = log_to_stamp(np.array([r[2] for r in rows], dtype=float)[headerless])
    keep = np.all(np.isfinite(values), axis=1)
    if not keep.any():
        return None
    order = np.argsort(stamps[keep], kind="stable")
    return Series(stamp_s=stamps[keep][order], values=values[keep][order])


def _polygons(messages: tuple[tuple[int, Any], ...]) -> PolygonSeries | None:
    rows = []
    for _, msg in messages:
        vertices = np.array([[p.x, p.y, p.z] for p in msg.polygon.points], dtype=float).reshape(-1, 3)
        if np.all(np.isfinite(vertices)):
            rows.append((_stamp_s(msg), vertices))
    if not rows:
        return None
    rows.sort(key=lambda r: r[0])
    return PolygonSeries(stamp_s=np.array([r[0] for r in rows]), vertices=tuple(r[1] for r in rows))


def numeric_values(status: Any) -> dict[str, float]:
    """The numeric key/values of a DiagnosticStatus; text values (solver status, paths) are left out."""
    numeric = {}
    for pair in status.values:
        try:
            numeric[pair.key] = float(pair.value)
        except ValueError:
            continue
    return numeric


def _diagnostics(messages: tuple[tuple[int, Any], ...]) -> dict[str, NodeDiagnostics]:
    per_node: dict[str, list[tuple[float, dict[str, float]]]] = {}
    for _, msg in messages:
        stamp = _stamp_s(msg)
        for status in msg.status:
            per_node.setdefault(status.name, []).append((stamp, numeric_values(status)))
    result = {}
    for name, rows in per_node.items():
        rows.sort(key=lambda r: r[0])
        keys = sorted({key for _, values in rows for key in values})
        result[name] = NodeDiagnostics(
            name=name,
            stamp_s=np.array([r[0] for r in rows]),
            values={key: np.array([values.get(key, np.nan) for _, values in rows]) for key in keys},
        )
    return result
