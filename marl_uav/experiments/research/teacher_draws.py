"""DAgger's teacher against the mean of its draws: what a student that fits the teacher's mean
action at every state could score.

    python -m marl_uav.experiments.research.teacher_draws --student CHECKPOINT
        [--settings 256x30x3] [--draws 4] [--episodes 8] [--seed 999] [--json PATH]

The teacher of DAgger with ``algorithm.student_proposal=true`` is the planner that plans each
state afresh with the student's closed-loop sequence as a candidate (``research.proposal``'s
``fresh ... + student proposal`` row). Its plan depends on its noise draw: at one state,
planners of other noise seeds choose other actions. A student trained on its labels by
regression learns (at best) the mean over draws, which need not be as good as one draw
where the good actions are several. Here ``--draws`` teachers of noise seeds ``0..N-1`` plan
every state of the same episodes; the rows are the student alone, and the episodes driven
by the first draw (the teacher as labels see it) and by the mean of all draws, each with
the draws' spread: the root mean square, over states and UAVs, of the distance of a draw's
action to their mean (in action units, ``[-1, 1]^2``; its square compares with
``metrics.csv``'s ``action_error``, the squared distance of the student's action to a
label). One intra-op thread unless ``--threads``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import torch

from marl_uav.core import make_scenario
from marl_uav.core.config import ScenarioConfig
from marl_uav.experiments.research.proposal import KEYS, FreshPlanner, cells
from marl_uav.experiments.research.sizes import planner_budget, positive_int
from marl_uav.policies.mppi import MPPIPlanner
from marl_uav.training.episodes import evaluate
from marl_uav.training.rundir import git_provenance


class TeacherDraws:
    """``draws`` fresh planners of noise seeds ``0..draws-1`` with the same proposal; acts by
    the first (``mean=False``) or the mean of all, and keeps the draws' spread per call."""

    def __init__(
        self,
        scenario: ScenarioConfig,
        budget: tuple[int, int, int],
        proposal: object,
        draws: int,
        mean: bool,
    ) -> None:
        k, h, i = budget
        self.teachers = [
            FreshPlanner(
                MPPIPlanner(scenario, samples=k, horizon=h, iterations=i, proposal=proposal, seed=s)
            )
            for s in range(draws)
        ]
        self.mean = mean
        self.squared: list[float] = []  # per call: mean over envs and UAVs of |a - mean|^2

    def reset(self, mask: torch.Tensor | None = None) -> None:
        for teacher in self.teachers:
            teacher.reset(mask)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        actions = torch.stack([teacher(obs) for teacher in self.teachers])  # (N, B, U, 2)
        centre = actions.mean(0)
        self.squared.append(float((actions - centre).pow(2).sum(-1).mean()))
        return centre if self.mean else actions[0]

    def spread(self) -> float:
        """Root mean square distance of a draw's action to the draws' mean."""
        return (sum(self.squared) / len(self.squared)) ** 0.5


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--student", required=True, help="a DAgger checkpoint or run directory")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument(
        "--settings", type=planner_budget, default=(256, 30, 3), help="the teacher's KxHxI"
    )
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--episodes", type=positive_int, default=8)
    parser.add_argument("--seed", type=int, default=999)
    parser.add_argument("--threads", type=positive_int, default=1)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.draws < 2:
        parser.error(f"--draws must be >= 2, got {args.draws}")
    torch.set_num_threads(args.threads)
    provenance = git_provenance()  # the code that runs, not the checkout at the end
    from marl_uav.training.factory import load_trained

    student = load_trained(args.student)[0].evaluation_policy(deterministic=True)
    scenario = make_scenario(args.scenario)
    print(f"# {args.scenario}, {args.episodes} episodes from seed {args.seed}, {args.draws} draws")
    print("| teacher | time-avg AoI | energy kJ | return | coverage | spread | s |")
    print("|---|---|---|---|---|---|---|")
    alone = evaluate(student, args.scenario, episodes=args.episodes, seed=args.seed)
    rows: dict[str, dict[str, Any]] = {"student": {k: float(alone[k]) for k in KEYS}}
    print(f"| student alone | {cells(rows['student'])} | | |")
    for key, mean in (("one_draw", False), (f"mean_of_{args.draws}", True)):
        policy = TeacherDraws(scenario, args.settings, student, args.draws, mean)
        start = time.perf_counter()
        result = evaluate(policy, args.scenario, episodes=args.episodes, seed=args.seed)
        seconds = time.perf_counter() - start
        rows[key] = {**{k: float(result[k]) for k in KEYS}, "spread": policy.spread()}
        row = rows[key]
        print(f"| {key} | {cells(row)} | {row['spread']:.3f} | {seconds:.0f} |", flush=True)
    out = {
        "source": {
            "command": "python -m marl_uav.experiments.research.teacher_draws "
            + " ".join(sys.argv[1:] if argv is None else argv),
            **provenance,
            "episodes": f"{args.scenario}, {args.episodes} episodes from seed {args.seed}",
            "teacher": "{}x{}x{}, fresh each slot, the student's proposal".format(*args.settings),
            "draws": args.draws,
            "student": args.student,
            "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}",
        },
        "rows": rows,
    }
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(f"[teacher_draws] wrote {args.json}")
    return out


if __name__ == "__main__":
    main()
