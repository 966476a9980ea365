"""`payload_walk`: one entry point, one module per subcommand (each exposes `add_arguments` and `run`)."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

SUBCOMMANDS = {
    "up": ("centauro_payload_walk.cli.up", "start the node graph (bridge, estimator, planner, controller, driver)"),
    "demo": ("centauro_payload_walk.cli.demo", "the main job: stand/walk with payload, record, print the analysis"),
    "record": ("centauro_payload_walk.cli.record", "record topics into a rosbag2 MCAP directory"),
    "analyze": ("centauro_payload_walk.cli.analyze", "analyse one or more bags: metrics.json, report, plots"),
    "render": ("centauro_payload_walk.cli.render", "video (MP4/GIF) or snapshots of bags replayed in the MuJoCo model"),
    "param": ("centauro_payload_walk.cli.param", "list/get/set/dump parameters of a running node (like ros2 param)"),
    "sweep": ("centauro_payload_walk.cli.sweep", "run a campaign of headless runs (local pool or Ray), or report it"),
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="payload_walk", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name != module_name:
                raise
            continue
        sub_parser = sub.add_parser(name, help=help_text, description=module.__doc__)
        module.add_arguments(sub_parser)
        sub_parser.set_defaults(run=module.run)
    args = parser.parse_args(argv)
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())
