"""Run a campaign (a grid or a seeded random sample of scenario and node parameters) with the headless runner.

    payload_walk sweep CAMPAIGN.yaml                      # local process pool, one worker per core
    payload_walk sweep CAMPAIGN.yaml --ray auto           # the running Ray cluster (or --ray HOST:PORT)
    payload_walk sweep CAMPAIGN.yaml --ray local          # a private loopback-only Ray instance on this machine
    payload_walk sweep CAMPAIGN.yaml --report             # capacity map + best gains from the results so far

Each finished case appends one row to the results file (default results/sweeps/<campaign>.csv); run the same
command again after an interruption and it skips the cases already there. A failing case is recorded with its
error and the others go on. A bad campaign file gives one error naming the field and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

EXIT_BAD_INPUT = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("campaign", type=Path, metavar="CAMPAIGN.yaml", help="campaign file")
    parser.add_argument("--results", type=Path, metavar="FILE.csv",
                        help="results file (default results/sweeps/<campaign name>.csv)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="local pool size (default: the number of cores); with --ray local: Ray's CPUs")
    parser.add_argument("--ray", metavar="ADDRESS", default=None,
                        help="run on Ray: 'auto' (running cluster), HOST:PORT / ray://..., or 'local'")
    parser.add_argument("--retry-failed", action="store_true", help="also re-run cases recorded with an error")
    parser.add_argument("--report", action="store_true", help="only write the report of the results so far")
    parser.add_argument("--out", type=Path, metavar="DIR", help="report directory (default: results file's "
                        "directory / <campaign name>)")
    parser.add_argument("--dry-run", action="store_true", help="list the cases still to run and exit")


def run(args: argparse.Namespace) -> int:
    from centauro_payload_walk.errors import ConfigError
    from centauro_payload_walk.sweep.backends import LocalPool, RayCluster
    from centauro_payload_walk.sweep.campaign import load_campaign
    from centauro_payload_walk.sweep.engine import default_results_path, results_columns, run_campaign
    from centauro_payload_walk.sweep.results import ResultsFile, latest_rows

    try:
        campaign = load_campaign(args.campaign)
        results_path = args.results or default_results_path(campaign)
        if args.report:
            from centauro_payload_walk.sweep.capacity_map import write_report

            rows = list(latest_rows(ResultsFile(results_path, results_columns(campaign)).rows()).values())
            if not rows:
                return _fail(f"{results_path}: no finished case yet")
            out = args.out or results_path.parent / campaign.name
            path, lines = write_report(rows, out, campaign.name)
            print("\n".join(lines))
            print(f"wrote {path}")
            return 0
        if args.dry_run:
            done = ResultsFile(results_path, results_columns(campaign)).finished(not args.retry_failed)
            pending = [c for c in campaign.cases if c.case_id not in done]
            for case in pending:
                print(case.case_id, dict(case.inputs))
            print(f"{len(pending)} of {len(campaign.cases)} cases to run")
            return 0
        backend: Any = (RayCluster(args.ray, args.workers) if args.ray
                        else LocalPool(args.workers) if args.workers is not None else LocalPool())
        started = time.monotonic()

        def report(progress: Any, case: Any, row: dict[str, Any] | None) -> None:
            if case is None:
                print(f"campaign {campaign.name}: {progress.total} cases, {progress.skipped} already in "
                      f"{results_path}", flush=True)
                return
            assert row is not None
            outcome = row["error"] if row["status"] != "ok" else ("FELL" if row["fell"] else "walked")
            print(f"[{progress.skipped + progress.ran}/{progress.total}] {case.case_id} {dict(case.inputs)}: "
                  f"{outcome}, {row['wall_time_s']} s on {row['host']}", flush=True)

        progress = run_campaign(campaign, results_path, backend, args.retry_failed, report)
    except ConfigError as err:
        return _fail(f"{args.campaign}: {err}")
    except KeyboardInterrupt:
        print("interrupted: finished cases are in the results file; run the same command to resume",
              file=sys.stderr)
        return 130
    print(f"campaign {campaign.name}: ran {progress.ran} ({progress.failed} failed), skipped {progress.skipped}, "
          f"{time.monotonic() - started:.0f} s; results in {results_path}")
    return 0


def _fail(message: str) -> int:
    print(f"payload_walk sweep: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT
