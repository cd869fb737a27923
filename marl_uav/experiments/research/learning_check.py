"""The learning check: train for a wall-clock budget, then compare with the heuristics.

    python -m marl_uav.experiments.research.learning_check [--minutes 29] [--seed 0] [--threads 1]
        [--episodes 256] [--eval-seed 999] [--scenario paper] [--run-dir DIR] [OVERRIDE ...]

Trains ``algorithm=sac_tla`` (or whatever the Hydra overrides pick) on the paper scenario
with ``trainer.max_wall_seconds`` set from ``--minutes``, then evaluates the final policy
and the ``static``, ``greedy`` and ``random`` heuristics on the same ``--episodes`` held-out
episodes (``--eval-seed``, not the training run's evaluation seed) and prints one table:
time-averaged AoI, energy, Q and coverage, each with its spread over episodes, and whether
the learner beats ``static`` and ``greedy`` on AoI at no more energy (``random`` is listed
for scale), with the AoI gap's paired standard error (every method runs the same episodes).
The run directory keeps the usual outputs (``metrics.csv`` has the learning curve).

The committed runs' learning curves (``docs/results/learning_check/curves.png``) are
``marl_uav.results.plots.plot_checks``, redrawn with every figure by
``python -m marl_uav.results.plots results=docs/results``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from marl_uav.core.config import ScenarioConfig
from marl_uav.policies import HEURISTICS
from marl_uav.training.config import compose_config
from marl_uav.training.episodes import (
    evaluation_policy,
    make_evaluation_env,
    run_episodes,
    summarize,
)
from marl_uav.training.factory import load_trained
from marl_uav.training.metrics import headline
from marl_uav.training.trainer import train

# What the learner must beat; random is in the table for scale (it flies cheaply and badly).
TARGETS = ("static", "greedy")
# The headline metrics of the table (marl_uav.training.metrics) but the reward, which is
# the learner's objective rather than a task measure.
COLUMNS = tuple(m for m in headline() if m != "return_mean")
# Each episode's time-averaged AoI, for the paired comparison.
PER_EPISODE = "time_avg_aoi_per_episode"


def check(
    overrides: list[str],
    minutes: float,
    run_dir: Path,
    episodes: int,
    eval_seed: int,
    scenario: str = "paper",
) -> dict[str, dict[str, float]]:
    """Train, then evaluate the learner and the heuristics on the same episodes."""
    cfg = compose_config(
        [
            f"scenario={scenario}",
            f"trainer.max_wall_seconds={minutes * 60:g}",
            "trainer.total_frames=100000000",
            *overrides,
        ]
    )
    train(cfg, run_dir)
    algorithm, settings = load_trained(run_dir)
    name = settings.algorithm.name
    results = {name: evaluate_episodes(algorithm, settings.scenario, episodes, eval_seed)}
    # the frames of the run's last evaluation row (as marl_uav.results.runs.Run.final reads)
    results[name]["frames"] = float(pd.read_csv(run_dir / "metrics.csv")["frames"].iloc[-1])
    for heuristic in HEURISTICS:
        results[heuristic] = evaluate_episodes(heuristic, settings.scenario, episodes, eval_seed)
    return results


def evaluate_episodes(
    policy: Any, scenario: ScenarioConfig, episodes: int, seed: int
) -> dict[str, Any]:
    """``marl_uav.training.episodes.evaluate``'s metrics, plus each episode's AoI
    (``PER_EPISODE``)."""
    resolved = evaluation_policy(policy, scenario, seed)
    stats = run_episodes(resolved, make_evaluation_env(resolved, scenario, episodes, seed))
    return {**summarize(stats), PER_EPISODE: stats.time_avg_aoi.tolist()}


def verdict(results: dict[str, dict[str, float]], learner: str) -> dict[str, bool]:
    """Per target heuristic: lower time-averaged AoI at no more energy than it."""
    mine = results[learner]
    return {
        h: mine["time_avg_aoi"] < results[h]["time_avg_aoi"]
        and mine["energy_kj"] <= results[h]["energy_kj"]
        for h in TARGETS
    }


def aoi_gap(results: dict[str, dict[str, Any]], learner: str, other: str) -> tuple[float, float]:
    """``other``'s AoI minus the learner's, and that difference's paired standard error.

    Both ran the same episodes (the same starts), so the error is that of the per-episode
    differences, ``std(diff) / sqrt(n)``: what the two share (a hard start is hard for
    both) cancels, which the unpaired ``sqrt((s_a^2 + s_b^2) / n)`` would count twice.
    """
    a, b = results[learner], results[other]
    gap = b["time_avg_aoi"] - a["time_avg_aoi"]
    diff = np.asarray(b[PER_EPISODE]) - np.asarray(a[PER_EPISODE])
    se = float(diff.std(ddof=1)) / math.sqrt(diff.size) if diff.size > 1 else math.nan
    return gap, se


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=29.0, help="training wall budget")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="intra-op torch threads")
    # greedy's AoI spreads by ~3 slots over episodes (its split depends on where the UAVs
    # start): 256 episodes put its standard error near 0.2, 32 left it at ~0.6.
    parser.add_argument("--episodes", type=int, default=256, help="held-out episodes")
    parser.add_argument("--eval-seed", type=int, default=999)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--run-dir", type=Path, default=None, help="default: a temp dir")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. algorithm=sac")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    run_dir = args.run_dir or Path(tempfile.mkdtemp(prefix="learning_check_"))
    overrides = [
        f"seed={args.seed}",
        f"trainer.num_threads={args.threads}",
        "trainer.progress=false",
        "device=cpu",
        *args.overrides,
    ]
    results = check(overrides, args.minutes, run_dir, args.episodes, args.eval_seed, args.scenario)
    learner = next(iter(results))
    print(
        f"machine: {platform.processor() or platform.machine()}, torch {torch.__version__}, "
        f"{args.threads} thread(s); budget {args.minutes:g} min; seed {args.seed}; "
        f"{args.episodes} held-out episodes (seed {args.eval_seed}); run dir {run_dir}"
    )
    print(f"{learner} reached {results[learner]['frames']:,.0f} frames")
    print(f"{'method':<10}" + "".join(f"{c:>22}" for c in COLUMNS))
    for name, m in results.items():
        cells = "".join(
            f"{m[c]:>13.3f} +- {m[c + '_std']:<6.3f}" if c + "_std" in m else f"{m[c]:>22.3f}"
            for c in COLUMNS
        )
        print(f"{name:<10}{cells}")
    beats = verdict(results, learner)
    for h, ok in beats.items():
        gap, se = aoi_gap(results, learner, h)
        print(
            f"{learner} beats {h} on AoI at no more energy: {'yes' if ok else 'no'} "
            f"(AoI {gap:+.2f} +- {se:.2f} s.e. in its favour, "
            f"energy {results[h]['energy_kj'] - results[learner]['energy_kj']:+.1f} kJ)"
        )
    (run_dir / "learning_check.json").write_text(
        json.dumps({"results": results, "beats": beats}, indent=2)
    )


if __name__ == "__main__":
    main()
