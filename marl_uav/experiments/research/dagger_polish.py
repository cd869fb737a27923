"""A finished DAgger student trained on: more updates on every label of its run, with the
learning rate decayed to zero (cosine), scored before and after.

    python -m marl_uav.experiments.research.dagger_polish RUN_DIR [RUN_DIR ...]
        [--updates 6000] [--episodes 64] [--seed 999] [--last-rounds N] [--json PATH]

What it tells apart: a student whose minibatch loss sits on a plateau at DAgger's constant
learning rate may be short of the fit its network can reach on the labels it has (then the
decayed updates lower the loss and the AoI), or limited by the states it visits and what one
network can fit of the teacher (then the loss falls and the AoI barely moves). The minibatches
are drawn as the run's rounds draw them (each size in proportion to its labels); the run
directory is only read (its rounds are linked into a scratch folder, where the label storages
are rebuilt). Scores: ``--episodes`` deterministic episodes from ``--seed`` at the scenario's
own size with ``resample_sns=false`` (the paper layout for a ``paper_resample`` run), as the
runner's paper rows. One intra-op thread.

``--last-rounds N`` trains on the labels of the run's last ``N`` rounds only. With the
student as the teacher's proposal (``algorithm.student_proposal=true``) a round's teacher is
the planner with that round's student: the early rounds' labels come from a weaker teacher
than the last ones, and fitting every round fits a mixture of teachers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

from marl_uav.training.rundir import git_provenance

SCORES = ("time_avg_aoi", "energy_kj", "return_mean")
LOSS_WINDOW = 500  # updates averaged for the loss before and after


def cosine_lr(lr: float, step: int, steps: int) -> float:
    """``lr`` at ``step`` of ``steps`` on a half cosine from ``lr`` to 0."""
    return lr * 0.5 * (1.0 + math.cos(math.pi * step / steps))


def polish(
    run_dir: Path, updates: int, episodes: int, seed: int, last_rounds: int | None = None
) -> dict[str, Any]:
    """Score ``run_dir``'s student, train it ``updates`` more steps (on the labels of its
    ``last_rounds`` rounds, or all), score it again."""
    from marl_uav.algorithms.dagger import DAgger
    from marl_uav.training.checkpoint import load_source
    from marl_uav.training.factory import evaluate_policy, load_trained

    state, _ = load_source(run_dir)
    if state["config"]["algorithm"].get("name") != "dagger":
        raise ValueError(f"{run_dir} is not a DAgger run (algorithm.name is not 'dagger')")
    with tempfile.TemporaryDirectory(prefix="dagger_polish_") as scratch:
        rounds = sorted((run_dir / "labels").glob("round_*"))
        for rdir in rounds[-last_rounds:] if last_rounds else rounds:
            (Path(scratch) / rdir.name).symlink_to(rdir.resolve(), target_is_directory=True)
        config = {**state["config"]}
        config["algorithm"] = {**config["algorithm"], "label_dir": scratch}
        algo, settings = load_trained({**state, "config": config}, compile=False)
        assert isinstance(algo, DAgger)
        paper = dataclasses.replace(
            settings, scenario=dataclasses.replace(settings.scenario, resample_sns=False)
        )

        def score() -> dict[str, float]:
            result = evaluate_policy(algo, paper, episodes, seed)
            return {k: float(result[k]) for k in SCORES}

        before = score()
        algo._dataset()  # every round's labels, one storage per size
        lr = algo.cfg.lr
        losses, start = [], time.perf_counter()
        for step, sample in enumerate(algo._minibatches(updates)):
            for group in algo.optimizer.param_groups:
                group["lr"] = cosine_lr(lr, step, updates)
            losses.append(algo.gradient_step(sample)["loss_bc"])
        seconds = time.perf_counter() - start
        after = score()
    window = min(LOSS_WINDOW, updates)
    return {
        "labels": algo.label_count(),
        "rounds": min(last_rounds or len(rounds), len(rounds)),
        "lr": lr,
        "before": before,
        "after": after,
        "loss_first": sum(losses[:window]) / window,
        "loss_last": sum(losses[-window:]) / window,
        "seconds": seconds,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", type=Path, nargs="+")
    parser.add_argument("--updates", type=int, default=6000)
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=999)
    parser.add_argument("--last-rounds", type=int, default=None, help="only these last rounds")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.updates < 1 or args.episodes < 1:
        parser.error(
            f"--updates and --episodes must be >= 1, got {args.updates} and {args.episodes}"
        )
    if args.last_rounds is not None and args.last_rounds < 1:
        parser.error(f"--last-rounds must be >= 1, got {args.last_rounds}")
    torch.set_num_threads(1)
    out: dict[str, Any] = {
        "source": {
            "command": f"python -m marl_uav.experiments.research.dagger_polish RUN_DIR "
            f"--updates {args.updates} --episodes {args.episodes} --seed {args.seed}"
            + (f" --last-rounds {args.last_rounds}" if args.last_rounds else ""),
            **git_provenance(),
            "schedule": "cosine from the run's algorithm.lr to 0; minibatches as its rounds",
        },
        "runs": {},
    }
    print("| run | AoI before | after | return before | after | loss first | last | s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for run_dir in args.run_dirs:
        row = polish(run_dir, args.updates, args.episodes, args.seed, args.last_rounds)
        out["runs"][run_dir.name] = row
        b, a = row["before"], row["after"]
        print(
            f"| {run_dir.name} | {b['time_avg_aoi']:.3f} | {a['time_avg_aoi']:.3f} | "
            f"{b['return_mean']:.2f} | {a['return_mean']:.2f} | {row['loss_first']:.3f} | "
            f"{row['loss_last']:.3f} | {row['seconds']:.0f} |",
            flush=True,
        )
        if args.json is not None:  # after each run: a long list loses nothing on a kill
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
