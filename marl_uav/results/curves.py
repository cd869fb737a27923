"""Learning curves and bar charts of methods, in each method's legend name and colour, and a
sweep's ``summary.csv``, ``claims.md`` and figures (``make_figures``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from marl_uav.algorithms.methods import METHOD_RECORDS
from marl_uav.results.claims import check_claims, check_rivals, claims_markdown
from marl_uav.results.runs import (
    ABLATIONS,
    LEARNERS,
    METHODS,
    SINGLE_BF,
    Run,
    _note,
    find_runs,
    group_runs,
    is_heuristic,
    learning_curve,
    method_order,
    summarize_runs,
)
from marl_uav.training.metrics import axis_label

# Legend names and colours: the method records' (marl_uav.algorithms.methods).
LABELS = {m.name: m.label for m in METHOD_RECORDS}


_COLORS = {m.name: m.color for m in METHOD_RECORDS}


_LABEL_BOX = {"facecolor": "white", "alpha": 0.75, "linewidth": 0, "pad": 1.0}


def label(method: str) -> str:
    """The legend name of ``method`` (``sac_tla_single_bf`` -> ``SAC-TLA (single)``)."""
    if method.endswith(SINGLE_BF):
        return f"{label(method[: -len(SINGLE_BF)])} (single)"
    return LABELS.get(method, method)


def color(method: str) -> str:
    """One colour per method, the same in every figure."""
    if method in _COLORS:
        return _COLORS[method]
    palette = [f"C{i}" for i in range(10)]
    return palette[sum(map(ord, method)) % len(palette)]


def _new_axes(ncols: int = 1, width: float = 5.0, height: float = 3.8) -> tuple[Figure, list]:
    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    return fig, list(np.atleast_1d(fig.subplots(1, ncols)))


def plot_learning_curves(
    groups: dict[str, list[Run]],
    methods: Sequence[str],
    metric: str = "return_mean",
    ax: Axes | None = None,
    flat: Sequence[str] = (),
    notes: list[str] | None = None,
    legend_outside: bool = True,
    x: str = "frames",
) -> Axes:
    """Mean over seeds (line) and its 95 % bootstrap interval (shaded) of ``metric``
    against ``x`` (``frames`` or ``wall_seconds``) per method.

    Args:
        groups: runs by method (``group_runs``).
        methods: the methods to draw, in order; absent ones are noted.
        metric: a ``metrics.csv`` column.
        ax: axes to draw on (default: a new figure's).
        flat: methods drawn as horizontal lines at their mean (heuristics: no training).
        notes: where notes on missing methods go.
        legend_outside: the legend beside the axes (else inside, where it fits best).
        x: the ``metrics.csv`` column on the horizontal axis.
    """
    notes = notes if notes is not None else []
    if ax is None:
        ax = _new_axes()[1][0]
    missing = [m for m in methods if m not in groups]
    if missing:
        _note(notes, f"{metric} curves: no runs of {', '.join(missing)} (skipped)")
    for method in methods:
        curve = learning_curve(groups.get(method, []), metric, x=x)
        if curve is None:
            continue
        c, name = color(method), f"{label(method)} (n={curve.n.max()})"
        marker = "o" if curve.x.size <= 25 else None  # a short curve stays visible
        scale = 60.0 if x == "wall_seconds" else 1.0
        ax.plot(curve.x / scale, curve.mean, color=c, marker=marker, markersize=3, label=name)
        band = np.isfinite(curve.ci_low)  # points with two or more seeds
        ax.fill_between(
            curve.x / scale,
            curve.ci_low,
            curve.ci_high,
            where=band,
            color=c,
            alpha=0.2,
            linewidth=0,
        )
    for method in flat:
        # the periodic evaluation's episodes (metrics.csv), the ones the curves are on
        values = [
            float(r.metrics[metric].iloc[-1]) if metric in r.metrics else math.nan
            for r in groups.get(method, [])
        ]
        if values and np.isfinite(values).any():
            ax.axhline(
                np.nanmean(values),
                color=color(method),
                linestyle="--",
                linewidth=1.2,
                label=f"{label(method)} (heuristic)",
            )
    if x == "wall_seconds":
        ax.set_xlabel("training wall time (min)")
    else:  # 50k, not 50000: six-digit ticks run together on a narrow panel
        ax.set_xlabel("training frames (env steps of all envs)")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v / 1000:g}k" if v else "0"))
    ax.set_ylabel(axis_label(metric))
    ax.grid(alpha=0.3)
    if ax.lines and legend_outside:  # the curves and the heuristics' lines fill the axes
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    elif ax.lines:
        ax.legend(fontsize="small", loc="best")
    return ax


def ci_errors(rows: pd.DataFrame, methods: Sequence[str], metric: str) -> np.ndarray:
    """``(2, n)`` distances from the mean to the 95 % interval's ends (0 where unknown)."""
    mean = rows.loc[list(methods), metric].to_numpy(float)
    low = rows.loc[list(methods), f"{metric}_ci_low"].to_numpy(float)
    high = rows.loc[list(methods), f"{metric}_ci_high"].to_numpy(float)
    return np.nan_to_num(np.stack([mean - low, high - mean]), nan=0.0)


def plot_bars(
    summary: pd.DataFrame,
    methods: Sequence[str],
    metric: str,
    ax: Axes | None = None,
) -> Axes:
    """Bars of ``metric`` with its 95 % interval as error bars, one per method present."""
    if ax is None:
        ax = _new_axes()[1][0]
    rows = summary.set_index("algorithm")
    present = [m for m in methods if m in rows.index]
    means = [rows.loc[m, metric] for m in present]
    errors = ci_errors(rows, present, metric)
    bars = ax.bar(
        range(len(present)),
        means,
        yerr=errors,
        capsize=4,
        color=[color(m) for m in present],
        edgecolor="black",
        linewidth=0.6,
    )
    for bar, method in zip(bars, present, strict=True):
        if is_heuristic(method):
            bar.set_hatch("//")
    ax.bar_label(bars, fmt="%.3g", fontsize="x-small", label_type="center", bbox=_LABEL_BOX)
    ax.set_xticks(range(len(present)), [label(m) for m in present], rotation=30, ha="right")
    ax.set_ylabel(axis_label(metric))
    ax.grid(axis="y", alpha=0.3)
    return ax


def plot_grouped_bars(
    summary: pd.DataFrame, bases: Sequence[str], metric: str, ax: Axes | None = None
) -> Axes:
    """Coherent beamforming (``base``) beside ``base_single_bf``, per base method."""
    if ax is None:
        ax = _new_axes()[1][0]
    rows = summary.set_index("algorithm")
    x = np.arange(len(bases))
    top = 0.0
    for offset, suffix, hatch, name in (
        (-0.2, "", None, "coherent"),
        (0.2, SINGLE_BF, "xx", "single"),
    ):
        means = [rows.loc[b + suffix, metric] for b in bases]
        errors = ci_errors(rows, [b + suffix for b in bases], metric)
        top = max([top, *(np.add(means, errors[1]))])
        bars = ax.bar(
            x + offset,
            means,
            width=0.4,
            yerr=errors,
            capsize=4,
            hatch=hatch,
            color=[color(b) for b in bases],
            edgecolor="black",
            linewidth=0.6,
            label=name,
        )
        ax.bar_label(bars, fmt="%.3g", fontsize="x-small", label_type="center", bbox=_LABEL_BOX)
    ax.set_xticks(x, [label(b) for b in bases])
    ax.set_ylabel(axis_label(metric))
    if np.isfinite(top) and top > 0:
        ax.set_ylim(0, 1.25 * top)  # room for the legend above the bars
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize="small", ncol=2, loc="upper center")
    return ax


