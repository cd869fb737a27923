"""Figures and the summary table of a sweep: ``python -m marl_uav.plots sweep_dir=PATH``.

Walks ``PATH`` (a Hydra multirun folder, a tree of them, or one run directory), reads
every run's ``config.yaml``, ``metrics.csv`` and ``evaluation.json`` and writes, into
``out_dir`` (default ``PATH/figures``):

| file | what |
|---|---|
| ``summary.csv`` | one row per method: final evaluation metrics, mean and spread over seeds |
| ``episode_reward.png`` | the learners' evaluation return against frames, mean +- std over seeds |
| ``aoi_curves.png`` | the learners' time-averaged AoI against frames, heuristics as dashed lines |
| ``aoi_energy.png`` | time-averaged AoI and energy per method, heuristics included (bars) |
| ``ablations.png`` | SAC-TLA against its ablations (no window, no layer norm, no attention) |
| ``beamforming.png`` | coherent beamforming against ``scenario.beamforming=single`` |

A run's *method* is its algorithm's name plus a suffix per ablation read from its config
(``model.window=1`` -> ``_no_window``, ``model.layer_norm=false`` -> ``_no_layer_norm``,
``model.attention=false`` -> ``_no_attention`` for the temporal encoder, and
``scenario.beamforming=single`` -> ``_single_bf``), so ``sac_tla_no_window`` and
``greedy_single_bf`` are rows of their own. Methods with no runs are skipped with a note.

The helpers (``find_runs``, ``summarize_runs``, ``learning_curve``, the ``plot_*``
functions, ``load_policy``, ``evaluation_episodes``, ``resolve_run_dir``) serve the notebook
``notebooks/per_agent_rewards.ipynb`` too. They draw on ``matplotlib.figure.Figure``
objects, never pyplot, so the caller's backend (Agg here, inline in a notebook) is left
alone.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import re
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

log = logging.getLogger(__name__)

LEARNERS = ("sac_tla", "sac", "td3", "tqc", "ppo")
HEURISTICS = ("static", "greedy", "random")
METHODS = LEARNERS + HEURISTICS
ABLATIONS = ("sac_tla", "sac_tla_no_window", "sac_tla_no_layer_norm", "sac_tla_no_attention")
SINGLE_BF = "_single_bf"
# Final-evaluation metrics of summary.csv, each with a "<name>_std" column (over seeds).
METRICS = ("time_avg_aoi", "energy_kj", "q_fraction", "coverage", "return_mean")
LABELS = {
    "sac_tla": "SAC-TLA",
    "sac": "SAC",
    "td3": "TD3",
    "tqc": "TQC",
    "ppo": "PPO",
    "static": "Static",
    "greedy": "Greedy",
    "random": "Random",
    "masac": "MASAC",
    "sac_tla_no_window": "w/o window",
    "sac_tla_no_layer_norm": "w/o layer norm",
    "sac_tla_no_attention": "w/o attention",
}
AXIS_LABELS = {
    "time_avg_aoi": "time-averaged AoI (slots)",
    "energy_kj": "UAV energy per episode (kJ)",
    "q_fraction": "forwarded fraction Q",
    "coverage": "coverage",
    "return_mean": "episode reward",
}
_COLORS = {
    "sac_tla": "tab:red",
    "sac": "tab:blue",
    "td3": "tab:green",
    "tqc": "tab:purple",
    "ppo": "tab:orange",
    "static": "0.55",
    "greedy": "tab:brown",
    "random": "0.8",
    "sac_tla_no_window": "tab:cyan",
    "sac_tla_no_layer_norm": "tab:olive",
    "sac_tla_no_attention": "tab:pink",
}
RUN_FILES = ("metrics.csv", "evaluation.json")
# behind the value printed on a bar, so it reads on hatching too
_LABEL_BOX = {"facecolor": "white", "alpha": 0.75, "linewidth": 0, "pad": 1.0}
_SKIP_DIRS = {"checkpoints", "logs", "figures"}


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


def method_name(config: dict[str, Any]) -> str:
    """The method a run's config stands for: the algorithm name plus ablation suffixes.

    Args:
        config: a run's ``config.yaml`` as a mapping.
    """
    name = str(config["algorithm"]["name"])
    model = config.get("model") or {}
    scenario = config.get("scenario") or {}
    suffixes = []
    if model.get("encoder") == "tla":  # the MLP baselines have window 1 by design
        if int(model.get("window", 8)) == 1:
            suffixes.append("no_window")
        if model.get("layer_norm", True) is False:
            suffixes.append("no_layer_norm")
        if model.get("attention", True) is False:
            suffixes.append("no_attention")
    if scenario.get("beamforming", "coherent") == "single":
        suffixes.append("single_bf")
    return "_".join([name, *suffixes])


@dataclass
class Run:
    """One run directory's outputs.

    Attributes:
        path: the run directory.
        config: its ``config.yaml`` (the resolved training config) as a mapping.
        metrics: ``metrics.csv``, one row per evaluation (a heuristic has one, at frame 0).
        evaluation: ``evaluation.json`` (the last deterministic evaluation); may be empty.
    """

    path: Path
    config: dict[str, Any]
    metrics: pd.DataFrame
    evaluation: dict[str, float] = field(default_factory=dict)

    @property
    def algorithm(self) -> str:
        return str(self.config["algorithm"]["name"])

    @property
    def method(self) -> str:
        return method_name(self.config)

    @property
    def seed(self) -> int:
        return int(self.config.get("seed", 0))

    @property
    def trained(self) -> bool:
        """Whether the run trained (a heuristic run only evaluates, at frame 0)."""
        return "frames" in self.metrics and bool((self.metrics["frames"] > 0).any())

    @property
    def n_uav(self) -> int:
        return int((self.config.get("scenario") or {}).get("n_uav", 0)) or len(
            per_agent_columns(self.metrics, "return")
        )

    def final(self) -> dict[str, float]:
        """The run's final metrics: ``evaluation.json``, else the last ``metrics.csv`` row."""
        out: dict[str, float] = {}
        if len(self.metrics):
            out.update(self.metrics.iloc[-1].to_dict())
        out.update({k: v for k, v in self.evaluation.items() if isinstance(v, int | float)})
        return {k: float(v) for k, v in out.items() if isinstance(v, int | float)}


