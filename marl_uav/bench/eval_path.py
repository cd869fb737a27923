"""Evaluation on the training env stack against the raw-simulator path it replaced, in one run.

    python -m marl_uav.bench.eval_path [--scenario paper] [--episodes 64] [--repeats 5]
        [--methods greedy,sac_tla] [--threads 1]

``new``: ``marl_uav.training.episodes.run_episodes`` on the evaluation env (the env the
method trains on, ``env.rollout``, the learner's TorchRL module as trained). ``old``: the
loop it replaced, kept here as the reference: ``policy(simulator.observations())`` on a bare
``Simulator`` with the learner behind ``LearnedPolicy`` (its own window) and the metrics
from each slot's ``SlotResult``. Both run the same episodes (one batched env of
``--episodes``); the bench checks that their summaries agree and prints, per method, the
median seconds of each over ``--repeats`` alternating runs and the ratio new / old (below 1:
the env path is faster). A learner is a fresh, untrained build of its config: the cost of a
step does not depend on the weights. Then the env path's fixed cost, layer by layer, with
a zero action (``stack_costs``).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
import warnings
from collections.abc import Callable
from typing import Any

import torch
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv

from marl_uav.core.config import make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.envs.keys import ACTION, EPISODE_REWARD, REWARD
from marl_uav.envs.torchrl_env import NativeUAVEnv
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.episodes import (
    EpisodeStats,
    evaluation_policy,
    make_evaluation_env,
    run_episodes,
    summarize,
)
from marl_uav.training.trainer import build_algorithm


@torch.no_grad()
def old_run_episodes(policy: Any, simulator: Simulator) -> EpisodeStats:
    """The raw-simulator loop of ``run_episodes`` before it stepped the training env."""
    c = simulator.config
    steps = c.episode_length
    simulator.reset()
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(torch.ones(simulator.num_envs, dtype=torch.bool, device=simulator.device))
    trajectory = [simulator.uav_pos.clone()]
    slots = []
    for _ in range(steps):
        slots.append(simulator.step(policy(simulator.observations())))
        trajectory.append(simulator.uav_pos.clone())

    def stack(name: str) -> torch.Tensor:
        return torch.stack([getattr(s, name) for s in slots], 1)

    return EpisodeStats(
        rewards=stack("reward"),
        energy=stack("energy").sum(1),
        aoi=stack("aoi_mean"),
        q=stack("q_fraction"),
        coverage=stack("served").sum(1).to(torch.float32) / (c.n_sn * steps),
        rate_bs=stack("rate_bs"),
        speed=stack("speed"),
        collisions=stack("collision").sum(1),
        out_of_bounds=stack("out_of_bounds").sum(1),
        trajectories=torch.stack(trajectory, 1),
    )


def time_method(name: str, scenario: str, episodes: int, repeats: int, seed: int) -> dict[str, Any]:
    """Median seconds of the old and the new path for one method, and their ratio."""
    settings = validate_config(
        compose_config([f"algorithm={name}", f"scenario={scenario}", "device=cpu"])
    )
    algo = build_algorithm(settings)
    cfg = settings.scenario
    old_times, new_times = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        old = summarize(
            old_run_episodes(algo.evaluation_policy(), Simulator(cfg, episodes, seed=seed))
        )
        old_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        policy = evaluation_policy(algo, cfg)
        new = summarize(run_episodes(policy, make_evaluation_env(policy, cfg, episodes, seed)))
        new_times.append(time.perf_counter() - start)
    differ = [k for k in old if not math.isclose(old[k], new[k], rel_tol=1e-5, abs_tol=1e-6)]
    if differ:
        raise AssertionError(f"{name}: the paths disagree on {differ}")
    old_s, new_s = statistics.median(old_times), statistics.median(new_times)
    return {"method": name, "old_s": old_s, "new_s": new_s, "ratio": new_s / old_s}


def stack_costs(scenario: str, episodes: int, repeats: int, seed: int) -> dict[str, float]:
    """Milliseconds per slot of stepping ``episodes`` environments with a zero action (no
    policy cost), layer by layer: the bare simulator, the native TorchRL env under
    ``env.rollout``, then with ``StepCounter``, then with ``RewardSum`` as well (the
    evaluation env of a model without a window)."""
    cfg = make_scenario(scenario)
    steps = cfg.episode_length
    zeros = torch.zeros(episodes, cfg.n_uav, 2)

    def act(td: Any) -> Any:
        return td.set(ACTION, zeros)

    def simulator() -> None:
        sim = Simulator(cfg, episodes, seed=seed)
        for _ in range(steps):
            sim.step(zeros)
            sim.observations()

    def rolled(*transforms: Any) -> Callable[[], None]:
        env = NativeUAVEnv(cfg, episodes, seed=seed)
        env = TransformedEnv(env, Compose(*transforms)) if transforms else env
        return lambda: env.rollout(steps, act, break_when_any_done=False, trust_policy=True)

    layers = {
        "simulator": simulator,
        "native env": rolled(),
        "+ StepCounter": rolled(StepCounter()),
        "+ RewardSum": rolled(
            StepCounter(), RewardSum(in_keys=[REWARD], out_keys=[EPISODE_REWARD])
        ),
    }
    times: dict[str, list[float]] = {name: [] for name in layers}
    for _ in range(repeats):  # alternating, so a change of load touches every layer
        for name, run in layers.items():
            start = time.perf_counter()
            run()
            times[name].append((time.perf_counter() - start) * 1e3 / steps)
    return {name: statistics.median(t) for name, t in times.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--methods", default="greedy,sac_tla")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=999)
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    torch.set_num_threads(args.threads)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"# {args.scenario}, {args.episodes} episodes in one batched env, median of "
        f"{args.repeats}; {platform.processor() or platform.machine()}, torch "
        f"{torch.__version__}, {args.threads} thread(s), load average {load:.1f}"
    )
    print("| method | old path (s) | env path (s) | env / old |")
    print("|---|---|---|---|")
    for name in args.methods.split(","):
        row = time_method(name, args.scenario, args.episodes, args.repeats, args.seed)
        print(f"| {name} | {row['old_s']:.3f} | {row['new_s']:.3f} | {row['ratio']:.2f} |")
    print("\nWhere the env path's fixed cost is (zero action, ms per slot):\n")
    print("| stack | ms / slot |")
    print("|---|---|")
    for name, ms in stack_costs(args.scenario, args.episodes, args.repeats, args.seed).items():
        print(f"| {name} | {ms:.2f} |")


if __name__ == "__main__":
    main()
