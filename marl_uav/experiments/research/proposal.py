"""The planner's AoI and cost with and without the student as a proposal, on a few episodes.

    python -m marl_uav.experiments.research.proposal [--scenario paper] [--episodes 4] [--seed 999]
        [--settings 256x30x3 64x30x1] [--student CHECKPOINT] [--fresh]

For each ``KxHxI`` setting: ``algorithm=mppi``'s planner (greedy proposal), and with
``--student`` (a DAgger checkpoint or run directory) the same planner with the student's
closed-loop sequence as one more candidate (``MPPIPlanner(proposal=...)``), plus the
student alone. ``--fresh`` also scores the planner that forgets its plan every slot, which is
what a label sees (``Labeller`` plans each state from scratch). All episodes of a row run
in one batch; ms/slot is wall time per slot of that batch divided by the episodes (one
intra-op thread unless ``--threads``).
"""

from __future__ import annotations

import argparse
import time

import torch

from marl_uav.core import make_scenario
from marl_uav.policies.mppi import MPPIPlanner
from marl_uav.training.episodes import evaluate


class FreshPlanner:
    """``MPPIPlanner`` that forgets its last plan after every slot (what labels see)."""

    def __init__(self, planner: MPPIPlanner) -> None:
        self.planner = planner

    def reset(self, mask: torch.Tensor | None = None) -> None:
        self.planner.reset(mask)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        action = self.planner(obs)
        # Forget the plan but keep the slot count (reset would restart it).
        self.planner._previous = None
        return action


def _row(name: str, policy: object, scenario: str, episodes: int, seed: int) -> str:
    start = time.perf_counter()
    result = evaluate(policy, scenario, episodes=episodes, seed=seed)
    ms = (time.perf_counter() - start) * 1000 / (episodes * make_scenario(scenario).episode_length)
    return (
        f"| {name} | {result['time_avg_aoi']:.2f} | {result['energy_kj']:.1f} | "
        f"{result['return_mean']:.1f} | {ms:.2f} |"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=999)
    parser.add_argument("--settings", nargs="+", default=["256x30x3", "64x30x1"])
    parser.add_argument("--student", default=None, help="a DAgger checkpoint or run directory")
    parser.add_argument("--fresh", action="store_true")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    scenario = make_scenario(args.scenario)

    student = None
    if args.student is not None:
        from marl_uav.training.factory import load_trained

        algo = load_trained(args.student)[0]
        student = algo.evaluation_policy(deterministic=True)
    print(
        f"# {args.scenario}, {args.episodes} episodes from seed {args.seed}, "
        f"{args.threads} thread(s)"
    )
    print("| policy | time-avg AoI | energy kJ | return | ms/slot/env |")
    print("|---|---|---|---|---|")
    print(_row("greedy", "greedy", args.scenario, args.episodes, args.seed), flush=True)
    if student is not None:
        print(_row("student alone", student, args.scenario, args.episodes, args.seed), flush=True)
    for text in args.settings:
        k, h, i = (int(v) for v in text.lower().split("x"))

        def planner(proposal: object = None, k: int = k, h: int = h, i: int = i) -> MPPIPlanner:
            return MPPIPlanner(scenario, samples=k, horizon=h, iterations=i, proposal=proposal)

        print(_row(f"mppi {text}", planner(), args.scenario, args.episodes, args.seed), flush=True)
        if args.fresh:
            row = _row(
                f"mppi {text}, fresh each slot",
                FreshPlanner(planner()),
                args.scenario,
                args.episodes,
                args.seed,
            )
            print(row, flush=True)
        if student is not None:
            row = _row(
                f"mppi {text} + student proposal",
                planner(student),
                args.scenario,
                args.episodes,
                args.seed,
            )
            print(row, flush=True)


if __name__ == "__main__":
    main()