def _load_config(path: Path) -> dict[str, Any]:
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(path)
    try:
        return OmegaConf.to_container(cfg, resolve=True)
    except Exception:  # an interpolation that needs Hydra (e.g. ${hydra:...}): keep it raw
        return OmegaConf.to_container(cfg, resolve=False)


def load_run(path: str | Path) -> Run:
    """Read one run directory (``config.yaml`` and ``metrics.csv`` / ``evaluation.json``).

    Raises:
        FileNotFoundError: ``path`` has no ``config.yaml`` or neither metrics file.
    """
    path = Path(path)
    if not (path / "config.yaml").exists():
        raise FileNotFoundError(f"{path} is not a run directory: no config.yaml")
    if not any((path / f).exists() for f in RUN_FILES):
        raise FileNotFoundError(f"{path} has no metrics.csv or evaluation.json (yet)")
    metrics = pd.DataFrame()
    if (path / "metrics.csv").exists() and (path / "metrics.csv").stat().st_size:
        metrics = pd.read_csv(path / "metrics.csv")
    evaluation = {}
    if (path / "evaluation.json").exists():
        evaluation = json.loads((path / "evaluation.json").read_text() or "{}")
    return Run(path, _load_config(path / "config.yaml"), metrics, evaluation)


def find_runs(root: str | Path, notes: list[str] | None = None) -> list[Run]:
    """Every run directory under ``root`` (``root`` itself may be one), sorted by path.

    Hydra's own ``.hydra/config.yaml`` (no metrics beside it) is not a run. A directory
    with a ``config.yaml`` but no readable metrics (a job still running, or one that
    failed at start) is skipped with a note.

    Args:
        root: a run directory, a multirun folder or any tree of them.
        notes: where the notes go (they are logged too).
    """
    root = Path(root)
    if not root.exists():
        raise FileNotFoundError(f"{root} does not exist")
    notes = notes if notes is not None else []
    runs = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and d not in _SKIP_DIRS)
        if "config.yaml" not in filenames:
            continue
        try:
            run = load_run(dirpath)
            if not len(run.metrics) and not run.evaluation:
                raise ValueError("empty metrics")
            run.method  # noqa: B018  (a config without algorithm.name is not a run)
        except (FileNotFoundError, ValueError, KeyError, TypeError, pd.errors.ParserError) as err:
            _note(notes, f"skipped {dirpath}: {err}")
            continue
        runs.append(run)
    return sorted(runs, key=lambda r: str(r.path))


