"""On-policy training throughput: today's PPO settings against MAPPO's and IPPO's large batches.

    python -m marl_uav.bench.onpolicy [--threads 1,2] [--batches 3] [--json PATH]

For each setting and thread count: training env-frames/s end to end (collection, GAE and
the update of each collected batch, after one warm-up batch that pays any compilation),
the share of the time in each part, the FLOPs of one batch's update (counted with
``torch.utils.flop_counter``'s registry on one eager gradient step, times the steps a
batch makes) and their rate against this machine's dense float32 matmul rate (measured in
the same run with the same threads). ``--json`` writes
``{"<setting>": {"<threads>": {"train_fps", "collect_share", "gae_share", "update_share",
"update_gflops_per_s", "peak_fraction", ...}}, "matmul_gflops": {"<threads>": ...}}``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from pathlib import Path
from typing import Any

import torch
from torchrl.collectors import Collector

from marl_uav.bench.throughput import FlopCount, matmul_gflops
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.trainer import build_algorithm, make_train_env

# name -> overrides; "ppo" is today's tuned PPO (16 envs x 100 slots, 20 epochs of 400).
SETTINGS: dict[str, list[str]] = {
    "ppo": ["algorithm=ppo"],
    "mappo": ["algorithm=mappo"],
    "ippo": ["algorithm=ippo"],
    "mappo_set": ["algorithm=mappo", "model.obs_encoder=set"],
}


def measure(overrides: list[str], batches: int) -> dict[str, Any]:
    """Times ``batches`` collected batches (after a warm-up one) of the setting."""
    settings = validate_config(compose_config(overrides))
    settings.trainer.progress = False
    env = make_train_env(settings)
    env.set_seed(0)
    algo = build_algorithm(settings, env)
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=settings.trainer.frames_per_batch,
        total_frames=-1,
        auto_register_policy_transforms=False,
    )
    it = iter(collector)
    collect = gae = update = 0.0
    frames = steps = 0
    for i in range(batches + 1):
        start = time.perf_counter()
        batch = next(it)
        collected = time.perf_counter()
        samples = algo.samples(batch)
        first = next(samples)  # GAE, value normalisation, flattening: then the first minibatch
        prepared = time.perf_counter()
        n = 0
        for sample in (first, *samples):
            metrics = algo._gradient_step(sample)
            n += 1
        float(metrics["loss_objective"])  # the last step has run
        done = time.perf_counter()
        if i == 0:  # warm-up: the compilation, first-touch allocations
            continue
        collect += collected - start
        gae += prepared - collected
        update += done - prepared
        frames += batch.numel()
        steps += n
    collector.shutdown()
    with FlopCount() as counter:  # the same arithmetic as compiled; counted eagerly
        step = getattr(algo._update_step, "_torchdynamo_orig_callable", algo._update_step)
        step(first.to(algo.device), True)
    total = collect + gae + update
    step_gflop = counter.flops / 1e9
    return {
        "train_fps": frames / total,
        "collect_fps": frames / collect,
        "collect_share": collect / total,
        "gae_share": gae / total,
        "update_share": update / total,
        "steps_per_batch": steps / batches,
        "update_ms_per_step": 1e3 * update / steps,
        "gflop_per_step": step_gflop,
        "update_gflops_per_s": step_gflop * steps / update,
        "frames_per_batch": settings.trainer.frames_per_batch,
        "num_envs": settings.env.num_envs,
        "ppo_epochs": settings.algorithm.ppo_epochs,
        "minibatch_size": settings.algorithm.minibatch_size,
        "compiled": bool(settings.algorithm.compile),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", default=",".join(SETTINGS), help="of " + ", ".join(SETTINGS))
    parser.add_argument("--threads", default="1,2", help="thread counts, e.g. 1,2")
    parser.add_argument("--batches", type=int, default=3, help="timed batches per setting")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--override", action="append", default=[], help="extra overrides")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    names = args.settings.split(",")
    unknown = [n for n in names if n not in SETTINGS]
    if unknown:
        parser.error(f"unknown --settings {unknown}; allowed: {list(SETTINGS)}")
    warnings.filterwarnings("ignore")
    results: dict[str, Any] = {"matmul_gflops": {}}
    print(f"# marl_uav.bench.onpolicy  scenario={args.scenario}  {args.batches} timed batches")
    print(f"# {platform.processor() or platform.machine()}, torch {torch.__version__}")
    print(
        "| setting | threads | envs x slots | epochs x minibatch | train frames/s "
        "| collection | GAE | update | update GFLOP/s | of matmul rate |"
    )
    print("|---|---:|---|---|---:|---:|---:|---:|---:|---:|")
    for threads in (int(t) for t in args.threads.split(",")):
        torch.set_num_threads(threads)
        peak = results["matmul_gflops"][str(threads)] = matmul_gflops()
        for name in names:
            overrides = [*SETTINGS[name], f"scenario={args.scenario}", "device=cpu", *args.override]
            r = measure(overrides, args.batches)
            r["peak_fraction"] = r["update_gflops_per_s"] / peak
            results.setdefault(name, {})[str(threads)] = r
            slots = r["frames_per_batch"] // r["num_envs"]
            print(
                f"| {name} | {threads} | {r['num_envs']:,} x {slots} | "
                f"{r['ppo_epochs']} x {r['minibatch_size']:,} | {r['train_fps']:,.0f} | "
                f"{100 * r['collect_share']:.0f} % | {100 * r['gae_share']:.0f} % | "
                f"{100 * r['update_share']:.0f} % | {r['update_gflops_per_s']:.1f} | "
                f"{100 * r['peak_fraction']:.0f} % |",
                flush=True,
            )
    print(
        "matmul rate (dense float32, 1024 x 1024): "
        + ", ".join(
            f"{v:.0f} GFLOP/s on {k} thread(s)" for k, v in results["matmul_gflops"].items()
        )
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
