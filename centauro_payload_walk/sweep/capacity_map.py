"""Campaign report from a results file: the capacity map (largest payload walked without a fall, and the ZMP
violation share, over payload x gamma, reactive vs nominal) and a table of the best gains (ROS-free)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from centauro_payload_walk.resources import parameter_defaults

GAIN_COLUMNS = ("mode", "alpha", "beta", "gamma", "w_min", "w_max", "preset")
MAP_FILE = "capacity_map.png"
REPORT_FILE = "report.md"


@dataclass(frozen=True)
class Outcome:
    """One finished case as the report reads it."""

    mode: str
    gains: tuple[tuple[str, str], ...]  # the GAIN_COLUMNS the campaign varied, as written
    gamma: float
    payload_kg: float  # total, both hands
    ok: bool  # ran without error
    fell: bool
    zmp_share: float  # NaN if unavailable
    zmp_max_m: float


def outcomes(rows: Sequence[dict[str, str]]) -> list[Outcome]:
    defaults = parameter_defaults("com_planner")
    varied = [c for c in GAIN_COLUMNS if rows and c in rows[0]]
    result = []
    for row in rows:
        if "payload_per_hand_kg" in row:
            payload = 2.0 * float(row["payload_per_hand_kg"])
        else:
            payload = float(row.get("payload_left_kg") or 0.0) + float(row.get("payload_right_kg") or 0.0)
        ok = row["status"] == "ok"
        result.append(Outcome(
            mode=row.get("mode") or "reactive",
            gains=tuple((c, row[c]) for c in varied),
            gamma=float(row.get("gamma") or defaults["gamma"]),
            payload_kg=payload,
            ok=ok,
            fell=ok and row["fell"] == "True",
            zmp_share=_float(row.get("zmp_violation_share")),
            zmp_max_m=_float(row.get("zmp_distance_max_m")),
        ))
    return result


def _float(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


def capacity(cases: Sequence[Outcome]) -> float | None:
    """Largest payload at which every case ran and none fell (None if none did)."""
    by_payload: dict[float, list[Outcome]] = defaultdict(list)
    for case in cases:
        by_payload[case.payload_kg].append(case)
    walked = [p for p, group in by_payload.items() if all(c.ok and not c.fell for c in group)]
    return max(walked) if walked else None


def capacity_table(cases: Sequence[Outcome]) -> list[str]:
    modes = sorted({c.mode for c in cases})
    gammas = sorted({c.gamma for c in cases})
    lines = ["| gamma | " + " | ".join(f"{m}: capacity [kg] / ZMP outside at it [%]" for m in modes) + " |",
             "|---:|" + "---:|" * len(modes)]
    for gamma in gammas:
        cells = []
        for mode in modes:
            group = [c for c in cases if c.mode == mode and c.gamma == gamma]
            best = capacity(group)
            if best is None:
                cells.append("none walked" if group else "-")
                continue
            share = _nan_reduce(np.mean, [c.zmp_share for c in group if c.payload_kg == best])
            cells.append(f"{best:g} / {100 * share:.1f}")
        lines.append(f"| {gamma:g} | " + " | ".join(cells) + " |")
    return lines


def best_gains_table(cases: Sequence[Outcome], top: int = 10) -> list[str]:
    """Gain sets ranked by falls (fewest), capacity (largest), then mean ZMP violation share (smallest)."""
    groups: dict[tuple[tuple[str, str], ...], list[Outcome]] = defaultdict(list)
    for case in cases:
        groups[case.gains].append(case)
    ranked = []
    for gains, group in groups.items():
        falls = sum(c.fell or not c.ok for c in group)
        best = capacity(group)
        walked = [c for c in group if c.ok and not c.fell]
        share = _nan_reduce(np.mean, [c.zmp_share for c in walked])
        worst = _nan_reduce(np.max, [c.zmp_max_m for c in walked])
        ranked.append((falls, -(best if best is not None else -1.0), share, gains, len(group), best, worst))
    ranked.sort(key=lambda r: (r[0], r[1], r[2] if math.isfinite(r[2]) else math.inf))
    names = [name for name, _ in (ranked[0][3] if ranked else ())]
    lines = ["| " + " | ".join(names) + " | cases | falls or errors | capacity [kg] | ZMP outside, mean [%] "
             "| ZMP distance max [cm] |", "|" + "---|" * len(names) + "---:|---:|---:|---:|---:|"]
    for falls, _, share, gains, count, best, worst in ranked[:top]:
        lines.append("| " + " | ".join(value for _, value in gains) + f" | {count} | {falls} | "
                     f"{'-' if best is None else f'{best:g}'} | {_pct(share)} | {_cm(worst)} |")
    return lines


def _nan_reduce(reduce: Any, values: Sequence[float]) -> float:
    """reduce over the finite values (NaN if there are none)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(reduce(finite)) if finite else math.nan