def _note(notes: list[str], text: str) -> None:
    notes.append(text)
    log.warning(text)


def method_order(methods: Iterable[str]) -> list[str]:
    """``METHODS`` first, then the ablations, then any other method, alphabetically."""
    known = list(METHODS) + [m for m in ABLATIONS if m not in METHODS]
    methods = set(methods)
    bases = [m for m in known if m in methods]
    singles = [m + SINGLE_BF for m in known if m + SINGLE_BF in methods]
    return bases + singles + sorted(methods - set(bases) - set(singles))


def _std(values: np.ndarray) -> float:
    """Sample standard deviation (ddof 1); 0 for one value, like ``marl_uav.evaluation``."""
    values = values[np.isfinite(values)]
    return float(np.std(values, ddof=1)) if values.size > 1 else 0.0


def group_runs(runs: Iterable[Run]) -> dict[str, list[Run]]:
    """Runs by method, in ``method_order``."""
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.method, []).append(run)
    return {m: groups[m] for m in method_order(groups)}


def summarize_runs(runs: Sequence[Run], notes: list[str] | None = None) -> pd.DataFrame:
    """One row per method: each final metric's mean over runs and its ``*_std`` (ddof 1).

    Columns: ``algorithm`` (the method), ``seeds`` (distinct seeds), ``runs``, then for
    each of ``METRICS`` the mean and ``<metric>_std`` (spread over seeds, not the
    episode spread that ``metrics.csv``'s ``time_avg_aoi_std`` holds), ``frames`` (mean
    final frame count), ``scenario``.
    """
    notes = notes if notes is not None else []
    rows = []
    for method, group in group_runs(runs).items():
        finals = [r.final() for r in group]
        seeds = sorted({r.seed for r in group})
        if len(seeds) < len(group):
            _note(notes, f"{method}: {len(group)} runs but only seeds {seeds}; all averaged")
        scenarios = sorted({str((r.config.get("scenario") or {}).get("name", "?")) for r in group})
        if len(scenarios) > 1:
            _note(notes, f"{method}: runs on different scenarios {scenarios} averaged together")
        row: dict[str, Any] = {"algorithm": method, "seeds": len(seeds), "runs": len(group)}
        for metric in METRICS:
            values = np.array([f.get(metric, math.nan) for f in finals], dtype=float)
            row[metric] = float(np.nanmean(values)) if np.isfinite(values).any() else math.nan
            row[f"{metric}_std"] = _std(values)
        row["frames"] = float(np.mean([f.get("frames", 0.0) for f in finals]))
        row["scenario"] = "+".join(scenarios)
        rows.append(row)
    columns = ["algorithm", "seeds", "runs"]
    columns += [c for m in METRICS for c in (m, f"{m}_std")] + ["frames", "scenario"]
    return pd.DataFrame(rows, columns=columns)


@dataclass
class Curve:
    """A metric against frames over a method's seeds (``n`` seeds cover each point)."""

    frames: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    n: np.ndarray


