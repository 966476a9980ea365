"""Throughput of the bag writer (per compression) and of `payload_walk analyze` on a long synthetic bag.

The bag is the test suite's synthetic walk (test/test_analysis_bag.py) at 200 Hz. Prints two tables.

    /work/venv/bin/python bench/bench_recording.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.analysis.plots import write_plots
from centauro_payload_walk.analysis.run_analysis import analyse_run
from centauro_payload_walk.analysis.run_data import load_run
from centauro_payload_walk.recording.bag_writer import COMPRESSIONS, BagWriter
from centauro_payload_walk.recording.topic_info import RecordedTopic
from centauro_payload_walk.robot_model import load_robot_model

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))
from test_analysis_bag import write_synthetic_bag


def bench_writer(directory: Path, messages: int) -> list[tuple[str, float, float, float]]:
    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=1, nanosec=2)
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="world")
    names = [f"j{i}" for i in range(39)]
    joint_state = types["sensor_msgs/msg/JointState"](
        header=header, name=names, position=np.full(39, 0.1), velocity=np.full(39, 0.2), effort=np.full(39, 3.0)
    )
    data = bytes(store.serialize_cdr(joint_state, "sensor_msgs/msg/JointState"))
    rows = []
    for compression in COMPRESSIONS:
        started = time.perf_counter()
        with BagWriter(directory / compression, compression=compression) as writer:
            writer.add_topic(RecordedTopic("/joint_states", "sensor_msgs/msg/JointState", ""))
            for i in range(messages):
                writer.write("/joint_states", 5_000_000 * i, data)
                if i % 1000 == 999:
                    writer.flush()  # the recorder's default pace: 200 Hz, flushed every second
        elapsed = time.perf_counter() - started
        size = sum(p.stat().st_size for p in (directory / compression).glob("*.mcap"))
        rows.append((compression, messages / elapsed, len(data) * messages / elapsed / 1e6, size / 1e6))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="sim time of the synthetic bag")
    parser.add_argument("--messages", type=int, default=20000, help="JointState messages per writer row")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        print("| compression | messages/s | payload MB/s | file MB |")
        print("|---|---|---|---|")
        for compression, rate, mbps, size in bench_writer(directory, args.messages):
            print(f"| {compression} | {rate:,.0f} | {mbps:.1f} | {size:.2f} |")

        samples = int(args.seconds / 0.005)
        write_synthetic_bag(directory / "walk", samples=samples, period_s=0.005)
        size_mb = sum(p.stat().st_size for p in (directory / "walk").glob("*.mcap")) / 1e6
        nominal_mass_kg = load_robot_model().total_mass_kg
        started = time.perf_counter()
        run = load_run(directory / "walk", "walk")
        read_s = time.perf_counter() - started
        started = time.perf_counter()
        analysis = analyse_run(run, JudgingCriteria(), nominal_mass_kg)
        metrics_s = time.perf_counter() - started
        started = time.perf_counter()
        write_plots([analysis], directory / "out")
        plots_s = time.perf_counter() - started
        print()
        print(f"| synthetic bag: {args.seconds:g} s at 200 Hz, {size_mb:.1f} MB | time [s] |")
        print("|---|---|")
        print(f"| read + decode | {read_s:.2f} |")
        print(f"| metrics | {metrics_s:.2f} |")
        print(f"| plots | {plots_s:.2f} |")


if __name__ == "__main__":
    main()
