"""The figures and tables of the committed results folder (``make_result_figures``, what
``python -m marl_uav.results.plots results=docs/results`` redraws): the paper sweeps', the
learning check's, the on-policy and DAgger curves, and the generalisation figures."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from marl_uav.results.agent_views import plot_trajectory_panels
from marl_uav.results.chain_plot import plot_chain, plot_finetunes
from marl_uav.results.curves import (
    _new_axes,
    _save,
    make_figures,
    plot_learning_curves,
)
from marl_uav.results.runs import (
    find_runs,
    group_runs,
    load_run,
)
from marl_uav.training.metrics import axis_label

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
    """The learning check's runs (``marl_uav.experiments.research.learning_check``): each
    run's evaluation AoI against wall minutes, the heuristics' held-out AoI dashed, and each
    run's held-out AoI as a marker at its end."""
    from marl_uav.algorithms.methods import METHODS_BY_NAME
    from marl_uav.experiments.research.learning_check import TARGETS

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
    ax.set_ylabel(axis_label("time_avg_aoi"))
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
        files["onpolicy/curves"] = made["curves"]
    dagger = root / "dagger"
    if (dagger / "runs").is_dir():
        made = make_dagger_results(
            dagger / "runs",
            root / "standard" / "runs" / "paper_figs",
            dagger,
            root / "generalisation" / "heuristics_paper.json",
        )
        files["dagger/curves"] = made["curves"]

    if (dagger / "bc_dip" / "runs").is_dir():
        files["dagger/bc_dip"] = plot_bc_dip(
            dagger / "bc_dip" / "runs", dagger / "runs", dagger / "bc_dip.png", dpi
        )

    chain_runs = dagger / "chain" / "runs"
    if chain_runs.is_dir():
        made = plot_chain(chain_runs, dagger / "chain" / "curves.png", root / "leaderboard.csv")
        if made is not None:
            files["dagger/chain/curves"] = made
        # the fine-tunes from seed 0's DAgger student: the chain's own and the two beside it
        made = plot_finetunes(
            {
                "BC 1 -> 0 over 60k frames (the chain's)": chain_runs / "set_seed0" / "finetune",
                "no BC": dagger / "runs" / "chain_finetune_nobc_seed0",
                "BC kept at 1": dagger / "runs" / "chain_finetune_bc_constant_seed0",
            },
            dagger / "chain" / "finetunes.png",
        )
        if made is not None:
            files["dagger/chain/finetunes"] = made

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


def plot_bc_dip(runs: Path, finetunes: Path, out: Path, dpi: int = 120) -> Path:
    """The fine-tunes' periodic AoI over their first 40,000 frames, with the fading
    behaviour-cloning term and without it, beside the 200k fine-tunes' seeds (issue 37)."""
    fig, axes = _new_axes(ncols=1, width=6.4, height=4.0)
    ax = axes[0]
    for run in [load_run(p) for p in sorted(finetunes.glob("sac_critic_ln_finetune_paper_seed*"))]:
        early = run.metrics[run.metrics["frames"] <= 40_000]
        ax.plot(early["frames"], early["time_avg_aoi"], color="0.7", lw=1)
    ax.plot([], [], color="0.7", lw=1, label="no BC, 200k runs (seeds 0-2)")
    bc_axis = ax.twinx()
    for run in find_runs(runs):
        with_bc = "bc_coef" in run.metrics and run.metrics["bc_coef"].max() > 0
        color = "tab:green" if with_bc else "tab:red"
        label = "BC 1 -> 0 over 30k frames" if with_bc else "no BC"
        ax.plot(run.metrics["frames"], run.metrics["time_avg_aoi"], color=color, label=label)
        if with_bc:
            bc_axis.plot(run.metrics["frames"], run.metrics["bc_coef"], color=color, ls=":")
    bc_axis.set_ylabel("BC coefficient (dotted)")
    bc_axis.set_ylim(0, 1.05)
    ax.set_xlabel("online frames")
    ax.set_ylabel(axis_label("time_avg_aoi"))
    _log_aoi_axis(ax)
    ax.xaxis.set_major_formatter(_frames_formatter())
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("SAC + critic LN from the flat DAgger student: periodic AoI", fontsize=10)
    return _save(fig, out, dpi)


def make_onpolicy_results(
    runs_dir: str | Path,
    baselines_dirs: str | Path | list[str | Path],
    out_dir: str | Path,
    planner_json: str | Path | None = None,
) -> dict[str, Any]:
    """``curves.png`` of the on-policy runs (docs/onpolicy.md) beside the baselines (their
    numbers are the leaderboard's rows): the periodic evaluation's AoI against training frames and
    against training wall time (log axes: the on-policy runs are 50x the baselines' frames),
    greedy dashed and the planner's AoI on the training layout dotted.

    Args:
        runs_dir: the on-policy run folders (``mappo_seed0``, ...).
        baselines_dirs: folders of the comparison's runs (SAC-TLA, SAC + critic LN, PPO,
            greedy); other methods in them are left out.
        out_dir: where the figure goes.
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
) -> dict[str, Any]:
    """``curves.png`` of the distillation runs (docs/distillation.md; their numbers are the
    leaderboard's rows):
    the DAgger students (flat, ``model=tla``, set encoder across layouts) and the
    planner-guided fine-tunes, beside SAC-TLA and SAC + critic LN from scratch, greedy
    dashed and the planner dotted. The curves are the periodic evaluation's AoI against
    frames (a DAgger run's frames are its labels: every visited state is labelled) and
    against wall time, labelling included.

    Args:
        runs_dir: the distillation run folders (``paper_flat_seed0``, ...).
        baselines_dirs: folders of the standard runs (SAC-TLA, SAC + critic LN, greedy).
        out_dir: where the figure goes.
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
) -> dict[str, Any]:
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
    drawn = [*methods, ONPOLICY_HEURISTIC]  # the learners' curves and greedy's line
    return {"curves": path, "drawn": {m: len(groups[m]) for m in drawn if m in groups}}


def _frames_formatter() -> FuncFormatter:
    def fmt(value: float, _pos: int) -> str:
        if value >= 1e6:
            return f"{value / 1e6:g}M"
        return f"{value / 1e3:g}k" if value >= 1e3 else f"{value:g}"

    return FuncFormatter(fmt)
