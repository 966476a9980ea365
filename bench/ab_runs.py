"""Before/after in one run of a core bench: the same script alternately under this venv and other venvs.

`--against NAME:/other/venv/bin` (repeatable) on bench_controller.py / bench_estimator.py: the bench runs its rows
`--rounds` times in each interpreter, alternating (this, other, this, other, ...), each run a fresh process that
prints its rows as JSON; the table then has each interpreter's p50 / p99 (the median over the rounds), so a
machine whose load drifts during the run weighs on both sides alike. The other venv's package is imported (its
editable install: e.g. main's checkout), the bench script and its inputs are this tree's. Besides wall-clock
percentiles each row has the mean CPU time of the timing thread per call (time.thread_time): what the step costs
whatever else the machine runs, where the wall clock also counts the time the thread waited for a core; and per
other interpreter the ratio of this tree's CPU to its, run by run (each round's runs follow each other), as median
and range.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

Row = tuple[str, float, float, float | None]  # label, p50 [us], p99 [us], mean thread CPU time [us] (None: not timed)


def add_arguments(parser) -> None:  # type: ignore[no-untyped-def]
    parser.add_argument("--against", action="append", default=[], help="NAME:/other/venv/bin (repeatable)")
    parser.add_argument("--rounds", type=int, default=2, help="with --against: runs per interpreter")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON (what --against reads)")


def print_json(rows: list[Row]) -> None:
    print(json.dumps(rows))


def alternate(script: str, argv: list[str], against: list[str], rounds: int) -> None:
    """Run `script argv --json` alternately per interpreter and print the side-by-side table."""
    interpreters = [("this tree", sys.executable)] + [
        (name, str(Path(path) / "python")) for name, _, path in (item.partition(":") for item in against)]
    results: dict[str, list[list[Row]]] = {name: [] for name, _ in interpreters}
    for _ in range(rounds):
        for name, python in interpreters:
            output = subprocess.run([python, script, *argv, "--json"], check=True, capture_output=True,
                                    text=True).stdout
            results[name].append([tuple(row) for row in json.loads(output.strip().splitlines()[-1])])
    labels = [row[0] for row in results[interpreters[0][0]][0]]
    names = [name for name, _ in interpreters]
    print(f"{rounds} alternating runs per interpreter; median over the runs of each run's p50 / p99 wall clock and "
          "mean thread CPU [us]")
    others = names[1:]
    print("| what | " + " | ".join(f"{n} p50 / p99 / CPU" for n in names) + " |"
          + "".join(f" CPU this / {n}: median, min-max over the pairs |" for n in others))
    print("|---|" + "---:|" * (len(names) + len(others)))
    for i, label in enumerate(labels):
        cells = []
        for name in names:
            p50 = float(np.median([run[i][1] for run in results[name]]))
            p99 = float(np.median([run[i][2] for run in results[name]]))
            cpu = [run[i][3] for run in results[name] if run[i][3] is not None]
            cells.append(f"{p50:.1f} / {p99:.1f} / " + (f"{float(np.median(cpu)):.1f}" if cpu else "-"))
        for name in others:  # each round's runs follow each other: their ratio has little of the load's drift
            ratios = [this[i][3] / other[i][3] for this, other in zip(results[names[0]], results[name], strict=True)
                      if this[i][3] is not None and other[i][3]]
            cells.append(f"{np.median(ratios):.3f}, {min(ratios):.3f}-{max(ratios):.3f}" if ratios else "-")
        print(f"| {label} | " + " | ".join(cells) + " |")
