"""Training throughput of SAC-TLA against SAC, in one run, plus replay-buffer memory.

    python -m marl_uav.bench.train [--scenario paper] [--batch-size 256] [--seconds 20]

For each algorithm: collection frames/s (policy + env), gradient steps/s at the same batch
size, and end-to-end training frames/s at the algorithm's ``utd_ratio``. Then the replay
buffer's bytes per agent-transition and what 1,000,000 agent-transitions take.
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import torch
from torchrl.collectors import Collector

from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.trainer import build_algorithm, make_train_env

CASES = {
    "sac": ["algorithm=sac"],
    "sac_tla (shared encoder)": ["algorithm=sac_tla"],
    # Warm-up (one collection, two updates) pays the compilation before the timing.
    "sac_tla (shared, compiled)": ["algorithm=sac_tla", "model.compile=true"],
    "sac_tla (separate encoders)": ["algorithm=sac_tla", "model.shared_encoder=false"],
}


def measure(overrides: list[str], seconds: float) -> dict[str, float]:
    settings = validate_config(compose_config(overrides))
    env = make_train_env(settings)
    env.set_seed(0)
    algo = build_algorithm(settings, env)
    frames_per_batch = 100 * settings.env.num_envs
    collector = Collector(
        env, algo.policy, frames_per_batch=frames_per_batch, total_frames=-1,
        auto_register_policy_transforms=False,
    )  # fmt: skip
    it = iter(collector)
    algo.buffer.extend(next(it))  # warm-up and a filled buffer
    start, frames = time.perf_counter(), 0
    while time.perf_counter() - start < seconds / 4:
        batch = next(it)
        algo.buffer.extend(batch)
        frames += batch.numel()
    collect_fps = frames / (time.perf_counter() - start)
    for _ in range(2):
        algo.gradient_step(algo.buffer.sample())
    start, steps = time.perf_counter(), 0
    while time.perf_counter() - start < seconds / 2:
        algo.gradient_step(algo.buffer.sample())
        steps += 1
    update_s = (time.perf_counter() - start) / steps
    collector.shutdown()
    # End to end: collecting one frame costs 1/collect_fps, plus utd_ratio updates.
    train_fps = 1.0 / (1.0 / collect_fps + settings.algorithm.utd_ratio * update_s)
    bytes_per_agent = algo.buffer.bytes_per_frame() / settings.scenario.n_uav
    return {
        "collect_fps": collect_fps,
        "updates_per_s": 1.0 / update_s,
        "update_ms": 1e3 * update_s,
        "train_fps": train_fps,
        "bytes_per_agent_transition": bytes_per_agent,
        "batch": settings.algorithm.batch_size,
        "n_uav": settings.scenario.n_uav,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    common = [
        f"scenario={args.scenario}", f"algorithm.batch_size={args.batch_size}",
        f"env.num_envs={args.num_envs}", f"device={args.device}",
    ]  # fmt: skip
    print(f"# marl_uav.bench.train  scenario={args.scenario}  batch={args.batch_size} env frames")
    print(f"# {platform.machine()}, {torch.get_num_threads()} threads, torch {torch.__version__}")
    print("| algorithm | collect frames/s | updates/s | update (ms) | x SAC | train frames/s |")
    print("|---|---:|---:|---:|---:|---:|")
    results = {}
    for name, overrides in CASES.items():
        r = results[name] = measure(overrides + common, args.seconds)
        ratio = r["update_ms"] / results["sac"]["update_ms"]
        print(f"| {name} | {r['collect_fps']:,.0f} | {r['updates_per_s']:.1f} | "
              f"{r['update_ms']:.1f} | {ratio:.2f} | {r['train_fps']:,.0f} |")  # fmt: skip
    r = results["sac_tla (shared encoder)"]
    per = r["bytes_per_agent_transition"]
    print(f"\nreplay buffer: {per:,.0f} bytes per agent-transition (windows rebuilt at sampling); "
          f"1,000,000 agent-transitions = {per * 1e6 / 2**30:.2f} GiB")  # fmt: skip


if __name__ == "__main__":
    main()
