"""The planner's AoI and cost with and without the student as a proposal, on a few episodes.

    python -m marl_uav.experiments.research.proposal [--scenario paper] [--episodes 4] [--seed 999]
        [--settings 256x30x3 64x30x1] [--student CHECKPOINT] [--fresh] [--json PATH]

For each ``KxHxI`` setting: ``algorithm=mppi``'s planner (greedy proposal), and with
``--student`` (a DAgger checkpoint or run directory) the same planner with the student's
closed-loop sequence as one more candidate (``MPPIPlanner(proposal=...)``), plus the
student alone. ``--fresh`` also scores the planner that forgets its plan every slot, which is
what a label sees (``Labeller`` plans each state from scratch), with and without the student
(with it: the teacher of DAgger with ``algorithm.student_proposal=true``). All episodes of
a row run in one batch; ms/slot is wall time per slot of that batch divided by the episodes
(one intra-op thread unless ``--threads``). ``--json PATH`` also writes the rows (keys as
``mppi_256x30x3_fresh_student``), the command and the commit.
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
from marl_uav.experiments.research.sizes import planner_budget, positive_int
from marl_uav.policies.mppi import MPPIPlanner
from marl_uav.training.episodes import evaluate
from marl_uav.training.rundir import git_provenance

KEYS = ("time_avg_aoi", "energy_kj", "return_mean", "coverage")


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


def _row(label: str, policy: object, scenario: str, episodes: int, seed: int) -> dict[str, Any]:
    """One policy's scores on the episodes, printed as a table row."""
    start = time.perf_counter()
    result = evaluate(policy, scenario, episodes=episodes, seed=seed)
    ms = (time.perf_counter() - start) * 1000 / (episodes * make_scenario(scenario).episode_length)
    row = {"label": label, **{k: float(result[k]) for k in KEYS}, "ms_per_slot_env": ms}
    print(f"| {label} | {cells(row)} | {ms:.2f} |", flush=True)
    return row


def cells(row: dict[str, Any]) -> str:
    """A row's ``KEYS`` as table cells."""
    return (
        f"{row['time_avg_aoi']:.2f} | {row['energy_kj']:.1f} | {row['return_mean']:.1f} | "
        f"{row['coverage']:.3f}"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--episodes", type=positive_int, default=4)
    parser.add_argument("--seed", type=int, default=999)
    parser.add_argument(
        "--settings", nargs="+", type=planner_budget, default=[(256, 30, 3), (64, 30, 1)]
    )
    parser.add_argument("--student", default=None, help="a DAgger checkpoint or run directory")
    parser.add_argument("--fresh", action="store_true")
    parser.add_argument("--threads", type=positive_int, default=1)
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    provenance = git_provenance()  # the code that runs, not the checkout at the end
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
    print("| policy | time-avg AoI | energy kJ | return | coverage | ms/slot/env |")
    print("|---|---|---|---|---|---|")
    rows: dict[str, dict[str, Any]] = {}

    def score(key: str, label: str, policy: object) -> None:
        rows[key] = _row(label, policy, args.scenario, args.episodes, args.seed)

    score("greedy", "greedy", "greedy")
    if student is not None:
        score("student", "student alone", student)
    for k, h, i in args.settings:
        text = f"{k}x{h}x{i}"

        def planner(proposal: object = None, k: int = k, h: int = h, i: int = i) -> MPPIPlanner:
            return MPPIPlanner(scenario, samples=k, horizon=h, iterations=i, proposal=proposal)

        key = f"mppi_{text}"
        score(key, f"mppi {text}", planner())
        if args.fresh:
            score(f"{key}_fresh", f"mppi {text}, fresh each slot", FreshPlanner(planner()))
        if student is not None:
            score(f"{key}_student", f"mppi {text} + student proposal", planner(student))
            if args.fresh:
                # The teacher of DAgger with algorithm.student_proposal=true.
                label = f"mppi {text}, fresh each slot + student proposal"
                score(f"{key}_fresh_student", label, FreshPlanner(planner(student)))
    if args.json is not None:
        given = " ".join(sys.argv[1:] if argv is None else argv)
        command = f"python -m marl_uav.experiments.research.proposal {given}"
        _write(args, rows, {"command": command, **provenance})


def _write(
    args: argparse.Namespace, rows: dict[str, dict[str, Any]], provenance: dict[str, Any]
) -> None:
    """The rows as JSON, under ``source``: ``provenance`` (the command and the commit), the
    episodes, the threads, the student and the machine."""
    document = {
        "source": {
            **provenance,
            "episodes": f"{args.scenario}, {args.episodes} episodes from seed {args.seed}",
            "threads": args.threads,
            # ms/slot depends on what else runs: the machine's cores and load when written.
            "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}",
            "student": args.student,
        },
        "rows": rows,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(document, indent=2) + "\n")
    print(f"[proposal] wrote {args.json}")


if __name__ == "__main__":
    main()
