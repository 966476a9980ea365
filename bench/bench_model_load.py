"""What loading CENTAURO's model costs each node process: example-robot-data's full load against the model-only load.

    .venv/bin/python bench/bench_model_load.py [--rounds 5]

Every node builds the nominal model at start (robot_model.load_robot_model). `example_robot_data.load` builds the
visual and collision geometry from the meshes as well; the project loads the URDF's kinematic and inertial model and
the SRDF's reference posture only. Each load runs in a fresh interpreter (imports done before the clock starts), the
two ways alternating round by round; the table gives the median and the largest wall and CPU time of the load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

_LOADS = {
    "example_robot_data.load (model + visual + collision)":
        "import example_robot_data, pinocchio\n"
        "def load():\n"
        "    example_robot_data.load('centauro')\n",
    "load_robot_model (model + SRDF posture)":
        "from centauro_payload_walk.robot_model import load_robot_model\n"
        "def load():\n"
        "    load_robot_model()\n",
}
_TIMED = (
    "import json, os, time\n"
    "{load}"
    "wall, cpu = time.perf_counter(), os.times()\n"
    "load()\n"
    "after = os.times()\n"
    "print(json.dumps([time.perf_counter() - wall, after.user + after.system - cpu.user - cpu.system]))\n"
)


def _time_once(load: str) -> tuple[float, float]:
    out = subprocess.run([sys.executable, "-c", _TIMED.format(load=load)], check=True, capture_output=True,
                         text=True).stdout
    wall_s, cpu_s = json.loads(out.strip().splitlines()[-1])
    return float(wall_s), float(cpu_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in _LOADS}
    for _ in range(args.rounds):
        for name, load in _LOADS.items():
            times[name].append(_time_once(load))
    print(f"model load per process, {args.rounds} rounds, load average {os.getloadavg()[0]:.1f}\n")
    print("| load | wall median / max [s] | CPU median / max [s] |")
    print("|---|---|---|")
    for name, samples in times.items():
        wall = [w for w, _ in samples]
        cpu = [c for _, c in samples]
        print(f"| {name} | {statistics.median(wall):.3f} / {max(wall):.3f} | "
              f"{statistics.median(cpu):.3f} / {max(cpu):.3f} |")


if __name__ == "__main__":
    main()
