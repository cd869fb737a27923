"""One run seen per agent: its per-agent curves over training, the coverage and trajectories
of a held-out episode, and trajectory panels of several runs (``notebooks/per_agent_rewards.ipynb``
uses them). Every view takes any number of UAVs: ``uav_colours`` gives each its own colour
(past the ten of matplotlib's cycle too), and the legends and bar labels fold to fit;
``episodes_at_size`` plays a size-free policy or a heuristic at a fleet size of one's choice."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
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

# Up to this many UAVs take matplotlib's colour cycle (C0 ... C9); more sample a colormap.
CYCLE_COLOURS = 10
# Up to this many bars are labelled uav_j; more are labelled j under an axis label.
NAMED_BARS = 8


def uav_colours(n_uav: int) -> list[Any]:
    """One distinct colour per UAV: ``C0`` ... ``C9`` up to ten UAVs (the colours of every
    other figure), else ``n_uav`` evenly spaced samples of the ``turbo`` colormap."""
    if n_uav <= CYCLE_COLOURS:
        return [f"C{j}" for j in range(n_uav)]
    from matplotlib import colormaps

    return [colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n_uav)]


def legend_columns(entries: int, per_column: int = 6) -> int:
    """Legend columns for ``entries`` entries, at most ``per_column`` to a column."""
    return max(1, -(-entries // per_column))


def _uav_bars(ax: Axes, values: np.ndarray) -> None:
    """One bar per UAV in its colour, labelled ``uav_j`` (or ``j`` for a large fleet)."""
    n_uav = len(values)
    ax.bar(range(n_uav), values, color=uav_colours(n_uav))
    if n_uav <= NAMED_BARS:
        ax.set_xticks(range(n_uav), [f"uav_{j}" for j in range(n_uav)])
    else:
        ax.set_xticks(range(n_uav), [str(j) for j in range(n_uav)], fontsize="small")
        ax.set_xlabel("UAV")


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
    for col, colour in zip(columns, uav_colours(len(columns)), strict=True):
        name = col.removeprefix(f"{prefix}_")
        ax.plot(x, run.metrics[col], marker=marker, color=colour, label=name)
    fleet = prefix if prefix in run.metrics else f"{prefix}_mean"
    if fleet in run.metrics and (not columns or fleet == "return_mean"):
        style = {"color": "black", "linestyle": "--"} if columns else {}
        name = "mean of agents" if fleet == "return_mean" else "fleet"
        ax.plot(x, run.metrics[fleet], marker=marker, label=name, **style)
    ax.set_xlabel("training frames")
    ax.set_ylabel(axis_label(f"{prefix}_uav" if columns else prefix))
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize="small", loc="best", ncol=legend_columns(len(ax.lines)))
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


def plot_coverage(run: Run | None, stats: Any | None = None, ax: Axes | None = None) -> Axes:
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
    _uav_bars(ax, shares)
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
    for j, c in enumerate(uav_colours(paths.shape[1])):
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
    # Two columns for the paper's four UAVs; wider for a larger fleet, so it stays short.
    columns = max(2, legend_columns(paths.shape[1] + 1, per_column=3))
    ax.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=columns)
    return ax


def plot_episode_per_agent(run: Run | None, episodes: Episodes, index: int = 0) -> Figure:
    """Trajectories of one episode beside each UAV's coverage, return and energy (means over
    the ``K`` episodes), for any number of UAVs.

    Args:
        run: the run the episodes are of (its method and seed title the figure), or
            ``None`` for episodes of ``episodes_at_size``.
        episodes: from ``evaluation_episodes`` or ``episodes_at_size``.
        index: which episode's trajectories.
    """
    fig = Figure(figsize=(18, 5), layout="constrained")
    axes = fig.subplots(1, 4, width_ratios=[1.3, 1, 1, 1])
    plot_trajectories(episodes, index, axes[0])
    stats = episodes.stats
    plot_coverage(run, stats, axes[1])
    count = stats.rewards.shape[0]
    per_uav = {
        "return": (stats.returns.mean(0), "episode return"),
        "energy": (stats.energy.mean(0) / 1e3, "energy per UAV and episode (kJ)"),
    }
    for ax, (name, (values, ylabel)) in zip(axes[2:], per_uav.items(), strict=True):
        _uav_bars(ax, values.cpu().numpy())
        ax.set_ylabel(ylabel)
        ax.set_title(f"{name} per UAV ({count} episode{'s' * (count > 1)})")
        ax.grid(axis="y", alpha=0.3)
    scenario = episodes.scenario
    size = f"{scenario.n_uav} UAVs, {scenario.n_sn} SNs"
    title = f"{label(run.method)}, seed {run.seed}" if run is not None else episodes_title(episodes)
    fig.suptitle(f"{title}: evaluation episodes, {size}")
    return fig


@dataclass
class FleetEpisodes(Episodes):
    """``Episodes`` of ``episodes_at_size``, with what played them.

    Attributes:
        source: the policy, and for a learned one the size it trained on and whether the
            episodes' size is zero-shot.
    """

    source: str = ""


def episodes_title(episodes: Episodes) -> str:
    """What played ``episodes`` (``FleetEpisodes.source``), else the scenario's name."""
    if isinstance(episodes, FleetEpisodes) and episodes.source:
        return episodes.source
    return episodes.scenario.name


