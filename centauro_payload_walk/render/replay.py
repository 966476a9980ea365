"""A recorded run as what a replay draws: joint angles, the true pelvis pose, support polygon, ZMP, CoM and the
planner's footholds, each a time series on the header clock (sim time), looked up at any frame time.

Read with analysis/bag_reader (MCAP parsing, CRCs, damaged tails); this module only turns messages into arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from centauro_payload_walk.analysis.bag_reader import ProgressCallback, read_bag
from centauro_payload_walk.contract import topic
from centauro_payload_walk.errors import BagError

FOOTHOLD_MARKER = ("com_planner", 4)  # (ns, id) of the footholds in /com_planner/markers (ros/to_msg.planner_markers)
_REQUIRED = ("joint_states", "gt_odom")
_OPTIONAL = ("gt_support_polygon", "gt_zmp", "gt_com", "planner_markers")


@dataclass(frozen=True)
class Samples:
    """Values that hold from stamp_s[i] until the next stamp (a sample-and-hold signal)."""

    stamp_s: np.ndarray  # (n,) sorted
    values: Sequence[np.ndarray]  # n arrays (fixed or varying shape)

    def at(self, time_s: float) -> np.ndarray | None:
        """The latest value at or before `time_s` (None before the first sample)."""
        index = int(np.searchsorted(self.stamp_s, time_s, side="right")) - 1
        return None if index < 0 else self.values[index]


@dataclass(frozen=True)
class ReplayFrame:
    """What is drawn at one instant; overlays are None where the bag has no sample yet."""

    time_s: float  # relative to the run start
    joint_positions_rad: np.ndarray  # (39,) robot_model joint order
    pelvis_position_m: np.ndarray  # (3,) world
    pelvis_orientation_xyzw: np.ndarray  # (4,)
    support_polygon_m: np.ndarray | None  # (k, 3)
    zmp_m: np.ndarray | None  # (3,)
    com_m: np.ndarray | None  # (3,)
    footholds_m: np.ndarray | None  # (f, 3) current stance points and planned touchdowns


@dataclass(frozen=True)
class Replay:
    label: str
    source: Path
    start_s: float  # header clock of the first joint state
    end_s: float
    joints: Samples = field(repr=False)
    pelvis: Samples = field(repr=False)  # (7,) position + quaternion xyzw
    support_polygon: Samples | None = field(repr=False)
    zmp: Samples | None = field(repr=False)
    com: Samples | None = field(repr=False)
    footholds: Samples | None = field(repr=False)
    warnings: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def frame(self, time_s: float) -> ReplayFrame:
        """The state `time_s` after the start (clamped to the run)."""
        t = self.start_s + min(max(time_s, 0.0), self.duration_s)
        joints, pelvis = self.joints.at(t), self.pelvis.at(t)
        if pelvis is None:  # the first pose came after the first joint state: hold the first pose
            pelvis = self.pelvis.values[0]
        assert joints is not None  # start_s is the first joint state
        return ReplayFrame(
            time_s=t - self.start_s,
            joint_positions_rad=joints,
            pelvis_position_m=pelvis[:3],
            pelvis_orientation_xyzw=pelvis[3:],
            support_polygon_m=_at(self.support_polygon, t),
            zmp_m=_at(self.zmp, t),
            com_m=_at(self.com, t),
            footholds_m=_at(self.footholds, t),
        )


def _at(samples: Samples | None, time_s: float) -> np.ndarray | None:
    return None if samples is None else samples.at(time_s)


def load_replay(
    path: Path | str, label: str, joint_names: Sequence[str], progress: ProgressCallback | None = None
) -> Replay:
    """Reads what a replay needs from the bag at `path`; BagError if it has no joint states or pelvis poses."""
    specs = {key: topic(key) for key in (*_REQUIRED, *_OPTIONAL)}
    contents = read_bag(path, [spec.name for spec in specs.values()], progress)
    warnings = list(contents.warnings)
    messages: dict[str, tuple[tuple[int, Any], ...]] = {}
    for key, spec in specs.items():
        found = contents.topic_types.get(spec.name)
        if found == spec.type and contents.messages.get(spec.name):
            messages[key] = contents.messages[spec.name]
        elif key in _REQUIRED:
            why = "is not in the bag" if found is None else (
                f"has type {found}, expected {spec.type}" if found != spec.type else "has no readable messages")
            raise BagError(Path(path), f"cannot replay: topic {spec.name} {why}")
        else:
            warnings.append(f"{spec.name} not drawn: " + ("not in the bag" if found is None else "no usable messages"))

    joints = _joint_samples(messages["joint_states"], joint_names)
    if joints is None:
        raise BagError(Path(path), f"cannot replay: no {topic('joint_states').name} message names all "
                                   f"{len(joint_names)} joints with finite positions")
    pelvis = _samples(messages["gt_odom"], lambda m: [*_xyz(m.pose.pose.position), *_xyzw(m.pose.pose.orientation)])
    if pelvis is None:
        raise BagError(Path(path), f"cannot replay: no finite pose on {topic('gt_odom').name}")
    return Replay(
        label=label,
        source=Path(path),
        start_s=float(joints.stamp_s[0]),
        end_s=float(joints.stamp_s[-1]),
        joints=joints,
        pelvis=pelvis,
        support_polygon=_optional(messages, "gt_support_polygon",
                                  lambda m: [_xyz(p) for p in m.polygon.points], rows=True),
        zmp=_optional(messages, "gt_zmp", lambda m: _xyz(m.point)),
        com=_optional(messages, "gt_com", lambda m: _xyz(m.point)),
        footholds=_foothold_samples(messages.get("planner_markers", ())),
        warnings=tuple(warnings),
    )


def _stamp_s(msg: Any) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


def _xyz(v: Any) -> list[float]:
    return [float(v.x), float(v.y), float(v.z)]


def _xyzw(q: Any) -> list[float]:
    return [float(q.x), float(q.y), float(q.z), float(q.w)]


def _samples(items: Sequence[tuple[int, Any]], extract: Any, rows: bool = False) -> Samples | None:
    kept = []
    for _, msg in items:
        values = np.asarray(extract(msg), dtype=float)
        if rows:
            values = values.reshape(-1, 3)
        if values.size and np.all(np.isfinite(values)):
            kept.append((_stamp_s(msg), values))
    if not kept:
        return None
    kept.sort(key=lambda item: item[0])
    return Samples(stamp_s=np.array([s for s, _ in kept]), values=[v for _, v in kept])


def _optional(messages: dict[str, tuple[tuple[int, Any], ...]], key: str, extract: Any,
              rows: bool = False) -> Samples | None:
    return _samples(messages[key], extract, rows) if key in messages else None


def _joint_samples(items: Sequence[tuple[int, Any]], joint_names: Sequence[str]) -> Samples | None:
    """Joint positions in `joint_names` order; messages that miss a joint or carry NaN are skipped."""
    def extract(msg: Any) -> list[float]:
        by_name = dict(zip(msg.name, np.asarray(msg.position, dtype=float)))
        if len(msg.name) != len(msg.position) or not all(name in by_name for name in joint_names):
            return []
        return [by_name[name] for name in joint_names]

    return _samples(items, extract)


def _foothold_samples(items: Sequence[tuple[int, Any]]) -> Samples | None:
    ns, marker_id = FOOTHOLD_MARKER
    kept = []
    for _, msg in items:
        for marker in msg.markers:
            if marker.ns == ns and marker.id == marker_id and marker.points:
                points = np.array([_xyz(p) for p in marker.points], dtype=float)
                if np.all(np.isfinite(points)):
                    kept.append((_stamp_s(marker), points))
    if not kept:
        return None
    kept.sort(key=lambda item: item[0])
    return Samples(stamp_s=np.array([s for s, _ in kept]), values=[v for _, v in kept])
