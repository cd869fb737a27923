"""What one decision costs: milliseconds per slot of each reported row's policy, on one env.

    python -m marl_uav.experiments.decision_cost [ROW ...] [--slots 50] [--planner-slots 5]
        [--repeats 3] [--json docs/results/bench/decision_cost.json]
    python -m marl_uav.experiments.decision_cost --freeze-ab chain_dagger --repeats 5

Each row of the experiment records (``marl_uav.experiments.records``) is built from its
overrides (the weights do not change the cost: a fresh network of the row's architecture),
then run under the evaluation's deterministic policy on one environment of its scenario, one
intra-op thread. Its decision cost is the wall time of the policy's calls (observation in,
action out; the env's own step is not counted) per slot, the median over ``--repeats``. The
planner plans over copies of the simulator every slot, so it runs ``--planner-slots``. The
leaderboard's ``ms_per_slot`` column reads the JSON. The ratios of one run are what compare:
the machine's load moves every number (the JSON records it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from marl_uav.experiments.record_sets import records_by_name
from marl_uav.experiments.records import RECORDS, Record

DEFAULT_JSON = Path("docs/results/bench/decision_cost.json")


def _settings(record: Record):
    from marl_uav.training.config import compose_config, validate_config

    # A fine-tune's student run is not needed to time its network (fresh weights cost the
    # same), nor the student as its demonstrations' proposal (training only).
    skipped = ("algorithm.init_actor=", "algorithm.teacher_proposal=")
    overrides = [
        o
        for o in record.stage_overrides(Path("runs"), record.seeds[0])
        if not o.startswith(skipped)
    ]
    return validate_config(compose_config([*overrides, "device=cpu"]))


class Timed:
    """The policy module, timed: the seconds its calls took (what the rollout waits for)."""

    def __init__(self, module) -> None:
        self.module, self.seconds = module, 0.0

    def __call__(self, tensordict):
        start = time.perf_counter()
        out = self.module(tensordict)
        self.seconds += time.perf_counter() - start
        return out


def ms_per_slot(policy, scenario, slots: int) -> float:
    """Milliseconds per slot of ``policy``'s calls (an ``EvaluationPolicy``) on one env of
    ``scenario`` over ``slots`` slots (the env's own step not counted)."""
    from marl_uav.models.set_encoder import frozen_weights
    from marl_uav.training.episodes import make_evaluation_env, run_episodes

    timed = Timed(policy.module)
    env = make_evaluation_env(policy, scenario, 1, seed=999, device="cpu")
    with frozen_weights(policy.module):  # as a rollout of the module itself does
        run_episodes(dataclasses.replace(policy, module=timed), env, max_steps=slots)
    return timed.seconds / slots * 1000


def decision_ms(record: Record, slots: int, repeats: int) -> float:
    """Median ms per slot that ``record``'s policy takes to act on one env."""
    from marl_uav.training.episodes import evaluation_policy
    from marl_uav.training.trainer import build_algorithm, make_train_env

    settings = _settings(record)
    algo = build_algorithm(settings, make_train_env(settings, num_envs=1))
    policy = evaluation_policy(algo, settings.scenario)
    ms_per_slot(policy, settings.scenario, 2)  # first calls: allocation, lazy modules
    return statistics.median(ms_per_slot(policy, settings.scenario, slots) for _ in range(repeats))


def freeze_ab(record: Record, slots: int, repeats: int) -> dict[str, float]:
    """``record``'s ms per slot with the rollout's ``frozen_weights`` (``on``) and with it
    replaced by a null context (``off``), alternating ``repeats`` times in this process."""
    import contextlib

    from marl_uav.models import set_encoder
    from marl_uav.training import episodes
    from marl_uav.training.trainer import build_algorithm, make_train_env

    settings = _settings(record)
    algo = build_algorithm(settings, make_train_env(settings, num_envs=1))
    policy = episodes.evaluation_policy(algo, settings.scenario)
    ms_per_slot(policy, settings.scenario, 2)
    real, times = set_encoder.frozen_weights, {"off": [], "on": []}
    try:
        for _ in range(repeats):
            for mode in times:
                # both names: the rollout's, and the one ms_per_slot imports when called
                fold = real if mode == "on" else (lambda _module: contextlib.nullcontext())
                episodes.frozen_weights = set_encoder.frozen_weights = fold
                times[mode].append(ms_per_slot(policy, settings.scenario, slots))
    finally:
        episodes.frozen_weights = set_encoder.frozen_weights = real
    out = {mode: round(statistics.median(t), 3) for mode, t in times.items()}
    return {**out, "x": round(out["off"] / out["on"], 2)}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m marl_uav.experiments.decision_cost")
    parser.add_argument("rows", nargs="*", help="rows (default: every record)")
    parser.add_argument("--slots", type=int, default=50)
    parser.add_argument("--planner-slots", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=DEFAULT_JSON)
    parser.add_argument(
        "--freeze-ab", metavar="ROW", help="only print ROW's ms with and without frozen_weights"
    )
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    table = records_by_name()
    if args.freeze_ab:
        ab = freeze_ab(table[args.freeze_ab], args.slots, args.repeats)
        print(json.dumps({**ab, "load_average": [round(x, 2) for x in os.getloadavg()]}))
        return 0
    rows = [table[name] for name in args.rows] if args.rows else list(RECORDS)
    out = json.loads(args.json.read_text()) if args.json.exists() else {}
    costs = out.get("ms_per_slot", {})
    for record in rows:
        slots = args.planner_slots if record.kind == "planner" else args.slots
        try:
            costs[record.name] = round(decision_ms(record, slots, args.repeats), 3)
        except FileNotFoundError as missing:  # a planner's proposal not exported yet
            print(f"{record.name:<28} skipped: {missing}", flush=True)
            continue
        print(f"{record.name:<28} {costs[record.name]:>10.3f} ms/slot", flush=True)
    out = {
        "command": " ".join(["python -m marl_uav.experiments.decision_cost", *(argv or [])]),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "threads": 1,
        "envs": 1,
        "ms_per_slot": dict(sorted(costs.items())),
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