def learning_curve(runs: Sequence[Run], metric: str = "return_mean") -> Curve | None:
    """``metric`` from ``metrics.csv`` against frames: mean and std (ddof 1) over runs.

    Runs evaluated at different frames (a wall-time cap stops each at its own count) are
    linearly interpolated onto the union of their frames, each within its own range only;
    a point's mean is over the runs that reach it (``Curve.n``). ``None`` when no run has
    the metric.
    """
    series = []
    for run in runs:
        if metric not in run.metrics or "frames" not in run.metrics:
            continue
        df = run.metrics[["frames", metric]].dropna().sort_values("frames")
        if len(df):
            series.append((df["frames"].to_numpy(float), df[metric].to_numpy(float)))
    if not series:
        return None
    grid = np.unique(np.concatenate([x for x, _ in series]))
    values = np.full((len(series), grid.size), np.nan)
    for i, (x, y) in enumerate(series):
        inside = (grid >= x[0]) & (grid <= x[-1])
        values[i, inside] = np.interp(grid[inside], x, y)
    n = np.isfinite(values).sum(0)
    mean = np.nansum(values, 0) / n
    dev = np.where(np.isfinite(values), values - mean, 0.0)
    std = np.sqrt((dev**2).sum(0) / np.maximum(n - 1, 1))
    return Curve(grid, mean, np.where(n > 1, std, 0.0), n)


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
) -> Axes:
    """Mean (line) and std over seeds (shaded) of ``metric`` against frames per method.

    Args:
        groups: runs by method (``group_runs``).
        methods: the methods to draw, in order; absent ones are noted.
        metric: a ``metrics.csv`` column.
        ax: axes to draw on (default: a new figure's).
        flat: methods drawn as horizontal lines at their mean (heuristics: no training).
        notes: where notes on missing methods go.
        legend_outside: the legend beside the axes (else inside, where it fits best).
    """
    notes = notes if notes is not None else []
    if ax is None:
        ax = _new_axes()[1][0]
    missing = [m for m in methods if m not in groups]
    if missing:
        _note(notes, f"{metric} curves: no runs of {', '.join(missing)} (skipped)")
    for method in methods:
        curve = learning_curve(groups.get(method, []), metric)
        if curve is None:
            continue
        c, name = color(method), f"{label(method)} (n={curve.n.max()})"
        marker = "o" if curve.frames.size <= 25 else None  # a short curve stays visible
        ax.plot(curve.frames, curve.mean, color=c, marker=marker, markersize=3, label=name)
        ax.fill_between(
            curve.frames,
            curve.mean - curve.std,
            curve.mean + curve.std,
            color=c,
            alpha=0.2,
            linewidth=0,
        )
    for method in flat:
        values = [r.final().get(metric, math.nan) for r in groups.get(method, [])]
        if values and np.isfinite(values).any():
            ax.axhline(
                np.nanmean(values),
                color=color(method),
                linestyle="--",
                linewidth=1.2,
                label=f"{label(method)} (heuristic)",
            )
    ax.set_xlabel("training frames (env steps of all envs)")
    ax.set_ylabel(AXIS_LABELS.get(metric, metric))
    ax.grid(alpha=0.3)
    if ax.lines and legend_outside:  # the curves and the heuristics' lines fill the axes
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    elif ax.lines:
        ax.legend(fontsize="small", loc="best")
    return ax