def _pct(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{100 * value:.1f}"


def _cm(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{100 * value:.1f}"


def draw_capacity_map(cases: Sequence[Outcome], path: Path) -> Path:
    """One panel per mode: ZMP violation share over payload x gamma, falls marked, the capacity traced."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = sorted({c.mode for c in cases})
    payloads = sorted({c.payload_kg for c in cases})
    gammas = sorted({c.gamma for c in cases})
    figure, axes = plt.subplots(1, len(modes), figsize=(5.0 * len(modes), 3.8), squeeze=False, sharey=True,
                                constrained_layout=True)
    image = None
    top = 100.0 * _nan_reduce(np.max, [c.zmp_share for c in cases])
    top = max(1.0, top if math.isfinite(top) else 1.0)
    for ax, mode in zip(axes[0], modes):
        share = np.full((len(gammas), len(payloads)), np.nan)
        for i, gamma in enumerate(gammas):
            for j, payload in enumerate(payloads):
                group = [c for c in cases if c.mode == mode and c.gamma == gamma and c.payload_kg == payload]
                if not group:
                    continue
                share[i, j] = _nan_reduce(np.mean, [c.zmp_share for c in group]) * 100.0
                fell = sum(c.fell or not c.ok for c in group)
                label = f"{share[i, j]:.0f}" if math.isfinite(share[i, j]) else ""
                dark = math.isfinite(share[i, j]) and share[i, j] > 0.6 * top
                ax.text(j, i, label + (f"\nfell {fell}/{len(group)}" if fell else ""), ha="center", va="center",
                        fontsize=8, color="white" if dark else "black")
        image = ax.imshow(share, origin="lower", aspect="auto", cmap="viridis_r", vmin=0.0, vmax=top)
        caps = [capacity([c for c in cases if c.mode == mode and c.gamma == g]) for g in gammas]
        ax.plot([payloads.index(p) if p is not None else -0.5 for p in caps], range(len(gammas)), "r-o",
                label="capacity (largest payload, no fall)")
        ax.set_xticks(range(len(payloads)), [f"{p:g}" for p in payloads])
        ax.set_yticks(range(len(gammas)), [f"{g:g}" for g in gammas])
        ax.set_xlabel("payload, both hands [kg]")
        ax.set_title(f"{mode}: ZMP outside the support polygon [%]", fontsize=9)
        ax.legend(loc="upper left", fontsize=7)
    axes[0][0].set_ylabel("gamma")
    if image is not None:
        figure.colorbar(image, ax=axes[0].tolist(), shrink=0.9, label="ZMP outside [% of samples]")
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def write_report(rows: Sequence[dict[str, str]], out_dir: Path, title: str) -> tuple[Path, list[str]]:
    """report.md and capacity_map.png in out_dir; returns the report path and its tables' lines."""
    cases = outcomes(rows)
    errors = [r for r in rows if r["status"] != "ok"]
    wall = sum(_float(r.get("wall_time_s")) for r in rows if math.isfinite(_float(r.get("wall_time_s"))))
    hosts = sorted({r.get("host", "") for r in rows})
    lines = [f"# Campaign {title}", "",
             f"{len(rows)} cases ({len(errors)} errors), {wall / 60:.1f} min of run wall time summed over workers, "
             f"hosts: {', '.join(hosts)}.", "", "## Capacity (largest payload walked without a fall)", ""]
    lines += capacity_table(cases)
    lines += ["", "## Best gains", "", *best_gains_table(cases)]
    if errors:
        lines += ["", "## Errors", "", *(f"- `{r['case_id']}`: {r['error']}" for r in errors)]
    out_dir.mkdir(parents=True, exist_ok=True)
    if cases:
        draw_capacity_map(cases, out_dir / MAP_FILE)
        lines += ["", f"![capacity map]({MAP_FILE})"]
    path = out_dir / REPORT_FILE
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path, lines
