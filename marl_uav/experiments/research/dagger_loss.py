"""DAgger's two losses on the same planner labels: fresh students trained offline, then scored.

    python -m marl_uav.experiments.research.dagger_loss RUN_DIR [--steps 3000] [--episodes 8]
        [--seed 999]

Reads every label of a DAgger run (``RUN_DIR/labels``: the collection's and the shards'),
trains a fresh actor of the run's model with ``algorithm.loss=nll`` and one with ``mse``
(same seed, same minibatches drawn by index, batch 256, the run's other settings), and
scores each on ``--episodes`` deterministic episodes (``marl_uav.training.episodes.evaluate``). One
intra-op thread.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from marl_uav.policies.labeller import LABEL_ACTION, load_labels
from marl_uav.training.episodes import evaluate

BATCH = 256  # labels per gradient step of an offline student


def run_labels(run_dir: Path, keys: list) -> TensorDict:
    """Every label of a DAgger run directory, with the student's inputs."""
    parts = []
    for rdir in sorted((run_dir / "labels").glob("round_*")):
        if (rdir / "online").exists():
            parts.append(TensorDict.load_memmap(rdir / "online").to_tensordict())
        shards = load_labels(rdir / "labels")
        if shards.shape[0]:
            parts.append(shards)
    return torch.cat([p.select(*keys) for p in parts], 0)


def train_student(settings, data: TensorDict, steps: int, seed: int):
    """A fresh student of the run's model after ``steps`` minibatches of ``BATCH`` of ``data``'s
    labels (the seed decides its initialisation and its minibatches), and its last step's
    metrics."""
    from marl_uav.training.trainer import build_algorithm

    torch.manual_seed(seed)
    algo = build_algorithm(settings)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        metrics = algo.gradient_step(data[torch.randint(0, data.shape[0], (BATCH,), generator=gen)])
    return algo, metrics


def main(argv: list[str] | None = None) -> None:
    from marl_uav.training.factory import load_trained

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=999)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    trained, settings = load_trained(args.run_dir)
    data = run_labels(args.run_dir, [*trained.input_keys, LABEL_ACTION])
    print(
        f"# {data.shape[0]} labels of {args.run_dir}, {args.steps} steps of 256, "
        f"{args.episodes} episodes from seed {args.seed}"
    )
    print("| loss | action error (last step) | time-avg AoI | energy kJ | return | seconds |")
    print("|---|---|---|---|---|---|")
    for loss in ("nll", "mse"):
        settings.algorithm.loss = loss
        start = time.perf_counter()
        algo, metrics = train_student(settings, data, args.steps, seed=0)
        result = evaluate(algo, settings.scenario, episodes=args.episodes, seed=args.seed)
        print(
            f"| {loss} | {metrics['action_error']:.3f} | {result['time_avg_aoi']:.2f} | "
            f"{result['energy_kj']:.1f} | {result['return_mean']:.1f} | "
            f"{time.perf_counter() - start:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
