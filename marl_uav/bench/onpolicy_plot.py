"""The on-policy runs at scale beside the off-policy learners, greedy and the planner.

    python -m marl_uav.bench.onpolicy_plot [--runs docs/results/onpolicy/runs]
        [--baselines docs/results/standard/runs/paper_figs docs/results/ppo/runs]
        [--out docs/results/onpolicy]

Writes into ``--out``: ``summary.csv`` (``marl_uav.runs.summarize_runs`` over the on-policy
runs and the baselines' runs: each method's final evaluation on the 64 held-out episodes,
mean over seeds with its 95 % bootstrap interval) and ``curves.png``, the periodic
evaluation's AoI against training frames and against training wall time (both on log
axes: the on-policy runs are 50x the baselines' frames), with greedy as a dashed line and
the planner's AoI on the training layout (``--planner``, the generalisation bench's
heuristics JSON) as a dotted one. Nothing is trained or evaluated again.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from matplotlib.figure import Figure

from marl_uav.runs import find_runs, group_runs, summarize_runs

ONPOLICY = ("mappo", "ippo")
BASELINES = ("sac_tla", "sac_critic_ln", "ppo")
HEURISTIC = "greedy"


def make_onpolicy_results(
    runs_dir: str | Path,
    baselines_dirs: str | Path | list[str | Path],
    out_dir: str | Path,
    planner_json: str | Path | None = None,
) -> dict[str, Path]:
    """``summary.csv`` and ``curves.png`` of the on-policy runs beside the baselines.

    Args:
        runs_dir: the on-policy run folders (``mappo_seed0``, ...).
        baselines_dirs: folders of the comparison's runs (SAC-TLA, SAC + critic LN, PPO,
            greedy); other methods in them are left out.
        out_dir: where the two files go.
        planner_json: the generalisation bench's heuristics JSON (``mppi`` ->
            ``training_layout`` -> ``time_avg_aoi``); none: no planner line.
    """
    from marl_uav.plots import plot_learning_curves

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    onpolicy = find_runs(runs_dir, notes)
    if isinstance(baselines_dirs, str | Path):
        baselines_dirs = [baselines_dirs]
    baselines = [
        r
        for folder in baselines_dirs
        for r in find_runs(folder, notes)
        if r.method in (*BASELINES, HEURISTIC)
    ]
    runs = [*onpolicy, *baselines]
    summary = summarize_runs(runs, notes)
    summary.to_csv(out / "summary.csv", index=False)
    groups = group_runs(runs)
    methods = [m for m in (*ONPOLICY, *BASELINES) if m in groups]
    fig = Figure(figsize=(11.5, 4.0), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    planner = None
    if planner_json is not None and Path(planner_json).exists():
        planner = json.loads(Path(planner_json).read_text())["mppi"]["training_layout"]
    for ax, x in zip(axes, ("frames", "wall_seconds"), strict=True):
        plot_learning_curves(
            groups, methods, "time_avg_aoi", ax=ax, flat=[HEURISTIC], notes=notes,
            legend_outside=x == "wall_seconds", x=x,
        )  # fmt: skip
        if planner is not None:
            ax.axhline(
                planner["time_avg_aoi"], color="C8", linestyle=":", linewidth=1.4,
                label=f"MPPI planner ({planner['episodes']} episodes, privileged)",
            )  # fmt: skip
        ax.set_xscale("log")
    axes[0].xaxis.set_major_formatter(_frames_formatter())
    axes[1].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[0].set_title("AoI by training frames")
    axes[1].set_title("AoI by training wall time")
    path = out / "curves.png"
    fig.savefig(path, dpi=110)
    for note in notes:
        print(f"note: {note}")
    return {"summary": out / "summary.csv", "curves": path}


def _frames_formatter():
    from matplotlib.ticker import FuncFormatter

    def fmt(value: float, _pos: int) -> str:
        if value >= 1e6:
            return f"{value / 1e6:g}M"
        return f"{value / 1e3:g}k" if value >= 1e3 else f"{value:g}"

    return FuncFormatter(fmt)


def main(argv: list[str] | None = None) -> dict[str, Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="docs/results/onpolicy/runs")
    parser.add_argument(
        "--baselines",
        nargs="+",
        default=["docs/results/standard/runs/paper_figs", "docs/results/ppo/runs"],
    )
    parser.add_argument("--planner", default="docs/results/generalisation/heuristics_paper.json")
    parser.add_argument("--out", default="docs/results/onpolicy")
    args = parser.parse_args(argv)
    files = make_onpolicy_results(args.runs, args.baselines, args.out, args.planner)
    for name, path in files.items():
        print(f"{name}: {path}")
    return files


if __name__ == "__main__":
    main()
