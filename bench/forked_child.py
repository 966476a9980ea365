"""A what-if from the middle of a headless run: the process forks, the child plays it and sends back one result
row, the parent goes on from where it was (bench_planner_reset.py, bench_controller_gap.py)."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from centauro_payload_walk.analysis.metrics import JudgingCriteria, fall_mask, tilt_rad
from sim_bridge.simulation import GroundTruth


def in_child(work: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """`work()` in a forked child; its row (JSON-able) back through a pipe."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        os.write(write, json.dumps(work()).encode())
        os._exit(0)
    os.close(write)
    data = b""
    while chunk := os.read(read, 65536):
        data += chunk
    os.close(read)
    os.waitpid(pid, 0)
    return dict(json.loads(data))


def fallen(truth: GroundTruth, criteria: JudgingCriteria) -> bool:
    """The judged fall criteria a headless child can check every tick: pelvis height, tilt (left out before, so a
    robot tipped over without losing height was not counted), non-foot contacts."""
    tilt = tilt_rad(np.asarray(truth.pelvis_orientation_xyzw)[None, :])  # the ground at z = 0
    return bool(fall_mask(np.array([truth.pelvis_position_m[2]]), tilt, np.array([truth.non_foot_contacts]),
                          criteria)[0])


def gait_phase_parser(description: str | None, every_s: float) -> argparse.ArgumentParser:
    """The options of a sweep over gait phases: what-ifs from --from to --to every --every s, each played --after s."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--from", dest="start_s", type=float, default=8.0)
    parser.add_argument("--to", dest="end_s", type=float, default=14.0)
    parser.add_argument("--every", dest="every_s", type=float, default=every_s)
    parser.add_argument("--after", dest="after_s", type=float, default=8.0)
    return parser