def plot_bars(
    summary: pd.DataFrame,
    methods: Sequence[str],
    metric: str,
    ax: Axes | None = None,
) -> Axes:
    """Bars of ``metric`` with ``<metric>_std`` error bars, one per method present."""
    if ax is None:
        ax = _new_axes()[1][0]
    rows = summary.set_index("algorithm")
    present = [m for m in methods if m in rows.index]
    means = [rows.loc[m, metric] for m in present]
    errors = [rows.loc[m, f"{metric}_std"] for m in present]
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
        if method.removesuffix(SINGLE_BF) in HEURISTICS:
            bar.set_hatch("//")
    ax.bar_label(bars, fmt="%.3g", fontsize="x-small", label_type="center", bbox=_LABEL_BOX)
    ax.set_xticks(range(len(present)), [label(m) for m in present], rotation=30, ha="right")
    ax.set_ylabel(AXIS_LABELS.get(metric, metric))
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
        errors = [rows.loc[b + suffix, f"{metric}_std"] for b in bases]
        top = max([top, *(np.add(means, errors))])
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
    ax.set_ylabel(AXIS_LABELS.get(metric, metric))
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
    sweep_dir: str | Path | Sequence[str | Path], out_dir: str | Path | None = None, dpi: int = 120
) -> FigureReport:
    """Read every run under ``sweep_dir`` and write ``summary.csv`` and the figures.

    Args:
        sweep_dir: a multirun folder, a run directory, or several of them.
        out_dir: where the files go (default ``<first sweep_dir>/figures``).
        dpi: resolution of the PNGs.

    Raises:
        FileNotFoundError: a ``sweep_dir`` does not exist, or none holds a run.
    """
    roots = [Path(sweep_dir)] if isinstance(sweep_dir, str | Path) else [Path(p) for p in sweep_dir]
    out = Path(out_dir) if out_dir is not None else roots[0] / "figures"
    notes: list[str] = []
    runs = [run for root in roots for run in find_runs(root, notes)]
    if not runs:
        raise FileNotFoundError(f"no run directories (config.yaml + metrics.csv) under {roots}")
    groups = group_runs(runs)
    summary = summarize_runs(runs, notes)
    out.mkdir(parents=True, exist_ok=True)
    files = {"summary": out / "summary.csv"}
    summary.to_csv(files["summary"], index=False)

    # the learners, plus any other trained method that is neither an ablation nor single-BF
    extra = [m for m in groups if m not in METHODS and m not in ABLATIONS and SINGLE_BF not in m]
    learners = [*LEARNERS, *(m for m in extra if any(r.trained for r in groups[m]))]
    if any(m in groups for m in learners):
        fig, (ax,) = _new_axes(width=8.5, height=4.5)
        plot_learning_curves(
            groups, learners, ax=ax, notes=notes, flat=[m for m in HEURISTICS if m in groups]
        )
        ax.set_title("Episode reward while training (mean, shaded: std over seeds)")
        files["episode_reward"] = _save(fig, out / "episode_reward.png", dpi)
        fig, (ax,) = _new_axes(width=8.5, height=4.5)
        plot_learning_curves(
            groups, learners, "time_avg_aoi", ax=ax, flat=[m for m in HEURISTICS if m in groups]
        )
        ax.set_title("Time-averaged AoI while training (mean, shaded: std over seeds)")
        files["aoi_curves"] = _save(fig, out / "aoi_curves.png", dpi)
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
        fig.suptitle("Final evaluation (mean, error bar: std over seeds; hatched: heuristics)")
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
        fig.suptitle("SAC-TLA ablations (mean, spread: std over seeds)")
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


# --- Per-agent views (the notebook) -----------------------------------------------------


def per_agent_columns(metrics: pd.DataFrame, prefix: str) -> list[str]:
    """``<prefix>_uav_0``, ``<prefix>_uav_1``, ... present in ``metrics``, by agent index."""
    pattern = re.compile(rf"^{re.escape(prefix)}_uav_(\d+)$")
    found = [(int(m.group(1)), c) for c in metrics.columns if (m := pattern.match(c))]
    return [c for _, c in sorted(found)]


def plot_per_agent(run: Run, prefix: str, ax: Axes | None = None) -> Axes:
    """``<prefix>_uav_j`` against frames, one line per agent; the fleet-wide ``prefix``
    column where there is no per-agent one (AoI and Q are fleet-wide), and the agents'
    mean return (dashed) beside the agents' returns. Energy and coverage of the fleet are
    sums over the UAVs, so they are left out where the per-UAV lines are drawn."""
    if ax is None:
        ax = _new_axes()[1][0]
    columns = per_agent_columns(run.metrics, prefix)
    x = run.metrics["frames"] if "frames" in run.metrics else np.arange(len(run.metrics))
    marker = "o" if len(run.metrics) < 30 else None
    for col in columns:
        ax.plot(x, run.metrics[col], marker=marker, label=col.removeprefix(f"{prefix}_"))
    fleet = prefix if prefix in run.metrics else f"{prefix}_mean"
    if fleet in run.metrics and (not columns or fleet == "return_mean"):
        style = {"color": "black", "linestyle": "--"} if columns else {}
        name = "mean of agents" if fleet == "return_mean" else "fleet"
        ax.plot(x, run.metrics[fleet], marker=marker, label=name, **style)
    ax.set_xlabel("training frames")
    ylabel = AXIS_LABELS.get(prefix, prefix)
    if columns and prefix in ("energy_kj", "coverage"):
        ylabel = {"energy_kj": "energy per UAV and episode (kJ)", "coverage": "coverage per UAV"}[
            prefix
        ]
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize="small", loc="best")
    return ax


