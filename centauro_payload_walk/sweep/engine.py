"""Runs a campaign: expands it, skips the cases the results file already has, runs the rest on a backend and
appends one row per finished case (inputs, outcome, judged metrics, wall time, host)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from centauro_payload_walk.sweep.backends import RowCallback
from centauro_payload_walk.sweep.campaign import Campaign, Case
from centauro_payload_walk.sweep.case_runner import RUN_COLUMNS
from centauro_payload_walk.sweep.results import ResultsFile

CASE_COLUMNS = ("case_id", "campaign", "scenario", "duration_s")


class Backend(Protocol):
    def run(self, cases: list[Case], on_row: RowCallback) -> None: ...


@dataclass(frozen=True)
class CampaignProgress:
    total: int
    skipped: int  # already in the results file
    ran: int = 0
    failed: int = 0


def results_columns(campaign: Campaign) -> tuple[str, ...]:
    return (*CASE_COLUMNS, *(name for name, _ in campaign.parameters), *RUN_COLUMNS)


def default_results_path(campaign: Campaign) -> Path:
    return Path("results") / "sweeps" / f"{campaign.name}.csv"


def run_campaign(campaign: Campaign, results_path: Path, backend: Backend, retry_failed: bool = False,
                 report: Callable[[CampaignProgress, Case | None, dict[str, Any] | None], None] | None = None,
                 ) -> CampaignProgress:
    """Runs every case without a row in `results_path` (with retry_failed: also those that failed)."""
    results = ResultsFile(results_path, results_columns(campaign))
    cases = campaign.cases
    done = results.finished(include_errors=not retry_failed)
    pending = [case for case in cases if case.case_id not in done]
    progress = CampaignProgress(total=len(cases), skipped=len(cases) - len(pending))
    if report is not None:
        report(progress, None, None)

    def on_row(case: Case, row: dict[str, Any]) -> None:
        nonlocal progress
        results.append({"case_id": case.case_id, "campaign": campaign.name, "scenario": case.scenario,
                        "duration_s": case.duration_s, **case.values, **row})
        progress = CampaignProgress(progress.total, progress.skipped, progress.ran + 1,
                                    progress.failed + (row.get("status") != "ok"))
        if report is not None:
            report(progress, case, row)

    if pending:
        backend.run(pending, on_row)
    return progress
