"""The expert-iteration figure (issue 37): each stage of each seed's chain against the planner.

``plot_chain(chain_runs, out, leaderboard)`` reads every committed chain folder
(``<chain_runs>/<seed folder>/chain.json`` and its stages' ``metrics.csv``) and draws the
periodic evaluation's AoI (left) and return (right) against the chain's wall time: the
stages one after another, each its own colour, one line per seed. The planner's scores
(the leaderboard's ``mppi`` row: the paper layout, and the mean of the unseen layouts, the
periodic evaluation of a run across layouts being drawn from random layouts too) are the
dotted lines a learned policy has to pass.

``plot_finetunes(runs, out)`` draws the fine-tunes from one chain's DAgger student side by
side (the chain's own, behaviour cloning fading 1 -> 0; without the term; with it kept at
1): periodic AoI and return against online frames, each run's coefficient dotted.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from matplotlib.figure import Figure

from marl_uav.experiments.chain import CHAIN_RECORD
from marl_uav.training.metrics import axis_label

# The stages' colours, by position in the chain (the chains here have three).
COLOURS = ("C0", "C2", "C3", "C4", "C5")
METRICS = ("time_avg_aoi", "return_mean")


def chain_curves(chain_dir: Path) -> dict[str, list[dict[str, float]]]:
    """Each finished stage's periodic evaluations, in the chain's order, ``wall_hours``
    counted from the chain's start (a stage starts where the one before it ended)."""
    record = json.loads((chain_dir / CHAIN_RECORD).read_text())
    offset, out = 0.0, {}
    for stage, summary in record.items():
        with open(chain_dir / stage / "metrics.csv", newline="") as f:
            rows = [r for r in csv.DictReader(f) if r.get("time_avg_aoi")]
        out[stage] = [
            {
                "wall_hours": offset + float(r["wall_seconds"] or 0) / 3600,
                **{m: float(r[m]) for m in METRICS},
            }
            for r in rows
        ]
        offset += float(summary["wall_seconds"]) / 3600
    return out


def _log_aoi(ax) -> None:
    """A log AoI axis with plain ticks: a fallen fine-tune's spike would flatten the range
    the stages compete in."""
    ax.set_yscale("log")
    low, high = ax.get_ylim()
    ticks = [t for t in (2, 3, 4, 5, 6, 8, 10, 15, 20, 30) if low <= t <= high]
    ax.set_yticks(ticks, [str(t) for t in ticks])
    ax.minorticks_off()


def _save(fig: Figure, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out


def _planner(leaderboard: Path) -> dict[str, float]:
    if not leaderboard.exists():
        return {}
    with open(leaderboard, newline="") as f:
        row = next((r for r in csv.DictReader(f) if r["name"] == "mppi"), None)
    if row is None:
        return {}
    keys = ("paper_aoi", "paper_return", "unseen_aoi", "unseen_return")
    return {k: float(row.get(k) or "nan") for k in keys}


def plot_chain(chain_runs: str | Path, out: str | Path, leaderboard: str | Path) -> Path | None:
    """Write the figure to ``out``; ``None`` (nothing written) when no chain has finished a
    stage."""
    chains = sorted(p.parent for p in Path(chain_runs).glob(f"*/{CHAIN_RECORD}"))
    curves = {c.name: chain_curves(c) for c in chains}
    if not any(curves.values()):
        return None
    stages = list(dict.fromkeys(s for chain in curves.values() for s in chain))
    fig = Figure(figsize=(11.5, 4.0), layout="constrained")
    axes = fig.subplots(1, 2)
    planner = _planner(Path(leaderboard))
    for ax, metric in zip(axes, METRICS, strict=True):
        for seed, chain in curves.items():
            for stage, rows in chain.items():
                colour = COLOURS[stages.index(stage) % len(COLOURS)]
                label = stage if seed == next(iter(curves)) else None
                x = [r["wall_hours"] for r in rows]
                ax.plot(x, [r[metric] for r in rows], color=colour, marker=".", label=label)
        short = "aoi" if metric == "time_avg_aoi" else "return"
        for where, style in (("paper", ":"), ("unseen", "-.")):
            value = planner.get(f"{where}_{short}", math.nan)
            if math.isfinite(value):
                text = f"planner, {'paper layout' if where == 'paper' else 'unseen layouts'}"
                ax.axhline(value, color="C8", linestyle=style, linewidth=1.4, label=text)
        ax.set_xlabel("chain wall time (h), stages one after another")
        ax.set_ylabel(axis_label(metric))
        ax.grid(alpha=0.3)
    _log_aoi(axes[0])
    axes[0].set_title(f"AoI of the periodic evaluation ({len(curves)} seeds)")
    axes[1].set_title("return of the periodic evaluation (the reward's objective)")
    axes[1].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, out)


def _metrics(run_dir: Path) -> list[dict[str, float]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("time_avg_aoi")]
    # bc_coef is empty where the actor took no step yet (the frame-0 score of the student)
    return [
        {"bc_coef": float(r["bc_coef"]) if r.get("bc_coef") else math.nan}
        | {k: float(r[k]) for k in ("frames", *METRICS)}
        for r in rows
    ]


def plot_finetunes(runs: dict[str, Path], out: str | Path) -> Path | None:
    """``runs``: a label -> run folder of each fine-tune (those without ``metrics.csv`` are
    left out); ``None`` when none has one."""
    curves = {k: _metrics(v) for k, v in runs.items() if (v / "metrics.csv").exists()}
    if not curves:
        return None
    fig = Figure(figsize=(11.5, 4.0), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric in zip(axes, METRICS, strict=True):
        coef = ax.twinx()
        for i, (label, rows) in enumerate(curves.items()):
            x = [r["frames"] for r in rows]
            ax.plot(
                x,
                [r[metric] for r in rows],
                color=COLOURS[i % len(COLOURS)],
                marker=".",
                label=label,
            )
            points = [(r["frames"], r["bc_coef"]) for r in rows if math.isfinite(r["bc_coef"])]
            if any(c > 0 for _, c in points):
                coef.plot(*zip(*points, strict=True), color=COLOURS[i % len(COLOURS)], ls=":")
        coef.set_ylim(0, 1.05)
        coef.set_ylabel("BC coefficient (dotted)")
        ax.set_xlabel("online frames")
        ax.set_ylabel(axis_label(metric))
        ax.grid(alpha=0.3)
    _log_aoi(axes[0])
    axes[0].set_title("AoI of the periodic evaluation (8 random layouts)")
    axes[1].set_title("return of the periodic evaluation")
    axes[0].legend(fontsize="small", loc="upper left")
    return _save(fig, out)
