"""Degraded modes (ROS-free): silence after a few missed periods, named modes timed and counted."""

from __future__ import annotations

import pytest

from centauro_payload_walk.degraded_modes import DegradedMode, DegradedModes, Level, SilenceDetector
from centauro_payload_walk.errors import ConfigError

MODES = (DegradedMode("no_estimate", "est_com_offset", Level.WARN, "rests"),
         DegradedMode("no_joint_states", "joint_states", Level.ERROR, "nothing to do"))


def test_silence_is_a_few_missed_periods_counted_from_the_first_message() -> None:
    watch = SilenceDetector(period_s=0.01, max_missed_periods=5)
    assert not watch.silent(100.0)  # never heard: starting, not silent
    watch.heard(1.0)
    assert not watch.silent(1.05)
    assert watch.silent(1.0501)
    watch.heard(1.06)
    assert not watch.silent(1.06)
    assert not watch.silent(0.5)  # the clock went back (simulator reset): counting starts again
    assert watch.silent(0.5 + 0.051)
    with pytest.raises(ConfigError):
        SilenceDetector(0.01, 0.0)


def test_modes_are_entered_and_left_once_timed_and_counted() -> None:
    modes = DegradedModes(MODES)
    assert modes.set("no_estimate", False, 0.0) is None and modes.level == Level.OK
    entered = modes.set("no_estimate", True, 1.0)
    assert entered is not None and entered.entered and entered.at_s == 1.0
    assert modes.set("no_estimate", True, 1.5) is None  # logged once, not per check
    assert modes.level == Level.WARN and modes.since_s("no_estimate") == 1.0
    assert "no_estimate since 1.00 s sim time (est_com_offset silent): rests" in modes.message()
    modes.set("no_joint_states", True, 1.5)
    assert modes.level == Level.ERROR
    left = modes.set("no_estimate", False, 3.0)
    assert left is not None and not left.entered and left.lasted_s == pytest.approx(2.0)
    modes.set("no_estimate", True, 4.0)
    modes.set("no_estimate", False, 4.5)
    assert modes.entries("no_estimate") == 2
    assert modes.time_in_s("no_estimate") == pytest.approx(2.5)
    values = modes.diagnostic_values()
    assert values["degraded_no_estimate_time_s"] == pytest.approx(2.5)
    assert values["degraded_no_estimate"] is False and values["degraded_no_joint_states"] is True
    assert values["degraded_modes"] == "no_joint_states"
    with pytest.raises(ConfigError):
        DegradedModes((MODES[0], MODES[0]))
