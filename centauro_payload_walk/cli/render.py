"""Replay recorded bags in the MuJoCo model offscreen and write a video (MP4 or GIF) or a snapshot strip (PNG).

    payload_walk render bags/test-1-reactive bags/test-1-nominal --out run.mp4
    payload_walk render bags/test-1-reactive --out strip.png --snapshots 6

Each bag's joint states and true pelvis pose (/sim/ground_truth/odom) pose the robot; drawn on the ground: the true
support polygon (green), the true ZMP (magenta), the CoM's ground projection (yellow) and the planner's footholds
(orange). Several bags play side by side on one clock. Real time by default (--speed 4: four times faster).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from centauro_payload_walk.errors import BagError, RenderError

EXIT_BAD_INPUT = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="rosbag2 directory or .mcap file")
    parser.add_argument("--out", "-o", type=Path, required=True, metavar="FILE",
                        help="run.mp4 or run.gif; a .png strip with --snapshots")
    parser.add_argument("--label", action="append", metavar="NAME",
                        help="name of a run, once per BAG in order (default: bag name)")
    parser.add_argument("--caption", default=None, help="text below the panels (default: the labels, 'vs')")
    parser.add_argument("--speed", type=float, default=1.0, help="sim seconds per video second (default: real time)")
    parser.add_argument("--fps", type=float, default=20.0, help="frames per video second (default: %(default)s)")
    parser.add_argument("--width", type=int, default=480, help="pixels per panel (default: %(default)s)")
    parser.add_argument("--height", type=int, default=360, help="pixels per panel (default: %(default)s)")
    parser.add_argument("--start", type=float, default=0.0, help="sim time from the run start [s] to begin at")
    parser.add_argument("--end", type=float, default=None, help="sim time from the run start [s] to stop at")
    parser.add_argument("--snapshots", type=int, default=None, metavar="N",
                        help="instead of a video: N frames evenly over the run, one row per bag (PNG)")
    parser.add_argument("--scenario", default=None, metavar="NAME",
                        help="draw this scenario's terrain (e.g. test-3's step; bags do not record it)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run(args: argparse.Namespace) -> int:
    from centauro_payload_walk.cli.analyze import run_labels

    try:
        labels = run_labels(args.bags, args.label)
        _check(args)
        return _render(args, labels)
    except (BagError, RenderError, ValueError) as err:
        print(f"payload_walk render: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:
        print(f"payload_walk render: error: {err.filename or args.out}: {err.strerror or err}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _check(args: argparse.Namespace) -> None:
    suffix = args.out.suffix.lower()
    if args.snapshots is None and suffix not in (".mp4", ".gif"):
        raise ValueError(f"{args.out}: the output must end in .mp4 or .gif (or use --snapshots N with a .png)")
    if args.snapshots is not None and suffix != ".png":
        raise ValueError(f"{args.out}: --snapshots writes a .png")
    if not 16 <= args.width <= 4096 or not 16 <= args.height <= 4096:
        raise ValueError(f"--width and --height must be in [16, 4096] px, got {args.width} x {args.height}")
    if args.snapshots is not None and not 1 <= args.snapshots <= 50:
        raise ValueError(f"--snapshots must be in [1, 50], got {args.snapshots}")
    if args.start < 0.0 or (args.end is not None and args.end <= args.start):
        raise ValueError(f"need 0 <= --start < --end, got {args.start}, {args.end}")


def _render(args: argparse.Namespace, labels: list[str]) -> int:
    import numpy as np

    from centauro_payload_walk.analysis.progress import StderrProgress
    from centauro_payload_walk.render.gl_backend import select_gl_backend
    from centauro_payload_walk.render.replay import load_replay
    from centauro_payload_walk.robot_model import load_robot_model
    from centauro_payload_walk.scenario import load_scenario
    from centauro_payload_walk.terrain import Terrain

    terrain = load_scenario(args.scenario).terrain if args.scenario else Terrain()  # ConfigError: a ValueError
    robot = load_robot_model()
    replays = []
    for bag, label in zip(args.bags, labels):
        progress = StderrProgress(f"reading {label}", enabled=False if args.quiet else None)
        replays.append(load_replay(bag, label, robot.joint_names, progress))
        progress.finish()
        for warning in replays[-1].warnings:
            print(f"payload_walk render: warning: {label}: {warning}", file=sys.stderr)
    end_s = max(replay.duration_s for replay in replays)
    if args.end is not None:
        end_s = min(end_s, args.end)
    if end_s <= args.start:
        raise ValueError(f"--start {args.start} s is past the end of the run(s) ({end_s:.1f} s)")
    backend = select_gl_backend()  # before anything imports mujoco
    from centauro_payload_walk.render.scene import SceneRenderer
    from centauro_payload_walk.render.video import VideoWriter, compose, frame_times_s, write_snapshot_strip

    renderer = SceneRenderer(args.width, args.height, robot=robot, terrain=terrain)
    started = time.monotonic()
    try:
        if args.snapshots is not None:
            times = np.linspace(args.start, end_s, args.snapshots)
            rows = [[renderer.render(replay.frame(float(t))) for t in times] for replay in replays]
            write_snapshot_strip(rows, labels, [float(t) for t in times], args.out)
            count = args.snapshots * len(replays)
            print(f"wrote {args.out}: {args.snapshots} snapshots x {len(replays)} run(s) "
                  f"({time.monotonic() - started:.1f} s wall, MUJOCO_GL={backend})")
            return 0
        times = args.start + frame_times_s(end_s - args.start, args.fps, args.speed)
        caption = args.caption if args.caption is not None else " vs ".join(labels)
        progress = StderrProgress("rendering", unit="s of sim", scale=1.0, enabled=False if args.quiet else None)
        with VideoWriter(args.out, args.fps) as video:
            for t in times:
                panels = [renderer.render(replay.frame(float(t))) for replay in replays]
                video.write(compose(panels, labels, float(t), caption))
                progress.update(float(t) - args.start, end_s - args.start)
            count = video.frames_written
        progress.finish()
    finally:
        renderer.close()
    wall_s = time.monotonic() - started
    print(f"wrote {args.out}: {count} frames of {len(replays)} run(s), {end_s - args.start:.1f} s of sim time at "
          f"{args.speed:g}x, {args.fps:g} fps; rendered in {wall_s:.1f} s wall ({count / max(wall_s, 1e-9):.1f} "
          f"frames/s, MUJOCO_GL={backend})")
    return 0
