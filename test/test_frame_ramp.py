"""The gait frame's speed ramp (pure): a time warp of the constant-command path."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.footsteps import GaitFrame
from centauro_payload_walk.planner.frame_ramp import FrameRamp


def test_the_share_rises_linearly_from_the_start() -> None:
    ramp = FrameRamp(start_s=2.0, duration_s=4.0)
    assert [ramp.share(t) for t in (1.0, 2.0, 3.0, 6.0, 60.0)] == pytest.approx([0.0, 0.0, 0.25, 1.0, 1.0])


def test_elapsed_time_is_the_integral_of_the_share() -> None:
    ramp = FrameRamp(start_s=2.0, duration_s=4.0)
    assert ramp.elapsed_s(2.0, 6.0) == pytest.approx(2.0)  # half the ramp's duration
    assert ramp.elapsed_s(2.0, 10.0) == pytest.approx(2.0 + 4.0)
    assert ramp.elapsed_s(7.0, 9.5) == pytest.approx(2.5)  # after the ramp: the time itself
    assert ramp.elapsed_s(0.0, 2.0) == 0.0
    times = np.arange(2.0, 10.0 + 1e-9, 0.01)  # in 10 ms pieces (the planner's steps) as in one go
    pieces = sum(ramp.elapsed_s(float(a), float(b)) for a, b in itertools.pairwise(times))
    assert pieces == pytest.approx(ramp.elapsed_s(2.0, 10.0), abs=1e-9)
    numeric = sum(ramp.share(0.5 * float(a + b)) * 0.01 for a, b in itertools.pairwise(times))
    assert numeric == pytest.approx(ramp.elapsed_s(2.0, 10.0), abs=1e-6)


def test_no_ramp_is_the_time_itself() -> None:
    ramp = FrameRamp(start_s=1.0, duration_s=0.0)
    assert ramp.share(1.0 + 1e-9) == 1.0
    assert ramp.elapsed_s(1.5, 4.0) == pytest.approx(2.5)


def test_a_turning_frame_moves_along_the_same_arc() -> None:
    ramp = FrameRamp(start_s=0.0, duration_s=6.0)
    frame = GaitFrame(0.0, 0.0, 0.0)
    ramped = frame.advanced(-0.05, 0.0, 0.1, ramp.elapsed_s(0.0, 10.0))
    assert ramped == frame.advanced(-0.05, 0.0, 0.1, 7.0)
    assert ramped.yaw_rad == pytest.approx(0.7)


@pytest.mark.parametrize("start_s, duration_s", [(0.0, -1.0), (float("nan"), 1.0), (0.0, float("inf"))])
def test_a_bad_ramp_is_refused(start_s: float, duration_s: float) -> None:
    with pytest.raises(InputError, match="ramp"):
        FrameRamp(start_s, duration_s)
