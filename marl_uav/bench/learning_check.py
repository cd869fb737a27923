"""The learning check: train for a wall-clock budget, then compare with the heuristics.

    python -m marl_uav.bench.learning_check [--minutes 29] [--seed 0] [--threads 1]
        [--episodes 32] [--eval-seed 999] [--scenario paper] [--run-dir DIR] [OVERRIDE ...]

Trains ``algorithm=sac_tla`` (or whatever the Hydra overrides pick) on the paper scenario
with ``trainer.max_wall_seconds`` set from ``--minutes``, then evaluates the final policy
and the ``static``, ``greedy`` and ``random`` heuristics on the same ``--episodes`` held-out
episodes (``--eval-seed``, not the training run's evaluation seed) and prints one table:
time-averaged AoI, energy, Q and coverage, each with its spread over episodes, and whether
the learner beats ``static`` and ``greedy`` on AoI at no more energy (``random`` is listed
for scale). The run directory keeps the usual outputs (``metrics.csv`` has the learning curve).
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import warnings
from pathlib import Path

import torch

from marl_uav.bench.train import compose
from marl_uav.evaluation import evaluate
from marl_uav.plots import load_policy, load_run
from marl_uav.training.trainer import train

HEURISTICS = ("static", "greedy", "random")
# What the learner must beat; random is in the table for scale (it flies cheaply and badly).
TARGETS = ("static", "greedy")
COLUMNS = ("time_avg_aoi", "energy_kj", "q_fraction", "coverage")


def check(
    overrides: list[str],
    minutes: float,
    run_dir: Path,
    episodes: int,
    eval_seed: int,
    scenario: str = "paper",
) -> dict[str, dict[str, float]]:
    """Train, then evaluate the learner and the heuristics on the same episodes."""
    cfg = compose(
        [
            f"scenario={scenario}",
            f"trainer.max_wall_seconds={minutes * 60:g}",
            "trainer.total_frames=100000000",
            *overrides,
        ]
    )
    train(cfg, run_dir)
    run = load_run(run_dir)
    policy, settings = load_policy(run)
    name = settings.algorithm.name
    results = {name: evaluate(policy, settings.scenario, episodes=episodes, seed=eval_seed)}
    results[name]["frames"] = run.final()["frames"]
    for heuristic in HEURISTICS:
        results[heuristic] = evaluate(
            heuristic, settings.scenario, episodes=episodes, seed=eval_seed
        )
    return results


def verdict(results: dict[str, dict[str, float]], learner: str) -> dict[str, bool]:
    """Per target heuristic: lower time-averaged AoI at no more energy than it."""
    mine = results[learner]
    return {
        h: mine["time_avg_aoi"] < results[h]["time_avg_aoi"]
        and mine["energy_kj"] <= results[h]["energy_kj"]
        for h in TARGETS
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=29.0, help="training wall budget")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="intra-op torch threads")
    parser.add_argument("--episodes", type=int, default=32, help="held-out episodes")
    parser.add_argument("--eval-seed", type=int, default=999)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--run-dir", type=Path, default=None, help="default: a temp dir")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. algorithm=sac")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    run_dir = args.run_dir or Path(tempfile.mkdtemp(prefix="learning_check_"))
    overrides = [
        f"seed={args.seed}", f"trainer.num_threads={args.threads}", "trainer.progress=false",
        "device=cpu", *args.overrides,
    ]  # fmt: skip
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
        print(f"{learner} beats {h} on AoI at no more energy: {'yes' if ok else 'no'}")
    (run_dir / "learning_check.json").write_text(
        json.dumps({"results": results, "beats": beats}, indent=2)
    )


if __name__ == "__main__":
    main()
