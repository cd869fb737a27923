"""Figures and the summary table of a sweep: ``python -m marl_uav.results.plots sweep_dir=PATH``.

Walks ``PATH`` (a Hydra multirun folder, a tree of them, or one run directory) with
``marl_uav.results.runs`` and writes, into ``out_dir`` (default ``PATH/figures``):

| file | what |
|---|---|
| ``summary.csv`` | one row per method: final evaluation metrics, mean over seeds, std, 95 % CI |
| ``claims.md`` | each of the paper's claims with its verdict (``marl_uav.results.claims``) |
| ``episode_reward.png`` | the learners' evaluation return against frames (mean, 95 % CI band) |
| ``aoi_curves.png`` | the learners' time-averaged AoI against frames, heuristics as dashed lines |
| ``wall_time.png`` | AoI and episode reward against training wall time |
| ``aoi_energy.png`` | time-averaged AoI and energy per method with 95 % CIs (bars) |
| ``ablations.png`` | SAC-TLA against its ablations (no window, no layer norm, no attention) |
| ``beamforming.png`` | coherent beamforming against ``scenario.beamforming=single`` |

``python -m marl_uav.results.plots results=docs/results`` redraws every committed figure and table
from the committed data (``make_result_figures``): run folders' ``evaluation.json`` and
``metrics.csv``, the policy exports and the generalisation bench's JSON files.

Methods with no runs are skipped with a note. The functions draw on
``matplotlib.figure.Figure`` objects, never pyplot, so the caller's backend (Agg here,
inline in a notebook) is left alone; the notebook ``notebooks/per_agent_rewards.ipynb``
uses the per-agent views.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from marl_uav.algorithms.methods import METHOD_RECORDS
from marl_uav.results.claims import check_claims, check_rivals, claims_markdown
from marl_uav.results.runs import (
    ABLATIONS,
    AXIS_LABELS,
    LEARNERS,
    METHODS,
    SINGLE_BF,
    Episodes,
    Run,
    _note,
    find_runs,
    group_runs,
    is_heuristic,
    learning_curve,
    load_run,
    method_order,
    per_agent_columns,
    summarize_runs,
)

log = logging.getLogger(__name__)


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
    ax.set_ylabel(AXIS_LABELS.get(metric, metric))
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


# --- Per-agent views (the notebook) -----------------------------------------------------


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


def plot_trajectory_panels(
    runs: Sequence[Run], episodes: int = 8, seed: int = 999, index: int = 0
) -> Figure:
    """One held-out episode of each run side by side (``plot_trajectories``): each run's
    policy from its checkpoint or its policy export, ``episodes`` episodes from ``seed``."""
    from marl_uav.results.runs import evaluation_episodes

    fig = Figure(figsize=(6.05 * len(runs), 7.26), layout="constrained")
    for ax, run in zip(np.atleast_1d(fig.subplots(1, len(runs))), runs, strict=True):
        played = evaluation_episodes(run, episodes=episodes, seed=seed)
        plot_trajectories(played, index, ax)
        stats = played.stats
        ax.set_title(
            f"{run.path.name}: time-averaged AoI {float(stats.time_avg_aoi[index]):.2f}, "
            f"energy {float(stats.energy_kj[index]):.1f} kJ",
            fontsize="medium",
        )
    return fig


# The committed results under docs/results that ``results=`` redraws: the comparison's
# sweeps, the runs of the trajectories figure (seed 999's first episode), the learning
# check's runs and the generalisation bench's JSON files.
RESULT_SWEEPS = ("standard/runs/paper_figs", "ppo/runs", "standard/runs/ablations")
TRAJECTORY_RUNS = (
    "standard/runs/paper_figs/sac_tla_seed0",
    "standard/runs/paper_figs/sac_tla_seed2",
    "standard/runs/paper_figs/sac_critic_ln_seed0",
    "standard/runs/paper_figs/greedy_seed0",
)
_SEEDS = (0, 1, 2)


def _bench_entries(folder: Path, label: str, prefix: str, suffix: str = "") -> list[str]:
    files = [folder / f"{prefix}_seed{seed}{suffix}.json" for seed in _SEEDS]
    return [f"{label}={path}" for path in files if path.exists()]


def plot_checks(run_dirs: list[Path], out: Path) -> Path:
    """The learning check's runs (``marl_uav.bench.learning_check``): each run's evaluation
    AoI against wall minutes, the heuristics' held-out AoI dashed, and each run's held-out
    AoI as a marker at its end."""
    from marl_uav.algorithms.methods import METHODS_BY_NAME
    from marl_uav.bench.learning_check import TARGETS

    def color(method: str) -> str:
        return METHODS_BY_NAME[method].color if method in METHODS_BY_NAME else "C0"

    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.subplots()
    heuristics: dict[str, float] = {}
    for run_dir in run_dirs:
        run = load_run(run_dir)
        check_file = json.loads((run_dir / "learning_check.json").read_text())["results"]
        learner = next(iter(check_file))
        m = run.metrics.dropna(subset=["time_avg_aoi"])
        minutes = m["wall_seconds"].to_numpy() / 60
        seed = run.config.get("seed", "?")
        (line,) = ax.plot(
            minutes,
            m["time_avg_aoi"],
            marker="o",
            markersize=3,
            label=f"{learner}, seed {seed} (trainer's evaluation)",
        )
        ax.plot(
            minutes[-1],
            check_file[learner]["time_avg_aoi"],
            marker="*",
            markersize=12,
            color=line.get_color(),
            linestyle="none",
        )
        for h in TARGETS:
            heuristics.setdefault(h, check_file[h]["time_avg_aoi"])
    for h, aoi in heuristics.items():
        ax.axhline(aoi, color=color(h), linestyle="--", linewidth=1.2, label=f"{h} (held-out)")
    ax.plot(
        [],
        [],
        marker="*",
        color="grey",
        linestyle="none",
        markersize=10,
        label="final policy, held-out",
    )
    ax.set_xlabel("training wall time (minutes)")
    ax.set_ylabel(AXIS_LABELS["time_avg_aoi"])
    _log_aoi_axis(ax)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out


def _log_aoi_axis(ax: Axes) -> None:
    """A log AoI axis with plain ticks at round slot counts (2, 3, ..., 30) in its range."""
    ax.set_yscale("log")
    low, high = ax.get_ylim()
    ticks = [t for t in (2, 3, 4, 5, 6, 8, 10, 15, 20, 30) if low <= t <= high]
    ax.set_yticks(ticks, [str(t) for t in ticks])
    ax.minorticks_off()


def make_result_figures(results_dir: str | Path, dpi: int = 120) -> dict[str, Path]:
    """Redraw every figure and table of the committed results from their data.

    ``standard/``: ``summary.csv``, ``claims.md`` and the comparison's figures from the run
    folders' ``evaluation.json`` and ``metrics.csv`` (``make_figures``), and
    ``trajectories.png`` from the policy exports; ``learning_check/curves.png`` from its
    runs' ``metrics.csv``; ``generalisation/``: the bench's figures and tables from its JSON
    files (``marl_uav.results.generalisation_plot``). Nothing is trained or benched again.

    Args:
        results_dir: ``docs/results`` (or a copy of it).
        dpi: resolution of the comparison's PNGs.

    Returns:
        Every file written, by name.
    """
    from contextlib import redirect_stdout

    from marl_uav.results import generalisation_plot

    root = Path(results_dir)
    report = make_figures([root / s for s in RESULT_SWEEPS], root / "standard", dpi, True)
    files = {f"standard/{name}": path for name, path in report.files.items()}
    fig = plot_trajectory_panels([load_run(root / r) for r in TRAJECTORY_RUNS])
    files["standard/trajectories"] = _save(fig, root / "standard" / "trajectories.png", 100)
    checks = sorted((root / "learning_check").glob("seed*"))
    if checks:
        files["learning_check/curves"] = plot_checks(checks, root / "learning_check" / "curves.png")

    onpolicy = root / "onpolicy"
    if (onpolicy / "runs").is_dir():
        baselines = [root / "standard" / "runs" / "paper_figs", root / "ppo" / "runs"]
        made = make_onpolicy_results(
            onpolicy / "runs",
            baselines,
            onpolicy,
            root / "generalisation" / "heuristics_paper.json",
        )
        files.update({f"onpolicy/{name}": path for name, path in made.items()})
    dagger = root / "dagger"
    if (dagger / "runs").is_dir():
        made = make_dagger_results(
            dagger / "runs",
            root / "standard" / "runs" / "paper_figs",
            dagger,
            root / "generalisation" / "heuristics_paper.json",
        )
        files.update({f"dagger/{name}": path for name, path in made.items()})

    bench = root / "generalisation"
    layouts = [
        *_bench_entries(bench, "SAC-TLA, one layout", "sac_tla_fixed"),
        *_bench_entries(bench, "SAC-TLA flat, across layouts", "flat_resample"),
        *_bench_entries(bench, "SAC-TLA set, across layouts", "set_resample"),
        *_bench_entries(bench, "DAgger student set, across layouts", "dagger_set_resample"),
        *_bench_entries(bench, "MAPPO set, across layouts", "mappo_set_resample"),
        *(f"{m}={bench / 'heuristics_paper.json'}:{m}" for m in ("greedy", "static")),
        f"mppi (privileged)={bench / 'heuristics_paper.json'}:mppi",
    ]
    figures = {"layouts": layouts}
    for n_sn in (30, 100):
        sizes = _bench_entries(bench, "SAC-TLA set, zero-shot", "set_resample", f"_nsn{n_sn}")
        if sizes:
            heuristics = bench / f"heuristics_paper_nsn{n_sn}.json"
            sizes += [f"{m}={heuristics}:{m}" for m in ("greedy", "static")]
            sizes.append(f"mppi (privileged)={bench / f'mppi_paper_nsn{n_sn}.json'}:mppi")
            figures[f"sizes_nsn{n_sn}"] = sizes
    if (bench / "heuristics_paper.json").exists():
        for name, entries in figures.items():
            table = bench / f"{name}_table.txt"
            with open(table, "w") as out, redirect_stdout(out):
                generalisation_plot.main([str(bench / f"{name}.png"), *entries])
            files[f"generalisation/{name}"] = bench / f"{name}.png"
            files[f"generalisation/{name}_table"] = table
    return files


# --- On-policy at scale (docs/onpolicy.md), distillation (docs/distillation.md) --------

ONPOLICY_METHODS = ("mappo", "ippo", "mappo_set")
ONPOLICY_BASELINES = ("sac_tla", "sac_critic_ln", "ppo")
ONPOLICY_HEURISTIC = "greedy"
DAGGER_METHODS = (
    "dagger",
    "dagger_tla",
    "dagger_set",
    "sac_tla_finetune",
    "sac_critic_ln_finetune",
)
DAGGER_BASELINES = ("sac_tla", "sac_critic_ln")


def make_onpolicy_results(
    runs_dir: str | Path,
    baselines_dirs: str | Path | list[str | Path],
    out_dir: str | Path,
    planner_json: str | Path | None = None,
) -> dict[str, Path]:
    """``summary.csv`` and ``curves.png`` of the on-policy runs (docs/onpolicy.md) beside
    the baselines: the final evaluation's mean over seeds with its 95 % bootstrap interval
    (``summarize_runs``), and the periodic evaluation's AoI against training frames and
    against training wall time (log axes: the on-policy runs are 50x the baselines' frames),
    greedy dashed and the planner's AoI on the training layout dotted.

    Args:
        runs_dir: the on-policy run folders (``mappo_seed0``, ...).
        baselines_dirs: folders of the comparison's runs (SAC-TLA, SAC + critic LN, PPO,
            greedy); other methods in them are left out.
        out_dir: where the two files go.
        planner_json: the generalisation bench's heuristics JSON (``mppi`` ->
            ``training_layout`` -> ``time_avg_aoi``); none: no planner line.
    """
    return _curves_results(
        runs_dir,
        ONPOLICY_METHODS,
        baselines_dirs,
        ONPOLICY_BASELINES,
        out_dir,
        planner_json,
        ("AoI by training frames", "training frames (env steps of all envs)"),
        log_x=True,
    )


def make_dagger_results(
    runs_dir: str | Path,
    baselines_dirs: str | Path | list[str | Path],
    out_dir: str | Path,
    planner_json: str | Path | None = None,
) -> dict[str, Path]:
    """``summary.csv`` and ``curves.png`` of the distillation runs (docs/distillation.md):
    the DAgger students (flat, ``model=tla``, set encoder across layouts) and the
    planner-guided fine-tunes, beside SAC-TLA and SAC + critic LN from scratch, greedy
    dashed and the planner dotted. The curves are the periodic evaluation's AoI against
    frames (a DAgger run's frames are its labels: every visited state is labelled) and
    against wall time, labelling included.

    Args:
        runs_dir: the distillation run folders (``paper_flat_seed0``, ...).
        baselines_dirs: folders of the standard runs (SAC-TLA, SAC + critic LN, greedy).
        out_dir: where the two files go.
        planner_json: as ``make_onpolicy_results``'s.
    """
    return _curves_results(
        runs_dir,
        DAGGER_METHODS,
        baselines_dirs,
        DAGGER_BASELINES,
        out_dir,
        planner_json,
        ("AoI by labels (DAgger) or frames (RL)", "planner labels (DAgger) / training frames"),
        log_x=False,
        log_y=True,
    )


def _curves_results(
    runs_dir: str | Path,
    methods_drawn: Sequence[str],
    baselines_dirs: str | Path | list[str | Path],
    baseline_methods: Sequence[str],
    out_dir: str | Path,
    planner_json: str | Path | None,
    frames_axis: tuple[str, str],
    log_x: bool,
    log_y: bool = False,
) -> dict[str, Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    own = find_runs(runs_dir, notes)
    if isinstance(baselines_dirs, str | Path):
        baselines_dirs = [baselines_dirs]
    baselines = [
        r
        for folder in baselines_dirs
        for r in find_runs(folder, notes)
        if r.method in (*baseline_methods, ONPOLICY_HEURISTIC)
    ]
    runs = [*own, *baselines]
    summary = summarize_runs(runs, notes)
    summary.to_csv(out / "summary.csv", index=False)
    groups = group_runs(runs)
    methods = [m for m in (*methods_drawn, *baseline_methods) if m in groups]
    fig = Figure(figsize=(11.5, 4.0), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    planner = None
    if planner_json is not None and Path(planner_json).exists():
        planner = json.loads(Path(planner_json).read_text())["mppi"]["training_layout"]
    for ax, x in zip(axes, ("frames", "wall_seconds"), strict=True):
        plot_learning_curves(
            groups,
            methods,
            "time_avg_aoi",
            ax=ax,
            flat=[ONPOLICY_HEURISTIC],
            notes=notes,
            legend_outside=x == "wall_seconds",
            x=x,
        )
        if planner is not None:
            ax.axhline(
                planner["time_avg_aoi"],
                color="C8",
                linestyle=":",
                linewidth=1.4,
                label=f"MPPI planner ({planner['episodes']} episodes, privileged)",
            )
        if log_x:
            ax.set_xscale("log")
    if log_y:  # the students start where RL ends: the low range is the one to read
        _log_aoi_axis(axes[0])
    if log_x:
        axes[0].xaxis.set_major_formatter(_frames_formatter())
    axes[0].set_xlabel(frames_axis[1])
    if axes[0].get_legend() is not None:  # one legend for both panels, beside the right one
        axes[0].get_legend().remove()
    axes[1].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[0].set_title(frames_axis[0])
    axes[1].set_title("AoI by training wall time")
    path = out / "curves.png"
    fig.savefig(path, dpi=110)
    for note in notes:
        print(f"note: {note}")
    return {"summary": out / "summary.csv", "curves": path}


def _frames_formatter() -> FuncFormatter:
    def fmt(value: float, _pos: int) -> str:
        if value >= 1e6:
            return f"{value / 1e6:g}M"
        return f"{value / 1e3:g}k" if value >= 1e3 else f"{value:g}"

    return FuncFormatter(fmt)


# --- Command line ---------------------------------------------------------------------


def _boolean(text: str) -> bool:
    if text.lower() not in ("true", "false"):
        raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
    return text.lower() == "true"


def _parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.results.plots",
        description="Summary table and figures of a sweep (Hydra-style key=value or --key value).",
    )
    parser.add_argument(
        "--sweep_dir",
        "--sweep-dir",
        action="append",
        help="multirun folder or run directory (repeat for several)",
    )
    parser.add_argument(
        "--results",
        type=Path,
        default=None,
        help="redraw every committed figure and table of this docs/results folder",
    )
    parser.add_argument(
        "--out_dir",
        "--out-dir",
        default=None,
        help="where the files go (default SWEEP_DIR/figures)",
    )
    parser.add_argument("--dpi", type=int, default=120, help="PNG resolution")
    parser.add_argument(
        "--finished_only",
        "--finished-only",
        type=_boolean,
        default=False,
        help="leave out runs short of their frame budget (true/false)",
    )
    # key=value (Hydra style) becomes --key=value
    argv = [f"--{a}" if re.match(r"^[a-z_-]+=", a) else a for a in argv]
    args = parser.parse_args(argv)
    if not args.sweep_dir and args.results is None:
        parser.error("give sweep_dir=PATH (repeatable) or results=docs/results")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    logging.basicConfig(level=logging.WARNING, format="note: %(message)s")
    args = _parse_args(sys.argv[1:] if argv is None else argv)
    if args.results is not None:
        for name, path in make_result_figures(args.results, dpi=args.dpi).items():
            print(f"{name}: {path}")
        return 0
    report = make_figures(
        args.sweep_dir, args.out_dir, dpi=args.dpi, finished_only=args.finished_only
    )
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        columns = [
            "algorithm",
            "seeds",
            "time_avg_aoi",
            "time_avg_aoi_ci_low",
            "time_avg_aoi_ci_high",
            "energy_kj",
            "energy_kj_ci_low",
            "energy_kj_ci_high",
            "q_fraction",
            "coverage",
            "frames",
        ]
        print(report.summary[columns].to_string(index=False, float_format="%.3f"))
        print("\n" + report.files["claims"].read_text())
    for name, path in report.files.items():
        print(f"{name}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
