"""Helpers the graph benches share: a shortened test-1 and a process's CPU time (Linux /proc)."""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from centauro_payload_walk.resources import share_dir
from centauro_payload_walk.scenario import load_scenario


def short_scenario(directory: Path, seconds: float, name: str = "test-1") -> Path:
    """`name` cut to `seconds` of sim time, as a scenario file in `directory` (the velocity profile kept)."""
    data = yaml.safe_load((share_dir() / "scenarios" / f"{name}.yaml").read_text(encoding="utf-8"))
    data["duration_s"] = min(float(seconds), load_scenario(name).duration_s)
    path = directory / f"{name}-{seconds:g}s.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def process_cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a live process, all its threads [s]; None once it is gone."""
    return _cpu_seconds(Path(f"/proc/{pid}/stat"))


def thread_cpu_seconds(pid: int) -> tuple[float, float] | None:
    """(main thread, all other threads) CPU time of a live process [s]; the others are DDS's and rclpy's."""
    main = _cpu_seconds(Path(f"/proc/{pid}/task/{pid}/stat"))
    total = process_cpu_seconds(pid)
    return None if main is None or total is None else (main, max(total - main, 0.0))


def process_run_queue_seconds(pid: int) -> float | None:
    """Time the threads of a live process spent runnable but not running (waiting for a core) [s]; None once gone
    (the second field of /proc/<pid>/task/<tid>/schedstat, ns)."""
    total_ns = 0
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            try:
                total_ns += int((task / "schedstat").read_text().split()[1])
            except (OSError, IndexError, ValueError):
                continue  # a thread that ended meanwhile
    except OSError:
        return None
    return total_ns * 1e-9


def main_thread_schedstat_seconds(pid: int) -> tuple[float, float] | None:
    """(time on a core, time runnable but waiting for one) of a live process's main thread [s]; None once gone
    (/proc/<pid>/task/<pid>/schedstat, ns)."""
    try:
        run_ns, wait_ns = Path(f"/proc/{pid}/task/{pid}/schedstat").read_text().split()[:2]
    except (OSError, ValueError):
        return None
    return int(run_ns) * 1e-9, int(wait_ns) * 1e-9


def _cpu_seconds(stat: Path) -> float | None:
    try:
        fields = stat.read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