def plot_training_overview(run: Run) -> Figure:
    """Panels over training: each agent's return, AoI and Q (fleet-wide), energy and
    coverage (per agent where ``energy_kj_uav_j`` / ``coverage_uav_j`` exist)."""
    fig = Figure(figsize=(15, 7.5), layout="constrained")
    axes = fig.subplots(2, 3).ravel()
    prefixes = ("return", "time_avg_aoi", "q_fraction", "energy_kj", "coverage")
    for ax, prefix in zip(axes, prefixes, strict=False):
        plot_per_agent(run, prefix, ax)
    axes[0].set_ylabel("episode return per agent")
    axes[-1].remove()
    fig.suptitle(f"{label(run.method)}, seed {run.seed}, over training: {run.path}")
    return fig


def plot_coverage(run: Run, stats: Any | None = None, ax: Axes | None = None) -> Axes:
    """Each UAV's share of the SN-slots served, as bars: from ``stats.coverage`` (an
    ``EpisodeStats``, mean over its episodes) when given, else from the run's final
    ``coverage_uav_j`` values."""
    if ax is None:
        ax = _new_axes()[1][0]
    if stats is not None:
        shares = stats.coverage.mean(0).cpu().numpy()
    else:
        final = run.final()
        shares = np.array(
            [final[c] for c in per_agent_columns(pd.DataFrame(columns=list(final)), "coverage")]
        )
    ax.bar(range(len(shares)), shares, color=[f"C{j}" for j in range(len(shares))])
    ax.set_xticks(range(len(shares)), [f"uav_{j}" for j in range(len(shares))])
    ax.set_ylabel("share of SN-slots served")
    ax.set_title(
        f"coverage per UAV (all: {shares.sum():.2f})" if len(shares) else "no per-UAV coverage"
    )
    ax.grid(axis="y", alpha=0.3)
    return ax


def load_policy(run: Run, device: str = "cpu") -> tuple[Any, Any]:
    """The run's deterministic policy and its validated settings.

    A trained run's policy is rebuilt from its config and ``checkpoints/last.pt``; a
    heuristic run's is the heuristic itself (it has no checkpoint).

    Returns:
        ``(policy, settings)``: an ``obs -> action`` callable for ``run_episodes`` and
        the run's ``marl_uav.training.config.Settings``.
    """
    from marl_uav.training.checkpoint import find_checkpoint, load_checkpoint
    from marl_uav.training.config import validate_config
    from marl_uav.training.trainer import build_algorithm

    config = {**run.config, "device": device}
    settings = validate_config(config)
    algo = build_algorithm(settings)
    if algo.trainable:
        checkpoint = find_checkpoint(run.path)
        if checkpoint is None:
            raise FileNotFoundError(f"{run.path} trained but has no checkpoints/last.pt")
        algo.load_state_dict(load_checkpoint(checkpoint)["algorithm"])
    return algo.evaluation_policy(deterministic=True), settings


@dataclass
class Episodes:
    """Evaluation episodes of a run's policy, for the per-agent views.

    Attributes:
        stats: ``EpisodeStats`` (per-agent rewards, energy, coverage, ``trajectories``).
        sn_pos: ``(K, S, 2)`` SN positions of the ``K`` episodes, in metres.
        scenario: the run's ``ScenarioConfig``.
    """

    stats: Any
    sn_pos: np.ndarray
    scenario: Any


