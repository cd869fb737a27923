"""Labelled states/s of the batched labeller against the planner's per-state cost today.

    python -m marl_uav.bench.labeller [--scenario paper] [--states 128] [--chunks 1 16 64]
        [--settings 256x30x3 64x30x1] [--proposal CHECKPOINT] [--threads 1]

The states are those greedy visits in 8 episodes of the scenario (every slot of the
episode, so the horizon is cut near the end as in real labelling), shuffled with a fixed
seed. ``planner today`` is ``MPPIPlanner`` called on one state at a time, as
``algorithm=mppi`` plans one environment's slot; each ``chunk`` row is ``label_states`` with
that many states per planning call (one ``(chunk K)``-environment rollout per slot), shards
on disk included. ``--settings`` are ``KxHxI``: candidates, horizon, iterations. With
``--proposal`` (a DAgger checkpoint or run directory) the student's closed-loop sequence is
a candidate too (``MPPIPlanner``'s ``proposal``). One intra-op thread unless ``--threads``.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from marl_uav.core import make_scenario
from marl_uav.core.config import ScenarioConfig
from marl_uav.core.simulator import Simulator
from marl_uav.policies.heuristics import GreedyPolicy
from marl_uav.policies.labeller import (
    Labeller,
    PlannerSettings,
    label_states,
    snapshot_rows,
    state_of_rows,
)
from marl_uav.policies.mppi import MPPIPlanner


def greedy_states(scenario: ScenarioConfig, n: int, episodes: int = 8, seed: int = 0) -> TensorDict:
    """``n`` states greedy visits (every slot of ``episodes`` episodes, shuffled)."""
    sim = Simulator(scenario, episodes, seed=seed)
    sim.reset()
    greedy = GreedyPolicy(scenario)
    rows = []
    for _ in range(scenario.episode_length):
        rows.append(snapshot_rows(sim.snapshot()))
        sim.step(greedy(sim.observations()))
    rows = torch.cat(rows, 0)
    order = torch.randperm(rows.shape[0], generator=torch.Generator().manual_seed(seed))
    return rows[order[:n]]


def parse_settings(text: str) -> PlannerSettings:
    samples, horizon, iterations = (int(v) for v in text.lower().split("x"))
    # at most the default 16 elites, as algorithm=dagger's and the fine-tune's teachers
    elites = min(PlannerSettings.elites, samples)
    return PlannerSettings(samples=samples, horizon=horizon, iterations=iterations, elites=elites)


def planner_today(scenario: ScenarioConfig, rows: TensorDict, settings: PlannerSettings) -> float:
    """States/s of the planner on one state per call."""
    planner = MPPIPlanner(scenario, **vars(settings), num_threads=None)
    start = time.perf_counter()
    for i in range(rows.shape[0]):
        planner.reset()
        planner.plan(state_of_rows(rows[i : i + 1]))
    return rows.shape[0] / (time.perf_counter() - start)


def labeller_rate(
    scenario: ScenarioConfig,
    rows: TensorDict,
    settings: PlannerSettings,
    chunk: int,
    proposal: object = None,
) -> float:
    """States/s of ``label_states`` (shards written to a temporary directory)."""
    labeller = Labeller(scenario, settings, chunk=chunk, num_threads=None, proposal=proposal)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        label_states(rows, Path(tmp) / "labels", labeller)
        return rows.shape[0] / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--states", type=int, default=128)
    parser.add_argument("--chunks", type=int, nargs="+", default=[1, 16, 64])
    parser.add_argument("--settings", nargs="+", default=["256x30x3", "256x30x1", "64x30x1"])
    parser.add_argument("--proposal", default=None, help="a DAgger checkpoint or run directory")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--today-states", type=int, default=16, help="states for the B=1 row")
    args = parser.parse_args(argv)

    torch.set_num_threads(args.threads)
    scenario = make_scenario(args.scenario)
    rows = greedy_states(scenario, args.states)
    proposal = None
    if args.proposal is not None:
        from marl_uav.training.factory import load_trained

        proposal = load_trained(args.proposal)[0].evaluation_policy(deterministic=True)
    print(
        f"# {args.scenario}, {args.states} greedy-visited states, {args.threads} thread(s), "
        f"{platform.processor() or platform.machine()}, torch {torch.__version__}"
        + (f", student proposal {args.proposal}" if proposal is not None else "")
    )
    print(
        "| K x H x iterations | planner today (1 state/call) | "
        + " | ".join(f"labeller, chunk {c}" for c in args.chunks)
        + " |"
    )
    print("|---" * (2 + len(args.chunks)) + "|")
    for text in args.settings:
        settings = parse_settings(text)
        today = planner_today(scenario, rows[: args.today_states], settings)
        rates = [labeller_rate(scenario, rows, settings, c, proposal) for c in args.chunks]
        cells = " | ".join(f"{r:.1f}" for r in rates)
        print(f"| {text} | {today:.1f} | {cells} |", flush=True)
    print("(labelled states/s)")


if __name__ == "__main__":
    main()
