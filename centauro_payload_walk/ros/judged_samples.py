"""The judged topics and their samples: how scenario_driver reads each topic it judges (live as raw CDR, or from
a bag), and the samples kept as raw bytes and decoded in chunks into the analysis's RunLog."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from geometry_msgs.msg import InertiaStamped, PointStamped, PolygonStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, UInt8MultiArray, UInt32

from centauro_payload_walk.analysis.run_data import POLYGON_KEY
from centauro_payload_walk.analysis.run_log import RunLog
from centauro_payload_walk.contract import FOOT_KEYS, topic
from centauro_payload_walk.robot_model import BASE_FRAME
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.cdr_layout import CdrLayout


@dataclass(frozen=True)
class JudgedTopic:
    """How the analysis reads one topic: `values(msg)` -> (header stamp or None, values); `layout`: the fixed
    CDR layout the publisher normally uses (fast path; any other message takes deserialize_message)."""

    msg_type: type
    values: Callable[[Any], tuple[float | None, Sequence[float]]]
    layout: Callable[[], CdrLayout] | None = None
    layout_values: slice = field(default_factory=lambda: slice(None))


def _stamped(name: str) -> Callable[[Any], tuple[float | None, Sequence[float]]]:
    def values(msg: Any) -> tuple[float | None, Sequence[float]]:
        v = getattr(msg, name)
        return from_msg.stamp_s(msg.header.stamp), (v.x, v.y, v.z)
    return values


def _wrench(msg: WrenchStamped) -> tuple[float | None, Sequence[float]]:
    f = msg.wrench.force
    return from_msg.stamp_s(msg.header.stamp), (f.x, f.y, f.z)


def _odom(msg: Odometry) -> tuple[float | None, Sequence[float]]:
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    return from_msg.stamp_s(msg.header.stamp), (p.x, p.y, p.z, o.x, o.y, o.z, o.w)


def _payload_mass(msg: InertiaStamped) -> tuple[float | None, Sequence[float]]:
    c = msg.inertia.com
    return from_msg.stamp_s(msg.header.stamp), (msg.inertia.m, c.x, c.y, c.z)


def _polygon(msg: PolygonStamped) -> tuple[float | None, Sequence[float]]:
    return from_msg.stamp_s(msg.header.stamp), [c for p in msg.polygon.points for c in (p.x, p.y, p.z)]


def _point_layout(key: str, convert: Callable[..., Any]) -> Callable[[], CdrLayout]:
    return lambda: CdrLayout(lambda t, x: convert(t, topic(key).frame, x), 3)


def _judged_topics() -> dict[str, JudgedTopic]:
    topics: dict[str, JudgedTopic] = {}
    for key in ("gt_com", "gt_cop", "gt_zmp", "est_com", "gt_payload_location"):
        topics[key] = JudgedTopic(PointStamped, _stamped("point"), _point_layout(key, to_msg.point_stamped))
    for key in ("gt_com_offset", "est_com_offset"):
        topics[key] = JudgedTopic(Vector3Stamped, _stamped("vector"), _point_layout(key, to_msg.vector3_stamped))
    for leg in FOOT_KEYS:  # the estimated forces only: NOT_JUDGED_LIVE
        key = f"est_contact_force_{leg}"
        topics[key] = JudgedTopic(WrenchStamped, _wrench, _point_layout(key, to_msg.wrench_stamped))
    for key in ("gt_odom", "wbc_model_odom"):
        topics[key] = JudgedTopic(Odometry, _odom, lambda key=key: to_msg.odometry_layout(topic(key).frame, BASE_FRAME),
                                  slice(0, 7))
    topics["planner_contacts"] = JudgedTopic(UInt8MultiArray, lambda m: (None, list(m.data)))
    topics[POLYGON_KEY] = JudgedTopic(PolygonStamped, _polygon)
    topics["gt_non_foot_contacts"] = JudgedTopic(UInt32, lambda m: (None, [m.data]))
    for key in ("gt_payload_mass", "est_payload_hands", "est_payload_confidence"):
        topics[key] = JudgedTopic(Float64MultiArray, lambda m: (None, m.data))
    topics["gt_payload_mass"] = dataclasses.replace(
        topics["gt_payload_mass"], layout=lambda: to_msg.float64_array_layout(2))
    topics["est_payload_mass"] = JudgedTopic(InertiaStamped, _payload_mass)
    return topics


JUDGED_TOPICS = _judged_topics()
# Recorded, and judged from a bag, but not by the driver: the true contact forces feed only the simulator's own
# check (their sum against the weight, in metrics.json, not in the judged table); the estimated sum is judged
# against the weight from the true payload. 4 x ground_truth_rate_hz deliveries per sim second fewer.
NOT_JUDGED_LIVE = {f"gt_contact_force_{leg}": "not subscribed by scenario_driver (judged from a bag)"
                   for leg in FOOT_KEYS}


class JudgedSamples:
    """Raw samples of the judged topics (contract key, sim time at arrival [s], CDR) into a RunLog, decoded
    `chunk` samples of a topic at a time: the driver keeps the bytes of at most `chunk` messages per topic and the
    run as RunLog's arrays, and decodes no message in the callback. A sample's stamp is its header stamp, or the
    arrival time for a topic without a header; bytes the deserialiser cannot read are counted in `malformed`.
    With `until_s` samples stamped at or after it are dropped: judging from a bag, whose log times are the recorder's
    clock when it took each message, later than their stamps by as much as the recorder lags."""

    def __init__(self, log: RunLog | None = None, chunk: int = 1000, until_s: float | None = None) -> None:
        self.log = log if log is not None else RunLog()
        self.malformed = 0
        self.first_stamp_s: dict[str, float] = {}  # topic key -> its earliest header stamp kept (topics with one)
        self._until_s = until_s
        self._chunk = chunk
        self._pending: dict[str, list[tuple[float, bytes]]] = {key: [] for key in JUDGED_TOPICS}
        self._layouts: dict[str, CdrLayout | None] = {}

    def add(self, key: str, arrived_s: float, data: bytes) -> None:
        pending = self._pending[key]
        pending.append((arrived_s, data))
        if len(pending) >= self._chunk:
            self._decode(key)

    def flush(self) -> RunLog:
        """Decodes what is pending; the log then holds every sample added."""
        for key in self._pending:
            self._decode(key)
        return self.log

    def _decode(self, key: str) -> None:
        judged, pending = JUDGED_TOPICS[key], self._pending[key]
        if key not in self._layouts:
            self._layouts[key] = judged.layout() if judged.layout is not None else None
        layout = self._layouts[key]
        for arrived_s, data in pending:
            decoded = layout.decode(data) if layout is not None else None
            if decoded is not None:
                stamp_s, values = decoded[0], decoded[1][judged.layout_values]
            else:
                try:
                    stamp_s, values = judged.values(deserialize_message(data, judged.msg_type))
                except Exception:  # whatever the deserialiser raises for bytes it cannot read
                    self.malformed += 1
                    continue
            if stamp_s is None:
                stamp_s = arrived_s
            elif self._until_s is None or stamp_s < self._until_s:
                self.first_stamp_s[key] = min(stamp_s, self.first_stamp_s.get(key, stamp_s))
            if self._until_s is not None and stamp_s >= self._until_s:
                continue
            if key == POLYGON_KEY:
                self.log.add_polygon(stamp_s, np.asarray(values, dtype=float).reshape(-1, 3))
            else:
                self.log.add(key, stamp_s, values)
        pending.clear()
