"""The paper's figures (Zhao et al. 2021) from analysed runs, as small PNGs (matplotlib, Agg backend).

Fig. 3 estimated vs true CoM and the CoM-offset error; Fig. 5/10 CoM offset; Fig. 6 contact forces;
Fig. 7 sum of vertical forces vs weight; Fig. 8/11/12 share of samples with the true ZMP (and CoP) outside the
support polygon and the distances, runs side by side.
"""

from __future__ import annotations

import io
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from centauro_payload_walk.analysis.run_analysis import RunAnalysis
from centauro_payload_walk.contract import FOOT_KEYS

DPI = 100
_WIDE = (9.0, 5.5)
_MAX_POINTS = 1500  # per line: more points than pixels only bloat the PNG


def _line(axis: Any, t: np.ndarray, y: np.ndarray, *style: str, **kwargs: Any) -> None:
    """axis.plot of a long signal thinned to its envelope: each bucket keeps its minimum and maximum (peaks stay)."""
    t, y = np.asarray(t), np.asarray(y)
    if len(t) > _MAX_POINTS:
        edges = np.linspace(0, len(t), _MAX_POINTS // 2 + 1).astype(int)
        keep = []
        for start, stop in itertools.pairwise(edges):
            bucket = y[start:stop]
            keep += sorted({start + int(np.argmin(bucket)), start + int(np.argmax(bucket))})
        t, y = t[keep], y[keep]
    axis.plot(t, y, *style, **kwargs)


@dataclass(frozen=True)
class Plot:
    path: Path
    caption: str


def write_plots(analyses: Sequence[RunAnalysis], out_dir: Path) -> list[Plot]:
    """Every figure the data allows; a figure whose signals are missing in all runs is skipped."""
    out_dir.mkdir(parents=True, exist_ok=True)
    plots: list[Plot | None] = [
        _com_estimation(analyses, out_dir),
        _com_offset(analyses, out_dir),
        *(_contact_forces(a, out_dir, len(analyses) > 1) for a in analyses),
        _force_sum(analyses, out_dir),
        _violation(analyses, out_dir, "zmp", "ZMP"),
        _violation(analyses, out_dir, "cop", "CoP"),
    ]
    return [p for p in plots if p is not None]


def _save(figure: Figure, path: Path) -> Path:
    """PNG with a 128-colour palette: line plots look the same at a third of the size of RGBA."""
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    plt.close(figure)
    buffer.seek(0)
    with Image.open(buffer) as image:
        image.convert("RGB").quantize(colors=128).save(path, optimize=True)
    return path


def _relative(analysis: RunAnalysis, key: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(time since the run start [s], values (n, k)) of a recorded series, or None."""
    series = analysis.run.series.get(key)
    if series is None:
        return None
    return series.stamp_s - analysis.run.start_s, series.values


def _com_estimation(analyses: Sequence[RunAnalysis], out_dir: Path) -> Plot | None:
    first = next((a for a in analyses if "est_com" in a.run.series and "gt_com" in a.run.series), None)
    with_error = [a for a in analyses if "com_offset_error_m" in a.traces]
    if first is None and not with_error:
        return None
    figure, (top, bottom) = plt.subplots(2, 1, figsize=_WIDE, sharex=True)
    if first is not None:
        for key, style, what in (("gt_com", "-", "true"), ("est_com", "--", "estimated")):
            t, values = first.run.series[key].stamp_s - first.run.start_s, first.run.series[key].values
            _line(top, t, values[:, 0], style, color="C0", label=f"{what} x")
            _line(top, t, values[:, 1], style, color="C1", label=f"{what} y")
        top.set_title(f"CoM: true vs estimated ({first.run.label})")
        top.legend(ncol=4, fontsize="small")
    top.set_ylabel("CoM [m]")
    for index, analysis in enumerate(with_error):
        trace = analysis.traces["com_offset_error_m"]
        _line(bottom, trace.t_s, 100.0 * trace.values, color=f"C{index}", label=analysis.run.label)
    bottom.axhline(3.0, color="grey", linestyle=":", linewidth=1)
    bottom.set_ylabel("CoM-offset error [cm]")
    bottom.set_xlabel("time [s]")
    if with_error:
        bottom.legend(fontsize="small")
    return Plot(_save(figure, out_dir / "fig3_com_estimation.png"), "Fig. 3: estimated vs true CoM, CoM-offset error")


def _com_offset(analyses: Sequence[RunAnalysis], out_dir: Path) -> Plot | None:
    runs = [a for a in analyses if "est_com_offset" in a.run.series]
    if not runs:
        return None
    figure, axes = plt.subplots(2, 1, figsize=_WIDE, sharex=True)
    for index, analysis in enumerate(runs):
        for key, style, suffix in (("est_com_offset", "-", "estimated"), ("gt_com_offset", ":", "true")):
            data = _relative(analysis, key)
            if data is None:
                continue
            t, values = data
            for axis, column in zip(axes, (0, 1)):
                label = f"{analysis.run.label} {suffix}"
                _line(axis, t, 100.0 * values[:, column], style, color=f"C{index}", label=label)
    for axis, name in zip(axes, ("x", "y")):
        axis.set_ylabel(f"CoM offset {name} [cm]")
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize="small", ncol=2)
    axes[1].set_xlabel("time [s]")
    caption = "Fig. 5/10: estimated (solid) and true (dotted) CoM offset"
    return Plot(_save(figure, out_dir / "fig5_com_offset.png"), caption)


def _contact_forces(analysis: RunAnalysis, out_dir: Path, per_run_name: bool) -> Plot | None:
    estimated = [_relative(analysis, f"est_contact_force_{foot}") for foot in FOOT_KEYS]
    true = [_relative(analysis, f"gt_contact_force_{foot}") for foot in FOOT_KEYS]
    if all(e is None for e in estimated) and all(t is None for t in true):
        return None
    figure, axes = plt.subplots(4, 1, figsize=(9.0, 7.0), sharex=True)
    for axis, foot, est, gt in zip(axes, FOOT_KEYS, estimated, true):
        if gt is not None:
            _line(axis, gt[0], gt[1][:, 2], color="black", linewidth=0.8, label="true z")
        if est is not None:
            for column, name in enumerate("xyz"):
                _line(axis, est[0], est[1][:, column], color=f"C{column}", linewidth=0.8, label=f"estimated {name}")
        axis.set_ylabel(f"{foot.upper()} [N]")
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize="small", ncol=4)
    axes[0].set_title(f"contact forces ({analysis.run.label})")
    axes[-1].set_xlabel("time [s]")
    name = f"fig6_contact_forces_{_slug(analysis.run.label)}.png" if per_run_name else "fig6_contact_forces.png"
    return Plot(_save(figure, out_dir / name), f"Fig. 6: contact forces, {analysis.run.label}")


def _force_sum(analyses: Sequence[RunAnalysis], out_dir: Path) -> Plot | None:
    drawn = False
    figure, axis = plt.subplots(figsize=_WIDE)
    for index, analysis in enumerate(analyses):
        which = "estimated" if "force_sum_estimated_n" in analysis.traces else "true"
        trace = analysis.traces.get(f"force_sum_{which}_n")
        if trace is None:
            continue
        drawn = True
        label = analysis.run.label
        _line(axis, trace.t_s, trace.values, color=f"C{index}", linewidth=1.0, label=f"{label} ({which} sum)")
        weight = analysis.traces.get(f"weight_{which}_n")
        if weight is not None:
            _line(axis, weight.t_s, weight.values, "--", color=f"C{index}", linewidth=1.5, label=f"{label} weight")
    if not drawn:
        plt.close(figure)
        return None
    axis.set_xlabel("time [s]")
    axis.set_ylabel("sum of vertical contact forces [N]")
    axis.grid(alpha=0.3)
    axis.legend(fontsize="small")
    caption = "Fig. 7: sum of vertical contact forces vs weight"
    return Plot(_save(figure, out_dir / "fig7_vertical_force_sum.png"), caption)


def _violation(analyses: Sequence[RunAnalysis], out_dir: Path, name: str, point: str) -> Plot | None:
    runs = [(a.run.label, a.violations[name]) for a in analyses if name in a.violations]
    if not runs:
        return None
    figure, (left, right) = plt.subplots(1, 2, figsize=_WIDE)
    labels = [label for label, _ in runs]
    left.bar(labels, [100.0 * v.share for _, v in runs], color=[f"C{i}" for i in range(len(runs))])
    left.set_ylabel(f"samples with the {point} outside the support polygon [%]")
    distances = [100.0 * v.distances_m for _, v in runs]
    right.boxplot(distances, tick_labels=labels, flierprops={"marker": "+", "markeredgecolor": "red"})
    right.set_ylabel("distance outside when violated [cm]")
    for axis in (left, right):
        axis.grid(alpha=0.3, axis="y")
        axis.tick_params(axis="x", labelrotation=20)
    caption = f"Fig. 8/11/12: true {point} outside the support polygon, share of samples and distance"
    return Plot(_save(figure, out_dir / f"fig8_{name}_violation.png"), caption)


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)
