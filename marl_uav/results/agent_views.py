"""One run seen per agent: its per-agent curves over training, the coverage and trajectories
of a held-out episode, and trajectory panels of several runs (``notebooks/per_agent_rewards.ipynb``
uses them)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from marl_uav.results.curves import _new_axes, label
from marl_uav.results.runs import (
    Episodes,
    Run,
    per_agent_columns,
)
from marl_uav.training.metrics import axis_label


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
    ax.set_ylabel(axis_label(f"{prefix}_uav" if columns else prefix))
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
