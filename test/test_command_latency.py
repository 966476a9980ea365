"""sim_bridge/command_latency.py: which command drives which step in real time (ROS-free)."""

from __future__ import annotations

import numpy as np
import pytest

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.sensor_samples import JointCommand
from sim_bridge.command_latency import MAX_LATENCY_TICKS, CommandLatency

DT = 0.005


def _command(tick: int) -> JointCommand:
    return JointCommand(tick * DT, ("j",), np.array([float(tick)]), np.zeros(1))


def _due_tick(queue: CommandLatency, tick: int) -> int | None:
    command = queue.due(tick * DT)
    return None if command is None else int(command.position_rad[0])


def test_latency_zero_steps_each_tick_with_its_own_command() -> None:
    queue = CommandLatency(0, DT)
    for tick in range(5):
        queue.offer(_command(tick))
        assert _due_tick(queue, tick) == tick
    assert _due_tick(queue, 5) is None  # nothing new: the caller holds the last one


def test_one_tick_latency_applies_the_command_of_the_tick_before() -> None:
    queue = CommandLatency(1, DT)
    queue.offer(_command(0))
    assert _due_tick(queue, 0) is None  # never early, even though it is there
    queue.offer(_command(1))
    assert _due_tick(queue, 1) == 0
    assert _due_tick(queue, 2) == 1
    assert queue.due_stamp_s(2 * DT) == pytest.approx(DT)


def test_a_late_command_leaves_the_newest_older_one_and_stale_ones_are_dropped() -> None:
    queue = CommandLatency(1, DT)
    for tick in (0, 1, 2):
        queue.offer(_command(tick))
    assert _due_tick(queue, 4) == 2  # commands 3 is late: 2 is the newest at or before the due stamp
    assert _due_tick(queue, 5) is None  # 0 and 1 went with it
    queue.offer(_command(2))  # a duplicate or an older stamp after a newer one changes nothing
    queue.offer(_command(5))
    queue.offer(_command(4))
    assert _due_tick(queue, 6) == 5


def test_bad_settings_are_refused() -> None:
    for latency in (-1, MAX_LATENCY_TICKS + 1):
        with pytest.raises(ConfigError, match="command_latency_ticks"):
            CommandLatency(latency, DT)
    with pytest.raises(ConfigError, match="control_period"):
        CommandLatency(1, 0.0)