def evaluation_episodes(
    run: Run, episodes: int = 1, seed: int | None = None, device: str = "cpu"
) -> Episodes:
    """Run the run's deterministic policy for ``episodes`` episodes side by side.

    Args:
        run: a run (trained: rebuilt from its checkpoint; or a heuristic run).
        episodes: episodes run at once.
        seed: simulator seed (default the run's ``trainer.eval_seed``, the episodes its
            evaluations saw).
        device: torch device.
    """
    from marl_uav.core.simulator import Simulator
    from marl_uav.evaluation import run_episodes

    policy, settings = load_policy(run, device)
    seed = settings.trainer.eval_seed if seed is None else seed
    sim = Simulator(settings.scenario, num_envs=episodes, device=device, seed=seed)
    stats = run_episodes(policy, sim)
    return Episodes(stats, sim.sn_pos.cpu().numpy(), settings.scenario)


def plot_trajectories(episodes: Episodes, index: int = 0, ax: Axes | None = None) -> Axes:
    """One episode's UAV paths (start: circle, end: triangle with the DPAM disc) over the
    SNs, with the direction of the BS.

    Args:
        episodes: from ``evaluation_episodes``.
        index: which of the ``K`` episodes.
        ax: axes to draw on (default: a new figure's).
    """
    from matplotlib.patches import Circle, Rectangle

    if ax is None:
        ax = _new_axes(width=6.0, height=6.0)[1][0]
    stats, scenario = episodes.stats, episodes.scenario
    paths = stats.trajectories[index].cpu().numpy()  # (T + 1, U, 2)
    sns = episodes.sn_pos[index]
    side = float(scenario.area_size)
    ax.add_patch(Rectangle((0, 0), side, side, fill=False, color="0.4", linestyle=":"))
    served = stats.coverage[index].cpu().numpy()
    ax.scatter(sns[:, 0], sns[:, 1], s=18, c="0.35", marker="s", label=f"SNs ({len(sns)})")
    for j in range(paths.shape[1]):
        c = f"C{j}"
        ax.plot(
            paths[:, j, 0],
            paths[:, j, 1],
            color=c,
            linewidth=1.4,
            label=f"uav_{j} (coverage {served[j]:.2f})",
        )
        ax.plot(*paths[0, j], "o", color=c, markersize=7, markeredgecolor="black")
        ax.plot(*paths[-1, j], "^", color=c, markersize=9, markeredgecolor="black")
        ax.add_patch(Circle(paths[-1, j], float(scenario.comm_radius), color=c, alpha=0.08))
    bs = np.asarray(scenario.bs_position[:2], dtype=float)
    centre = np.array([side / 2, side / 2])
    direction = (bs - centre) / max(float(np.linalg.norm(bs - centre)), 1e-9)
    # an arrow toward the BS, from the area's edge outward (the BS is far outside)
    ax.annotate(
        "",
        xy=centre + direction * side * 0.8,
        xytext=centre + direction * side * 0.6,
        arrowprops={"arrowstyle": "->", "color": "black"},
    )
    ax.text(*(centre + direction * side * 0.62), " to BS", fontsize="small", va="top")
    margin = 0.1 * side
    ax.set_xlim(-margin, side + margin)
    ax.set_ylim(-margin, side + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"episode {index}: time-averaged AoI {float(stats.time_avg_aoi[index]):.2f}, "
        f"energy {float(stats.energy_kj[index]):.1f} kJ"
    )
    ax.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    return ax


