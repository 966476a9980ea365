"""Where the cases of a campaign run: a local process pool (default) or a Ray cluster (optional extra `ray`).

Both hand each finished row to one callback in the calling process, which is the only writer of the results file.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.sweep.campaign import Case
from centauro_payload_walk.sweep.case_runner import RUN_COLUMNS, run_case

RowCallback = Callable[[Case, dict[str, Any]], None]
RAY_LOCAL = "local"
# Ray on loopback only: its single-machine mode (read when ray is imported) plus node address 127.0.0.1; then GCS,
# raylet, workers and agents bind 127.0.0.1 (checked with `ss -ltnp`, Ray 2.61.0). With either alone they listen
# on all interfaces or the machine's address.
RAY_LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
RAY_LOOPBACK_INIT: dict[str, Any] = {"_node_ip_address": "127.0.0.1", "include_dashboard": False}


def error_row(message: str) -> dict[str, Any]:
    row: dict[str, Any] = {column: None for column in RUN_COLUMNS}
    row.update(status="error", error=message)
    return row


@dataclass(frozen=True)
class LocalPool:
    """`workers` processes on this machine (spawned: no simulator state is inherited)."""

    workers: int = max(1, os.cpu_count() or 1)

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ConfigError("workers", f"must be >= 1, got {self.workers}")

    def run(self, cases: Sequence[Case], on_row: RowCallback) -> None:
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(self.workers, mp_context=context) as pool:
            futures = {pool.submit(run_case, case): case for case in cases}
            try:
                for future in concurrent.futures.as_completed(futures):
                    try:
                        row = future.result()
                    except BrokenProcessPool as err:  # a worker died (e.g. killed): which case killed it is unknown
                        row = error_row(f"worker process died: {err}")
                    on_row(futures[future], row)
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise


@dataclass(frozen=True)
class RayCluster:
    """Ray tasks of one CPU each. address: "auto" (the running cluster), "host:port", "ray://...", or "local"
    (a private single-machine instance for this sweep, loopback only, no dashboard). `num_cpus` for local only."""

    address: str
    num_cpus: int | None = None

    def run(self, cases: Sequence[Case], on_row: RowCallback) -> None:
        if self.address == RAY_LOCAL:
            os.environ.update(RAY_LOOPBACK_ENV)  # before ray is imported: it reads it then
        try:
            import ray
        except ImportError:
            raise ConfigError("ray", "Ray is not installed: pip install -r requirements-ray.txt "
                                     "(or pip install '.[ray]')") from None
        started_here = not ray.is_initialized()
        if started_here:
            if self.address == RAY_LOCAL:
                ray.init(num_cpus=self.num_cpus, log_to_driver=False, **RAY_LOOPBACK_INIT)
            else:
                ray.init(address=self.address, log_to_driver=False)
        pending: dict[Any, Case] = {}
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(run_case)
            pending = {remote.remote(case): case for case in cases}
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    case = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except Exception as err:  # the worker died or the task could not run
                        row = error_row(f"ray task failed: {type(err).__name__}: {err}")
                    on_row(case, row)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        finally:
            if started_here:
                ray.shutdown()
