"""Record topics into a rosbag2 directory with MCAP storage (Ctrl-C or SIGTERM finalises the bag).

Runs the `bag_recorder` node; the options override its parameters (defaults: config/bag_recorder.yaml).
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record (default: all)")
    parser.add_argument("--output", "-o", metavar="DIR", help="bag directory to create (default: bags/run_<time>)")
    parser.add_argument("--exclude", nargs="+", default=[], metavar="TOPIC", help="topics not to record")
    parser.add_argument("--compression", choices=("zstd", "lz4", "none"), help="MCAP chunk compression")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until stopped)")
    parser.add_argument("--use-sim-time", action="store_true", help="log times from /clock")


def parameter_values(args: argparse.Namespace) -> dict[str, object]:
    """The node parameters this command line sets (the rest keep their YAML defaults)."""
    values: dict[str, object] = {"use_sim_time": bool(args.use_sim_time)}
    if args.topics:
        values["topics"] = " ".join(args.topics)
    if args.exclude:
        values["exclude_topics"] = " ".join(args.exclude)
    if args.output:
        values["bag_path"] = str(args.output)
    if args.compression:
        values["compression"] = args.compression
    if args.duration is not None:
        values["max_duration_s"] = float(args.duration)
    return values


def run(args: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    from centauro_payload_walk.ros.recorder_node import main

    overrides = [Parameter(name, value=value) for name, value in parameter_values(args).items()]
    return main(args=[sys.argv[0]], parameter_overrides=overrides)
