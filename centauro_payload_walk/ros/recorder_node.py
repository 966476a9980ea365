"""`bag_recorder`: records discovered topics (all or a selection) into a rosbag2 MCAP directory.

Subscriptions are generic (raw CDR bytes); messages are queued by the callbacks and written by a steady-clock
timer, the open chunk is flushed every `flush_period_s` and on a call of /bag_recorder/flush (std_srvs/Trigger: the
scenario driver judges a recorded run from the bag, ros/scenario_driver_node.py). Log times come from the node clock,
i.e. the sim clock with use_sim_time. SIGINT/SIGTERM end the spin; destroy_node then writes what is queued and
finalises the bag.
"""

from __future__ import annotations

import functools
import importlib
import sys
import threading
import time
from collections import deque
from datetime import datetime
from typing import Any

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from centauro_payload_walk.contract import service_name, topic_name
from centauro_payload_walk.errors import BagError, ConfigError, InputError
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.recording.bag_writer import BagWriter
from centauro_payload_walk.recording.recorder_config import RecorderConfig
from centauro_payload_walk.recording.topic_info import RecordedTopic
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.from_msg import header_stamp_s, offered_qos
from centauro_payload_walk.ros.input_clock import InputClock
from centauro_payload_walk.ros.node_main import run_node
from centauro_payload_walk.ros.parameters import ConfigParameters, ParamSpec

NODE_NAME = "bag_recorder"
SPECS = (
    ParamSpec("bag_path", "rosbag2 directory to create; empty = bags/run_<date_time>", read_only=True),
    ParamSpec("topics", "topics to record, separated by spaces or commas; empty = all discovered topics"),
    ParamSpec("exclude_topics", "topics never to record (same format)"),
    ParamSpec("compression", "MCAP chunk compression: zstd, lz4 or none", read_only=True),
    ParamSpec("chunk_size_bytes", "chunk size that closes a chunk [bytes]", 1024, 1 << 30, read_only=True),
    ParamSpec("flush_period_s", "the open chunk goes to disk at least this often [s]", 0.01, 3600.0),
    ParamSpec("write_period_s", "queued messages are written at this pace [s]", 0.001, 10.0, read_only=True),
    ParamSpec("discovery_period_s", "how often new topics are looked for [s]", 0.05, 3600.0, read_only=True),
    ParamSpec("queue_depth", "subscription queue depth per topic", 1, 100000, read_only=True),
    ParamSpec("max_duration_s", "stop and finalise after this long [s]; 0 = until stopped", 0.0, 1e7),
)


