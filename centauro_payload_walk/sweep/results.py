"""The campaign results file: CSV, one row per finished case, appended and flushed to disk as each case ends.

CSV rather than Parquet: a row is appended with one write (Parquet files are written whole, so appending means
rewriting or a directory of part files) and it needs no extra dependency. A row cut off by a kill (no newline at
the end of the file) is ignored on reading, so that case runs again on resume.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from centauro_payload_walk.sweep.campaign import CampaignError


class ResultsFile:
    """Rows with the columns case_id, campaign, scenario, duration_s, <inputs...>, <run columns...>."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        if self.path.exists() and self.path.stat().st_size > 0:
            header = self._header()
            if set(header) == set(self.columns):
                self.columns = header  # the same campaign with its parameters listed in another order
            else:
                raise CampaignError("results", f"{self.path} has the columns {list(header)}, this campaign writes "
                                    f"{list(self.columns)}: use another --results file")

    def _header(self) -> tuple[str, ...]:
        with open(self.path, newline="", encoding="utf-8") as stream:
            return tuple(next(csv.reader(stream), []))

    def rows(self) -> list[dict[str, str]]:
        """Every complete row (a last line without its newline, cut off by a kill, is left out)."""
        if not self.path.exists():
            return []
        text = self.path.read_text(encoding="utf-8")
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
        reader = csv.DictReader(io.StringIO(text))
        return [row for row in reader if None not in row and len(row) == len(self.columns)]

    def finished(self, include_errors: bool = True) -> set[str]:
        """Case ids that have a row (with include_errors False: only those that ran without error)."""
        return {row["case_id"] for row in self.rows() if include_errors or row["status"] == "ok"}

    def append(self, row: dict[str, Any]) -> None:
        """Writes one row (missing columns empty) and forces it to disk before returning."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair_cut_row()
        new = not self.path.exists() or self.path.stat().st_size == 0
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        if new:
            writer.writerow(self.columns)
        writer.writerow(["" if row.get(c) is None else row[c] for c in self.columns])
        with open(self.path, "a", encoding="utf-8", newline="") as stream:
            stream.write(buffer.getvalue())
            stream.flush()
            os.fsync(stream.fileno())

    def _repair_cut_row(self) -> None:
        """Drops a last line cut off by a kill, so the next row starts on a line of its own."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return
        with open(self.path, "rb+") as stream:
            stream.seek(-1, os.SEEK_END)
            if stream.read(1) == b"\n":
                return
            stream.seek(0)
            data = stream.read()
            stream.seek(data.rfind(b"\n") + 1)
            stream.truncate()


def latest_rows(rows: Iterable[dict[str, str]]) -> dict[str, dict[str, str]]:
    """case_id -> its last row (a re-run of a failed case replaces the earlier one)."""
    return {row["case_id"]: row for row in rows}
