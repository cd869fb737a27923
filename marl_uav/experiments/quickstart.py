"""``python -m marl_uav.experiments.quickstart``: a short SAC-TLA run, evaluated against greedy.

The README's main job (``make run``) until training is fast enough for a full run:

1. trains SAC-TLA on the default (paper) scenario through ``marl_uav.training.trainer.train``
   with a small budget (by default 2000 env frames on one thread, capped at 4 minutes of
   training; README.md gives the time it took on the 2-core development machine);
2. evaluates the trained policy, the ``greedy`` heuristic and the best shipped policy export
   (the export whose row leads the leaderboard, ``docs/results/leaderboard.csv``) on the
   same deterministic episodes with ``marl_uav.evaluate`` and writes a GIF of the trained
   policy;
3. prints where the files are, a small table and where the leaderboard is.

Examples::

    python -m marl_uav.experiments.quickstart
    python -m marl_uav.experiments.quickstart --frames 20000 --max-train-seconds 1800
    python -m marl_uav.experiments.quickstart --scenario small env.num_envs=4 model.window=4

Everything after the options is a Hydra override of the training config (``conf/config.yaml``).
So few frames do not train a good policy: the greedy heuristic usually wins this table, and
the shipped export shows what the project's best learned policy reaches on those episodes.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_uav.training.metrics import headline

ALGORITHM = "sac_tla"
BASELINE = "greedy"
COLUMNS = headline()  # the metric table's headline metrics


def best_export(results: Path | None = None) -> tuple[str, dict[str, Any]] | None:
    """The shipped export whose row is highest on the leaderboard (by the paper layout's
    return), with that row; ``None`` when no export has a row."""
    import pandas as pd

    from marl_uav.experiments.records import EXPORTS, LEADERBOARD

    results = results or Path(__file__).resolve().parents[2] / "docs" / "results"
    if not (results / LEADERBOARD).exists():
        return None
    board = pd.read_csv(results / LEADERBOARD)
    for rank, row in board.iterrows():  # best first
        for name, (record, _seed) in EXPORTS.items():
            if record == row["name"] and (results / "policies" / f"{name}.pt").exists():
                return name, {**row.to_dict(), "rank": int(rank) + 1}
    return None


def budget_overrides(frames: int, num_envs: int, max_train_seconds: float | None) -> list[str]:
    """Trainer overrides for a run of about ``frames`` env frames over ``num_envs`` environments.

    Everything divides evenly, so TorchRL's collector has nothing to round (and nothing to
    warn about): the budget is a whole number of slots per environment (``frames`` rounded
    up to a multiple of ``num_envs``), a batch is the largest whole share of those slots up
    to 50 per environment and a quarter of the budget, the random warm-up is whole batches
    (the first quarter of the budget, at most 1000 frames), and there is an evaluation and a
    checkpoint after half of the batches and at the end.
    """
    if frames < 1 or num_envs < 1:
        raise ValueError(f"--frames and --num-envs must be >= 1, got {frames} and {num_envs}")
    slots = math.ceil(frames / num_envs)  # per environment
    cap = max(1, min(50, slots // 4))
    per_batch = num_envs * max(d for d in range(1, cap + 1) if slots % d == 0)
    total = num_envs * slots
    batches = total // per_batch
    half = per_batch * max(1, batches // 2)
    out = [
        f"env.num_envs={num_envs}",
        f"trainer.total_frames={total}",
        f"trainer.frames_per_batch={per_batch}",
        f"trainer.init_random_frames={per_batch * min(batches // 4, 1000 // per_batch)}",
        f"trainer.eval_every_frames={half}",
        f"trainer.checkpoint_every_frames={half}",
        "trainer.eval_episodes=4",
    ]
    if max_train_seconds is not None:
        out.append(f"trainer.max_wall_seconds={max_train_seconds}")
    return out


def format_table(results: dict[str, dict[str, Any]]) -> str:
    """A fixed-width table: one row per policy, the headline metrics as columns."""
    width = max(10, *(len(name) for name in results))
    header = f"{'policy':<{width}} {'frames':>7} " + " ".join(f"{c:>12}" for c in COLUMNS)
    lines = [header, "-" * len(header)]
    for name, result in results.items():
        cells = " ".join(f"{float(result[c]):>12.3f}" for c in COLUMNS)
        lines.append(f"{name:<{width}} {int(result['frames']):>7} {cells}")
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.experiments.quickstart",
        description="Short SAC-TLA training, then its evaluation against the greedy heuristic.",
    )
    parser.add_argument("--frames", type=int, default=2000, help="env frames to train on")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default outputs/quickstart/<date>_<time>)",
    )
    parser.add_argument("--scenario", default="paper", help="scenario preset (conf/scenario)")
    parser.add_argument("--num-envs", type=int, default=8, help="environments stepped together")
    parser.add_argument(
        "--max-train-seconds",
        type=float,
        default=240.0,
        help="stop training after this long (with a checkpoint); <= 0: no limit",
    )
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the evaluation episodes")
    parser.add_argument(
        "--gif-steps", type=int, default=None, help="slots in the GIF (default: whole episode)"
    )
    parser.add_argument("--device", default="auto", help="auto, cpu or cuda[:N]")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch intra-op threads (1: as fast for these small networks on a 2-core CPU, "
        "and not slowed 10x when the machine is busy)",
    )
    parser.add_argument(
        "overrides", nargs="*", help="Hydra overrides of the training config (key=value)"
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> dict[str, dict[str, Any]]:
    """Run the quickstart; returns the evaluation of the trained policy and the baseline."""
    from marl_uav.experiments.evaluate import run_evaluation
    from marl_uav.training.checkpoint import CHECKPOINT_DIR, LAST
    from marl_uav.training.config import compose_config
    from marl_uav.training.trainer import train

    args = parse_args(argv)
    out = args.out or Path("outputs/quickstart") / time.strftime("%Y-%m-%d_%H-%M-%S")
    out.mkdir(parents=True, exist_ok=True)
    # TorchRL 0.14 announces a v0.15 change on every collector; nothing to act on here.
    warnings.filterwarnings("ignore", message=".*auto_register_policy_transforms.*")
    limit = args.max_train_seconds if args.max_train_seconds > 0 else None
    scenario_overrides = [o for o in args.overrides if o.startswith("scenario.")]
    train_overrides = [
        f"scenario={args.scenario}",
        f"algorithm={ALGORITHM}",
        f"device={args.device}",
        f"trainer.num_threads={args.threads}",
        *budget_overrides(args.frames, args.num_envs, limit),
        *args.overrides,
    ]

    train_dir = out / "train"
    print(f"[quickstart] training {ALGORITHM} on '{args.scenario}' for {args.frames} frames")
    print(f"[quickstart] overrides: {' '.join(train_overrides)}")
    start = time.perf_counter()
    train(compose_config(train_overrides), train_dir)
    train_seconds = time.perf_counter() - start

    common = [f"episodes={args.episodes}", f"seed={args.seed}", f"device={args.device}"]
    runs = {
        ALGORITHM: [f"checkpoint={train_dir}", "gif=true", f"gif_steps={_null(args.gif_steps)}"],
        BASELINE: [
            f"algorithm={BASELINE}",
            f"scenario={args.scenario}",
            *scenario_overrides,
            "gif=false",
        ],
    }
    best = best_export()
    layout = None if best is None else _layout(best[0], args.scenario)
    if best is not None and layout is None:
        print(f"[quickstart] {best[0]} (the best shipped export) trained on another field: skipped")
        best = None
    if best is not None:
        runs[f"{best[0]} (shipped)"] = [f"policy={best[0]}", "gif=false", *layout]
    results: dict[str, dict[str, Any]] = {}
    for name, overrides in runs.items():
        print(f"[quickstart] evaluating {name} on {args.episodes} episodes")
        overrides = [*overrides, *common]
        results[name] = run_evaluation(
            compose_config(overrides, "evaluate"), out / f"eval_{name.split()[0]}", overrides
        )
    (out / "quickstart.json").write_text(json.dumps(results, indent=2))

    trained = results[ALGORITHM]
    print()
    print(f"[quickstart] trained for {train_seconds:.0f} s ({trained['frames']} frames)")
    print(format_table(results))
    print()
    print(f"  run directory     {train_dir}")
    print(f"  checkpoint        {train_dir / CHECKPOINT_DIR / LAST}")
    print(f"  training metrics  {train_dir / 'metrics.csv'}")
    for name in results:
        key = name.split()[0]
        print(f"  {key + ' eval':<17} {out / f'eval_{key}' / 'evaluation.json'}")
    print(f"  GIF               {trained['gif']}")
    print(f"  both              {out / 'quickstart.json'}")
    if trained["time_avg_aoi"] < results[BASELINE]["time_avg_aoi"]:
        print(f"[quickstart] {ALGORITHM} beats {BASELINE} on time-averaged AoI")
    else:
        print(
            f"[quickstart] {ALGORITHM} does not beat {BASELINE} on time-averaged AoI yet; "
            "train longer with --frames N --max-train-seconds S"
        )
    if best is not None:
        name, row = best
        print(
            f"[quickstart] the best shipped policy, {name} ({row['label']}), is row "
            f"{row['rank']} of docs/results/leaderboard.md: {row['paper_aoi']:.2f} AoI and "
            f"return {row['paper_return']:.1f} over {int(row['seeds'])} seeds on the paper "
            "layout's 64 held-out episodes (the table above: this policy's seed on yours)"
        )
    if not math.isfinite(trained["time_avg_aoi"]):
        raise RuntimeError("the trained policy's evaluation is not finite")
    return results


def _layout(export: str, scenario: str) -> list[str] | None:
    """The overrides that score ``export`` on the quickstart's scenario (an export trained
    across layouts on its fixed layout), or ``None`` when it trained on another field."""
    from marl_uav.training.checkpoint import load_policy_export

    trained = load_policy_export(export)["config"]["scenario"]
    same = trained.get("name") == scenario or (
        trained.get("resample_sns") and trained.get("name") == f"{scenario}_resample"
    )
    if not same:
        return None
    return ["scenario.resample_sns=false"] if trained.get("resample_sns") else []


def _null(value: int | None) -> str:
    return "null" if value is None else str(value)


if __name__ == "__main__":
    main()