class BagRecorder(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self._params = ConfigParameters(self, NODE_NAME, SPECS, RecorderConfig.from_parameters)
        config = self._params.config
        self.bag_path = config.resolved_bag_path(datetime.now())
        self._writer = BagWriter(self.bag_path, config.compression, config.chunk_size_bytes)
        self._queue: deque[tuple[str, int, bytes]] = deque()
        self._writing = threading.RLock()  # the write timer and finish(): a finish may come from another thread
        self._recording: dict[str, Subscription] = {}
        self._unrecordable: set[str] = set()
        self._messages_written = 0
        self._stats = LoopStats(period_s=config.write_period_s)
        self._diagnostics = NodeDiagnostics(self, self._stats, extra=self._diagnostic_values)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # the node clock's rcl handle: what Clock.now() reads, without its Time object (2.2 -> 0.5 us a message)
        self._sim_clock = self.get_clock().handle
        self._started_s = time.monotonic()
        self._last_flush_s = self._started_s
        # One group: callbacks, discovery and writing never run concurrently, even on a multi-threaded executor.
        self._group = MutuallyExclusiveCallbackGroup()
        # the sim clock from /clock's bytes: rclpy's TimeSource reader deserialised every tick into Python
        self._input_clock = InputClock(self)
        self.create_subscription(ClockMsg, topic_name("clock"), self._on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                                 callback_group=self._group, raw=True)
        self.create_timer(config.write_period_s, self._write_queued, callback_group=self._group, clock=self._steady)
        self.create_timer(config.discovery_period_s, self._discover, callback_group=self._group, clock=self._steady)
        self.create_service(Trigger, service_name("recorder_flush"), self._on_flush, callback_group=self._group)
        self._discover()
        self.get_logger().info(f"recording into {self.bag_path}")

    def _discover(self) -> None:
        config = self._params.config
        for name, types in self.get_topic_names_and_types():
            if name in self._recording and not config.selects(name):
                self.destroy_subscription(self._recording.pop(name))
            if name in self._recording or name in self._unrecordable or not config.selects(name):
                continue
            self._subscribe(name, types[0], config)

    def _subscribe(self, name: str, type_name: str, config: RecorderConfig) -> None:
        message_class = _message_class(type_name)
        publishers = self.get_publishers_info_by_topic(name)
        if message_class is None or not publishers:
            if message_class is None:
                self._unrecordable.add(name)
                self.get_logger().warning(f"not recording {name}: type {type_name} is not importable here")
            return  # no publisher yet: the topic is only subscribed to; look again at the next discovery
        if not self._writer.has_topic(name):
            hashes = {str(p.topic_type_hash) for p in publishers if str(p.topic_type_hash).startswith("RIHS01_")}
            self._writer.add_topic(
                RecordedTopic(
                    name=name,
                    type=type_name,
                    type_description_hash=hashes.pop() if len(hashes) == 1 else "",  # "" = from the definition
                    offered_qos=tuple(offered_qos(p.qos_profile) for p in publishers),
                )
            )
        self._recording[name] = self.create_subscription(
            message_class,
            name,
            functools.partial(self._enqueue, name),
            _request_qos(publishers, config.queue_depth),
            callback_group=self._group,
            raw=True,
        )

    def _on_clock(self, data: bytes) -> None:
        try:
            self._input_clock.advance_s(header_stamp_s(data))  # a Clock's first field has a header stamp's layout
        except InputError as err:
            self._diagnostics.reject("clock", str(err))

    def _enqueue(self, topic: str, data: bytes) -> None:
        self._queue.append((topic, self._sim_clock.get_now().nanoseconds, data))

    def _write_queued(self) -> None:
        with self._writing:
            self._write_queued_locked()

    def _write_queued_locked(self) -> None:
        if self._writer.closed:  # max_duration_s reached: the spin is ending
            return
        started = time.perf_counter()
        self._drain()
        now_s = time.monotonic()
        config = self._params.config
        if now_s - self._last_flush_s >= config.flush_period_s:
            self._writer.flush()
            self._last_flush_s = now_s
        self._stats.record(time.perf_counter() - started)
        if config.max_duration_s > 0.0 and now_s - self._started_s >= config.max_duration_s:
            self.get_logger().info(f"max_duration_s = {config.max_duration_s} s reached, stopping")
            self.finish()
            self.context.try_shutdown()

    def _drain(self) -> None:
        while self._queue:
            topic, log_time_ns, data = self._queue.popleft()
            try:
                self._writer.write(topic, log_time_ns, data)
                self._messages_written += 1
            except BagError as err:
                self._diagnostics.reject(f"message on {topic}", str(err))

    def _on_flush(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Everything received so far goes to disk (in this callback group, so after the messages queued before)."""
        if self._writer.closed:
            response.success, response.message = False, "the bag is closed"
            return response
        self._drain()
        self._writer.flush()
        self._last_flush_s = time.monotonic()
        response.success = True
        response.message = f"{self._messages_written} messages on disk in {self.bag_path}"
        return response

    def finish(self) -> None:
        """Writes what is queued and finalises the bag (idempotent; from any thread: a finish while the executor
        ran the write timer interleaved their writes, and the bag's end magic was invalid, once in a loaded CI)."""
        with self._writing:
            if self._writer.closed:
                return
            self._drain()
            summary = self._writer.close()
        line = f"bag {self.bag_path} closed: {summary.message_count} messages on {len(summary.topics)} topics"
        if self.context.ok():
            self.get_logger().info(line)
        else:  # after SIGINT/SIGTERM the logger can no longer reach /rosout
            print(f"[{NODE_NAME}] {line}", file=sys.stderr)

    def destroy_node(self) -> None:
        self.finish()
        super().destroy_node()

    def _diagnostic_values(self) -> dict[str, object]:
        # Plain counters only: this runs on the diagnostics timer, outside the recorder's callback group.
        return {
            "bag_path": str(self.bag_path),
            "topics_recorded": len(self._recording),
            "messages_written": self._messages_written,
            "queued_messages": len(self._queue),
        }


def _message_class(type_name: str) -> type | None:
    parts = type_name.split("/")
    if len(parts) != 3:
        return None
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)  # type: ignore[no-any-return]
    except (ImportError, AttributeError):
        return None


def _request_qos(publishers: list[Any], depth: int) -> QoSProfile:
    """Reliable / transient-local only if every publisher offers it, so the subscription matches them all."""
    profiles = [p.qos_profile for p in publishers]
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def main(args: list[str] | None = None, **node_kwargs: Any) -> int:
    try:
        return run_node(lambda: BagRecorder(**node_kwargs), args=args, interrupt_building=False)  # opens the bag
    except (BagError, ConfigError) as err:
        print(f"{NODE_NAME}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