def _save(fig: Figure, path: Path, dpi: int) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


@dataclass
class FigureReport:
    """What ``make_figures`` wrote, and the notes on what it skipped."""

    summary: pd.DataFrame
    files: dict[str, Path]
    notes: list[str]


def make_figures(
    sweep_dir: str | Path | Sequence[str | Path],
    out_dir: str | Path | None = None,
    dpi: int = 120,
    finished_only: bool = False,
) -> FigureReport:
    """Read every run under ``sweep_dir`` and write ``summary.csv`` and the figures.

    Args:
        sweep_dir: a multirun folder, a run directory, or several of them.
        out_dir: where the files go (default ``<first sweep_dir>/figures``).
        dpi: resolution of the PNGs.
        finished_only: leave out runs short of their frame budget (a sweep still going).

    Raises:
        FileNotFoundError: a ``sweep_dir`` does not exist, or none holds a run.
    """
    roots = [Path(sweep_dir)] if isinstance(sweep_dir, str | Path) else [Path(p) for p in sweep_dir]
    out = Path(out_dir) if out_dir is not None else roots[0] / "figures"
    notes: list[str] = []
    runs = [run for root in roots for run in find_runs(root, notes)]
    if finished_only:
        for run in runs:
            if not run.finished:
                _note(notes, f"left out {run.path}: not finished")
        runs = [run for run in runs if run.finished]
    if not runs:
        raise FileNotFoundError(f"no run directories (config.yaml + metrics.csv) under {roots}")
    groups = group_runs(runs)
    summary = summarize_runs(runs, notes)
    out.mkdir(parents=True, exist_ok=True)
    files = {"summary": out / "summary.csv", "claims": out / "claims.md"}
    summary.to_csv(files["summary"], index=False)
    files["claims"].write_text(
        claims_markdown(check_claims(summary), summary, check_rivals(summary))
    )

    # the learners, plus any other trained method that is neither an ablation nor single-BF
    extra = [m for m in groups if m not in METHODS and m not in ABLATIONS and SINGLE_BF not in m]
    learners = [*LEARNERS, *(m for m in extra if any(r.trained for r in groups[m]))]
    flat = [m for m in groups if is_heuristic(m) and SINGLE_BF not in m]
    if any(m in groups for m in learners):
        for name, metric, x, title in (
            ("episode_reward", "return_mean", "frames", "Episode reward while training"),
            ("aoi_curves", "time_avg_aoi", "frames", "Time-averaged AoI while training"),
        ):
            fig, (ax,) = _new_axes(width=8.5, height=4.5)
            plot_learning_curves(groups, learners, metric, ax=ax, notes=notes, flat=flat, x=x)
            ax.set_title(f"{title} (mean over seeds, shaded: 95 % bootstrap CI)")
            files[name] = _save(fig, out / f"{name}.png", dpi)
        fig, axes = _new_axes(2, width=6.0, height=4.2)
        for ax, metric in zip(axes, ("time_avg_aoi", "return_mean"), strict=True):
            plot_learning_curves(
                groups, learners, metric, ax=ax, flat=flat, x="wall_seconds", legend_outside=False
            )
        fig.suptitle("Against training wall time (one thread per job, two jobs side by side)")
        files["wall_time"] = _save(fig, out / "wall_time.png", dpi)
    else:
        _note(notes, "episode_reward.png, aoi_curves.png: no trained runs (skipped)")

    present = [m for m in METHODS if m in groups]
    if present or extra:
        missing = [m for m in METHODS if m not in groups]
        if missing:
            _note(notes, f"aoi_energy.png: no runs of {', '.join(missing)} (skipped)")
        fig, axes = _new_axes(2, width=5.5)
        for ax, metric in zip(axes, ("time_avg_aoi", "energy_kj"), strict=True):
            plot_bars(summary, [*present, *extra], metric, ax)
        fig.suptitle("Final evaluation (mean over seeds, error bar: 95 % CI; hatched: heuristics)")
        files["aoi_energy"] = _save(fig, out / "aoi_energy.png", dpi)

    ablations = [m for m in ABLATIONS if m in groups]
    if len(ablations) >= 2:
        missing = [m for m in ABLATIONS if m not in groups]
        if missing:
            _note(notes, f"ablations.png: no runs of {', '.join(missing)} (skipped)")
        fig, axes = _new_axes(3, width=4.8)
        plot_learning_curves(groups, ablations, ax=axes[0], legend_outside=False)
        for ax, metric in zip(axes[1:], ("time_avg_aoi", "energy_kj"), strict=True):
            plot_bars(summary, ablations, metric, ax)
        fig.suptitle("SAC-TLA ablations (mean over seeds, spread: 95 % CI)")
        files["ablations"] = _save(fig, out / "ablations.png", dpi)
    else:
        _note(notes, "ablations.png: needs sac_tla and an ablation (experiment=ablations)")

    pairs = [m for m in method_order(groups) if m + SINGLE_BF in groups]
    if pairs:
        fig, axes = _new_axes(3, width=4.8)
        for ax, metric in zip(axes, ("time_avg_aoi", "energy_kj", "q_fraction"), strict=True):
            plot_grouped_bars(summary, pairs, metric, ax)
        fig.suptitle("Coherent distributed beamforming against a single UAV transmitting")
        files["beamforming"] = _save(fig, out / "beamforming.png", dpi)
    else:
        _note(
            notes,
            "beamforming.png: needs a method run with and without "
            "scenario.beamforming=single (experiment=ablations)",
        )
    return FigureReport(summary, files, notes)
