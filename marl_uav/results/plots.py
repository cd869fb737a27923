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

This module is the command; what it draws is in ``curves`` (learning curves, bars, a
sweep's figures), ``agent_views`` (per-agent and trajectory views) and ``committed_figures``
(the committed results folder), whose names it re-exports.
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from marl_uav.results.agent_views import (
    plot_coverage,
    plot_episode_per_agent,
    plot_per_agent,
    plot_training_overview,
    plot_trajectories,
    plot_trajectory_panels,
)
from marl_uav.results.committed_figures import (
    DAGGER_BASELINES,
    DAGGER_METHODS,
    ONPOLICY_BASELINES,
    ONPOLICY_HEURISTIC,
    ONPOLICY_METHODS,
    RESULT_SWEEPS,
    TRAJECTORY_RUNS,
    make_dagger_results,
    make_onpolicy_results,
    make_result_figures,
    plot_checks,
)
from marl_uav.results.curves import (
    LABELS,
    FigureReport,
    ci_errors,
    color,
    label,
    make_figures,
    plot_bars,
    plot_grouped_bars,
    plot_learning_curves,
)

__all__ = [
    "DAGGER_BASELINES",
    "DAGGER_METHODS",
    "LABELS",
    "ONPOLICY_BASELINES",
    "ONPOLICY_HEURISTIC",
    "ONPOLICY_METHODS",
    "RESULT_SWEEPS",
    "TRAJECTORY_RUNS",
    "FigureReport",
    "ci_errors",
    "color",
    "label",
    "main",
    "make_dagger_results",
    "make_figures",
    "make_onpolicy_results",
    "make_result_figures",
    "plot_bars",
    "plot_checks",
    "plot_coverage",
    "plot_episode_per_agent",
    "plot_grouped_bars",
    "plot_learning_curves",
    "plot_per_agent",
    "plot_trajectories",
    "plot_trajectory_panels",
    "plot_training_overview",
]

log = logging.getLogger(__name__)


def _boolean(text: str) -> bool:
    if text.lower() not in ("true", "false"):
        raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
    return text.lower() == "true"


def _parse_args(argv: Sequence[str]) -> argparse.Namespace:
    from marl_uav.console.plugins import PLUGINS_HELP

    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.results.plots",
        description="Summary table and figures of a sweep (Hydra-style key=value or --key value).",
        epilog=PLUGINS_HELP,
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
    from marl_uav.console.plugins import load_plugins, take_plugins

    plugins, argv = take_plugins(sys.argv[1:] if argv is None else argv)
    args = _parse_args(argv)
    try:  # a sweep of an outside algorithm: its runs are rebuilt to draw them
        load_plugins(plugins)
    except ValueError as error:  # ConfigError: one line naming the module
        sys.exit(f"error: {error}")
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