def plot_episode_per_agent(run: Run, episodes: Episodes, index: int = 0) -> Figure:
    """Trajectories of one episode beside each UAV's coverage and return (means over the
    ``K`` episodes)."""
    fig = Figure(figsize=(14, 5), layout="constrained")
    axes = fig.subplots(1, 3, width_ratios=[1.3, 1, 1])
    plot_trajectories(episodes, index, axes[0])
    plot_coverage(run, episodes.stats, axes[1])
    returns = episodes.stats.returns.mean(0).cpu().numpy()
    axes[2].bar(range(len(returns)), returns, color=[f"C{j}" for j in range(len(returns))])
    axes[2].set_xticks(range(len(returns)), [f"uav_{j}" for j in range(len(returns))])
    axes[2].set_ylabel("episode return")
    axes[2].set_title(f"return per UAV (mean of {episodes.stats.rewards.shape[0]} episodes)")
    axes[2].grid(axis="y", alpha=0.3)
    fig.suptitle(f"{label(run.method)}, seed {run.seed}: evaluation episodes")
    return fig


def resolve_run_dir(env_var: str = "MARL_UAV_RUN_DIR") -> Path:
    """The run or sweep directory to look at: ``$MARL_UAV_RUN_DIR``, else the newest run
    under ``outputs/`` or ``multirun/`` of the working directory or of the repository.

    Raises:
        FileNotFoundError: neither is there.
    """
    if os.environ.get(env_var):
        return Path(os.environ[env_var]).expanduser()
    repo = Path(__file__).resolve().parents[1]
    roots = [base / name for base in (Path.cwd(), repo) for name in ("outputs", "multirun")]
    found = latest_run_dir(*roots)
    if found is None:
        raise FileNotFoundError(
            f"set {env_var} to a run or sweep directory, or make one first, e.g. "
            "python -m marl_uav.train scenario=small trainer=tiny"
        )
    return found


def latest_run_dir(*roots: str | Path) -> Path | None:
    """The most recently modified run directory under ``roots`` (default ``outputs`` and
    ``multirun`` of the working directory), or ``None``."""
    roots = roots or (Path("outputs"), Path("multirun"))
    found = []
    for root in map(Path, roots):
        if root.exists():
            found += [
                p.parent for p in root.rglob("metrics.csv") if (p.parent / "config.yaml").exists()
            ]
    return max(found, key=lambda p: (p / "metrics.csv").stat().st_mtime) if found else None


def pick_run(runs: Sequence[Run], method: str | None = None) -> Run:
    """The run to inspect: the lowest seed of ``method`` (default: ``sac_tla`` if there,
    else the first trained run, else the first run)."""
    if not runs:
        raise ValueError("no runs to pick from")
    if method is not None:
        chosen = [r for r in runs if r.method == method]
        if not chosen:
            raise ValueError(f"no run of {method!r}; have {sorted({r.method for r in runs})}")
    else:
        chosen = [r for r in runs if r.method == "sac_tla"] or [r for r in runs if r.trained]
        chosen = chosen or list(runs)
    return min(chosen, key=lambda r: (r.seed, str(r.path)))


# --- Command line ---------------------------------------------------------------------


def _parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.plots",
        description="Summary table and figures of a sweep (Hydra-style key=value or --key value).",
    )
    parser.add_argument(
        "--sweep_dir",
        "--sweep-dir",
        action="append",
        required=True,
        help="multirun folder or run directory (repeat for several)",
    )
    parser.add_argument(
        "--out_dir",
        "--out-dir",
        default=None,
        help="where the files go (default SWEEP_DIR/figures)",
    )
    parser.add_argument("--dpi", type=int, default=120, help="PNG resolution")
    # key=value (Hydra style) becomes --key=value
    argv = [f"--{a}" if re.match(r"^[a-z_-]+=", a) else a for a in argv]
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    logging.basicConfig(level=logging.WARNING, format="note: %(message)s")
    args = _parse_args(sys.argv[1:] if argv is None else argv)
    report = make_figures(args.sweep_dir, args.out_dir, dpi=args.dpi)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        columns = [
            "algorithm",
            "seeds",
            "time_avg_aoi",
            "time_avg_aoi_std",
            "energy_kj",
            "energy_kj_std",
            "q_fraction",
            "coverage",
            "frames",
        ]
        print(report.summary[columns].to_string(index=False, float_format="%.3f"))
    for name, path in report.files.items():
        print(f"{name}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