def episodes_at_size(
    policy: str, scenario: Any, episodes: int = 2, seed: int = 4242, device: str = "cpu"
) -> FleetEpisodes:
    """``episodes`` deterministic episodes of ``policy`` on ``scenario``, at its sizes.

    Args:
        policy: a heuristic's name (``greedy``, ``static``, ``random``) or a checkpoint or
            policy export (``dagger_set_layouts``): one trained at other sizes must be
            size-free (``marl_uav.training.checkpoint.policy_sizes``).
        scenario: the ``ScenarioConfig`` to play, e.g. ``make_scenario("paper", n_uav=6,
            n_sn=100)``.
        episodes: episodes run side by side.
        seed: their seed.
        device: torch device.

    Returns:
        ``FleetEpisodes`` (``source`` says what played them and whether the size is
        zero-shot), for ``plot_episode_per_agent(None, ...)``.

    Raises:
        ValueError: a fixed-size policy at another size (the message names it and its size).
    """
    import dataclasses

    from marl_uav.algorithms import get_algorithm, registered_algorithms
    from marl_uav.algorithms.config import ModelConfig
    from marl_uav.experiments.evaluate import check_sizes
    from marl_uav.training.checkpoint import is_policy_export, load_source, policy_sizes
    from marl_uav.training.episodes import evaluation_policy, make_evaluation_env, run_episodes
    from marl_uav.training.factory import load_trained

    heuristic = policy in registered_algorithms() and not get_algorithm(policy).builder.trainable
    if heuristic:
        played: Any = policy
        source = f"{policy} (heuristic)"
    else:
        state, path = load_source(policy)
        sizes = policy_sizes(state)
        known = {f.name for f in dataclasses.fields(ModelConfig)}
        model = ModelConfig(**{k: v for k, v in state["config"]["model"].items() if k in known})
        wanted = dataclasses.asdict(scenario)
        check_sizes(sizes, wanted, model, str(path) if is_policy_export(state) else None)
        played, _ = load_trained(state, device, scenario=scenario, compile=False)
        zero_shot = [scenario.n_uav, scenario.n_sn] not in sizes["trained_sizes"]
        trained = f"trained at {sizes['n_uav']} UAVs, {sizes['n_sn']} SNs"
        source = f"{path.stem} ({'zero-shot, ' if zero_shot else ''}{trained})"
    resolved = evaluation_policy(played, scenario)
    env = make_evaluation_env(resolved, scenario, episodes, seed, device)
    stats = run_episodes(resolved, env)
    return FleetEpisodes(stats, stats.sn_pos.cpu().numpy(), scenario, source)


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
