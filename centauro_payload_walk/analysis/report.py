"""metrics.json and a Markdown report (summary table with the runs side by side, loop times, plots, warnings)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.analysis.run_analysis import LOOP_KEYS, RunAnalysis

if TYPE_CHECKING:  # matplotlib costs the scenario driver, which only prints the table, ~30 MB and seconds at start
    from centauro_payload_walk.analysis.plots import Plot

METRICS_FILE = "metrics.json"
REPORT_FILE = "report.md"
_NA = "n/a"


def write_report(
    analyses: Sequence[RunAnalysis],
    plots: Sequence[Plot],
    out_dir: Path,
    criteria: JudgingCriteria,
    nominal_mass_kg: float,
) -> tuple[Path, Path]:
    """Writes metrics.json and report.md into out_dir; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    document = {
        "criteria": asdict(criteria),
        "nominal_mass_kg": nominal_mass_kg,
        "runs": [a.metrics for a in analyses],
    }
    metrics_path = out_dir / METRICS_FILE
    metrics_path.write_text(json.dumps(_finite(document), indent=2) + "\n", encoding="utf-8")
    report_path = out_dir / REPORT_FILE
    report_path.write_text(markdown(analyses, plots, out_dir), encoding="utf-8")
    return metrics_path, report_path


def _finite(value: Any) -> Any:
    """JSON has no NaN/inf: such values become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _get(metrics: dict[str, Any], group: str, key: str) -> Any:
    section = metrics.get(group, {})
    return section.get(key) if section.get("available") else None


def _number(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    return _NA if value is None else f"{scale * float(value):.{digits}f}"


def _pair(metrics: dict[str, Any], group: str, keys: tuple[str, ...], scale: float, digits: int = 2) -> str:
    values = [_get(metrics, group, key) for key in keys]
    return _NA if all(v is None for v in values) else " / ".join(_number(v, scale, digits) for v in values)


def _xy(metrics: dict[str, Any], group: str, key: str) -> str:
    value = _get(metrics, group, key)
    return _NA if value is None else f"{100 * value[0]:.1f}, {100 * value[1]:.1f}"


def _degraded(metrics: dict[str, Any]) -> str:
    degraded = metrics.get("degraded_modes", {})
    if not degraded.get("available"):
        return _NA
    cells = [f"{node.lstrip('/')} {mode} {values['time_s']:.1f} ({values['entries']})"
             for node, modes in degraded["nodes"].items() for mode, values in modes.items()]
    return "; ".join(cells) or "none"


def _knees(metrics: dict[str, Any]) -> str:
    knees = metrics.get("touchdown_knees", {})
    if not knees.get("available"):
        return _NA
    cells = []
    for pair in ("front", "hind"):
        k = knees[pair]
        bends = ", ".join(_number(k[key], 1.0, 2) for key in ("min_rad", "p10_rad", "median_rad"))
        cells.append(f"{k['straight']} / {k['touchdowns']}, {bends}")
        landing = k.get("landing")
        if landing:
            bends = ", ".join(_number(landing[key], 1.0, 2) for key in ("min_rad", "p10_rad", "median_rad"))
            cells[-1] += f" (loaded again: {landing['straight']} / {landing['landings']}, {bends})"
    return " / ".join(cells)


def _fall(metrics: dict[str, Any]) -> str:
    falls = metrics.get("falls", {})
    if not falls.get("available"):
        return _NA
    if not falls["fell"]:
        return "no"
    return f"yes, at {falls['time_s']:.2f} s ({falls['reason']})"


def _raised(metrics: dict[str, Any]) -> str:
    raised = metrics.get("raised_ground", {})
    if not raised.get("available"):
        return _NA
    first = raised["all_four_raised_first_s"]
    return str(raised["max_feet_raised"]) + ("" if first is None else f" (all four from {first:.1f} s)")


def _tracking(metrics: dict[str, Any], what: str) -> str:
    keys = {"distance": ("commanded_distance_m", "achieved_distance_m", "position_error_share", 1.0, "m"),
            "heading": ("commanded_heading_change_deg", "achieved_heading_change_deg", None, 1.0, "deg")}[what]
    commanded, achieved = _get(metrics, "tracking", keys[0]), _get(metrics, "tracking", keys[1])
    if commanded is None or achieved is None:
        return _NA
    text = f"{commanded:.2f} / {achieved:.2f}" if what == "distance" else f"{commanded:.1f} / {achieved:.1f}"
    share = _get(metrics, "tracking", keys[2]) if keys[2] else None
    return text + (f" (off by {100 * share:.0f} %)" if share is not None else "")


def _by_loaded_feet(metrics: dict[str, Any]) -> str:
    groups = _get(metrics, "zmp_violation", "by_loaded_feet")
    if not groups:
        return _NA
    return " / ".join(_number(groups[label]["violation_share"], 100.0, 1) for label in ("4", "3", "fewer than 3"))


def _sustained(metrics: dict[str, Any], group: str) -> str:
    held = _get(metrics, group, "sustained_distance_max_m")
    return _NA if held is None else _number(held, 100.0)


def _largest(metrics: dict[str, Any], group: str) -> str:
    """The single sample of the largest distance outside: when, how many samples in a row were outside there, and
    the loaded feet at it (and just before and after that violation)."""
    at = _get(metrics, group, "distance_max_at_s")
    if at is None:
        return _NA
    section = metrics[group]
    before, after = ("-" if n is None else n for n in section["distance_max_loaded_feet_before_after"])
    return (f"{at:.3f} s, {section['distance_max_samples']} in a row, "
            f"{section['distance_max_loaded_feet']} feet ({before} / {after})")


def _payload(metrics: dict[str, Any], quantity: str, scale: float) -> str:
    """Slowest settling over the constant-payload spans / largest error after it; "never" if a span never settled."""
    payload = metrics.get("payload_identification", {})
    if not payload.get("available") or f"{quantity}_never_settled" not in payload:
        return _NA
    error = _number(payload[f"{quantity}_error_after_settling_max"], scale)
    never = payload[f"{quantity}_never_settled"]
    if never:
        return f"never in {never} of {len(payload['segments'])} spans / {error}"
    return f"{_number(payload[f'{quantity}_settling_max_s'])} / {error}"


_ROWS: tuple[tuple[str, Callable[[dict[str, Any]], str]], ...] = (
    ("duration [s]", lambda r: _number(r.get("duration_s"), 1.0, 1)),
    ("true ZMP outside the support polygon [% of samples]",
     lambda r: _number(_get(r, "zmp_violation", "share"), 100.0)),
    ("... of the samples with 4 / 3 / fewer than 3 loaded feet [%]", _by_loaded_feet),
    ("fewer than 3 loaded feet, outside planned contact changes [% of samples]",
     lambda r: _number(_get(r, "loaded_feet", "fewer_than_three_share"), 100.0)),
    ("fewer loaded feet than planned, outside planned contact changes [% of samples]",
     lambda r: _number(_get(r, "loaded_feet", "fewer_than_planned_share"), 100.0)),
    ("ZMP distance outside when violated, mean / max [cm]",
     lambda r: _pair(r, "zmp_violation", ("distance_mean_m", "distance_max_m"), 100.0)),
    ("ZMP distance outside kept for sustained_violation_s (20 ms), max [cm]", lambda r: _sustained(r, "zmp_violation")),
    ("largest ZMP distance outside: at [s], samples outside in a row, loaded feet (before / after)",
     lambda r: _largest(r, "zmp_violation")),
    ("true CoP outside the support polygon [% of samples]",
     lambda r: _number(_get(r, "cop_violation", "share"), 100.0)),
    ("CoP distance outside when violated, mean / max [cm]",
     lambda r: _pair(r, "cop_violation", ("distance_mean_m", "distance_max_m"), 100.0)),
    ("CoM-offset estimation error, mean / p95 / max [cm]",
     lambda r: _pair(r, "com_offset_error", ("mean_m", "p95_m", "max_m"), 100.0)),
    ("CoM-offset error below 3 cm [% of samples]",
     lambda r: _number(_get(r, "com_offset_error", "share_below_small"), 100.0, 1)),
    ("CoM estimation error, mean / max [cm]", lambda r: _pair(r, "com_error", ("mean_m", "max_m"), 100.0)),
    ("estimated CoM offset, mean x, y [cm]", lambda r: _xy(r, "com_offset", "estimated_mean_xy_m")),
    ("true CoM offset, mean x, y [cm]", lambda r: _xy(r, "com_offset", "true_mean_xy_m")),
    ("sum of vertical forces, estimated mean / max [N]",
     lambda r: _pair(r, "vertical_force", ("estimated_sum_mean_n", "estimated_sum_max_n"), 1.0, 0)),
    ("weight (robot + payload) [N]", lambda r: _number(_get(r, "vertical_force", "weight_mean_n"), 1.0, 0)),
    ("estimated sum vs weight, mean relative error [%]",
     lambda r: _number(_get(r, "vertical_force", "estimated_relative_error_mean"), 100.0, 1)),
    ("distance walked, forward / path length [m]",
     lambda r: _pair(r, "distance_walked", ("forward_m", "path_length_m"), 1.0)),
    ("displacement commanded / achieved [m]", lambda r: _tracking(r, "distance")),
    ("heading change commanded / achieved [deg]", lambda r: _tracking(r, "heading")),
    ("controller model vs true pelvis, max / final [cm]",
     lambda r: _pair(r, "model_gap", ("max_m", "final_m"), 100.0, 1)),
    ("loaded feet on raised ground (step), max", _raised),
    ("knee bend at the planned touchdowns (and when loaded again), front / hind: straight / all, min, p10, median "
     "[rad]", _knees),
    ("payload mass: slowest settling [s] / largest error after [kg]", lambda r: _payload(r, "mass", 1.0)),
    ("payload per hand: slowest settling [s] / largest error after [kg]", lambda r: _payload(r, "hands", 1.0)),
    ("payload location (xy): slowest settling [s] / largest error after [cm]",
     lambda r: _payload(r, "location", 100.0)),
    ("degraded modes: node mode time [s] (entries)", lambda r: _degraded(r)),
    ("fell", _fall),
)


def summary_table(runs: Sequence[dict[str, Any]]) -> list[str]:
    """The Markdown table of the main metrics, one column per run (metrics dicts of analyse_run)."""
    lines = ["| metric | " + " | ".join(r["label"] for r in runs) + " |", "|---|" + "---|" * len(runs)]
    return lines + [f"| {name} | " + " | ".join(cell(r) for r in runs) + " |" for name, cell in _ROWS]


def markdown(analyses: Sequence[RunAnalysis], plots: Sequence[Plot], out_dir: Path) -> str:
    runs = [a.metrics for a in analyses]
    lines = ["# Run analysis", ""]
    lines += [f"- **{r['label']}**: `{r['source']}`" for r in runs]
    lines += ["", "## Summary", ""]
    lines += summary_table(runs)
    lines += ["", "## Loop times (/diagnostics)", ""]
    lines += _loop_table(runs)
    if plots:
        lines += ["", "## Plots", ""]
        for plot in plots:
            lines += [f"![{plot.caption}]({plot.path.relative_to(out_dir).as_posix()})", "", f"*{plot.caption}*", ""]
    notes = [
        (r["label"], text)
        for r in runs
        for text in [*r["warnings"], *(f"{key}: {why}" for key, why in r["missing_topics"].items())]
    ]
    if notes:
        lines += ["", "## Warnings and unavailable data", ""]
        lines += [f"- {label}: {text}" for label, text in notes]
    return "\n".join(lines).rstrip() + "\n"


def _loop_table(runs: Sequence[dict[str, Any]]) -> list[str]:
    rows = []
    for r in runs:
        loop = r.get("loop_times", {})
        for node, values in (loop.get("nodes") or {}).items():
            cells = [_number(values.get(key), 1.0, 3 if key.endswith("_ms") else 0) for key in LOOP_KEYS]
            rows.append(f"| {r['label']} | `{node}` | " + " | ".join(cells) + " |")
    if not rows:
        return ["No node status recorded."]
    header = "| run | node | p50 [ms] | p99 [ms] | max [ms] | deadline misses | rejected inputs |"
    return [header, "|---|---|---|---|---|---|---|", *rows]
