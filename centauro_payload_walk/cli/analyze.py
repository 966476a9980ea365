"""Analyse recorded bags offline (no ROS process needed): metrics.json, report.md and the paper's plots.

Several bags are compared side by side (e.g. reactive vs nominal). A bag that cannot be read gives one error
line and exit status 2; a topic missing from a bag only marks the metrics that need it as unavailable.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from centauro_payload_walk.errors import BagError

EXIT_BAD_INPUT = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="rosbag2 directory or .mcap file")
    parser.add_argument("--out", "-o", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument(
        "--label", action="append", metavar="NAME", help="name of a run, once per BAG in order (default: bag name)"
    )
    parser.add_argument("--no-plots", action="store_true", help="only metrics.json and report.md")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def run_labels(bags: Sequence[Path], labels: Sequence[str] | None) -> list[str]:
    if labels:
        if len(labels) != len(bags):
            raise ValueError(f"{len(labels)} --label for {len(bags)} bags")
        names = list(labels)
    else:
        names = [bag.stem if bag.is_file() else bag.resolve().name for bag in bags]
    seen: dict[str, int] = {}
    unique = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        unique.append(name if seen[name] == 1 else f"{name}#{seen[name]}")
    return unique


def run(args: argparse.Namespace) -> int:
    # Heavy imports (pinocchio, matplotlib) only now: `payload_walk --help` stays fast.
    from centauro_payload_walk.analysis.metrics import JudgingCriteria
    from centauro_payload_walk.analysis.plots import write_plots
    from centauro_payload_walk.analysis.progress import StderrProgress
    from centauro_payload_walk.analysis.report import write_report
    from centauro_payload_walk.analysis.run_analysis import analyse_run
    from centauro_payload_walk.analysis.run_data import load_run
    from centauro_payload_walk.robot_model import load_robot_model

    try:
        labels = run_labels(args.bags, args.label)
    except ValueError as err:
        return _fail(str(err))
    criteria = JudgingCriteria()
    analyses = []
    try:
        nominal_mass_kg = load_robot_model().total_mass_kg
        for bag, label in zip(args.bags, labels):
            progress = None if args.quiet else StderrProgress(f"reading {label}")
            run_data = load_run(bag, label, progress)
            if progress is not None:
                progress.finish()
            for warning in run_data.warnings:
                print(f"payload_walk analyze: warning: {label}: {warning}", file=sys.stderr)
            analyses.append(analyse_run(run_data, criteria, nominal_mass_kg))
        plots = [] if args.no_plots else write_plots(analyses, args.out)
        metrics_path, report_path = write_report(analyses, plots, args.out, criteria, nominal_mass_kg)
    except BagError as err:
        return _fail(str(err))
    except OSError as err:
        return _fail(f"{err.filename or args.out}: {err.strerror or err}")
    for analysis in analyses:
        print(_one_line(analysis.metrics))
    print(f"wrote {metrics_path}, {report_path} and {len(plots)} plot(s)")
    return 0


def _fail(message: str) -> int:
    print(f"payload_walk analyze: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _one_line(metrics: dict) -> str:
    parts = [f"{metrics['label']}: {metrics['duration_s']:.1f} s"]
    for group, point in (("zmp_violation", "ZMP"), ("cop_violation", "CoP")):
        if metrics[group].get("available"):
            parts.append(f"{point} outside {100 * metrics[group]['share']:.1f}% of samples")
    error = metrics["com_offset_error"]
    if error.get("available"):
        parts.append(f"CoM-offset error mean {100 * error['mean_m']:.1f} cm")
    walked = metrics["distance_walked"]
    if walked.get("available"):
        parts.append(f"walked {walked['forward_m']:.2f} m")
    falls = metrics["falls"]
    if falls.get("available"):
        parts.append("FELL" if falls["fell"] else "no fall")
    return ", ".join(parts)
