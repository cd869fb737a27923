"""Training throughput and the physical limit: what an update costs and how close to the
machine's matmul rate it runs, in one run.

    python -m marl_uav.bench.train [--batch-size 64] [--threads 1] [--json PATH]

For SAC-TLA, SAC, TQC and TD3 (eager and with ``algorithm.compile=true``; ``--algorithms``
also takes ``sac_tla_set``, SAC-TLA with ``model.obs_encoder=set``): the FLOPs of
one gradient step (counted with ``torch.utils.flop_counter``'s registry), its time, the
achieved GFLOP/s and their fraction of this machine's dense float32 matmul rate (measured
in the same run with the same threads), collection frames/s, and end-to-end training
frames/s at the algorithm's ``utd_ratio``. Then the replay buffer's bytes per
agent-transition. ``--json`` writes ``{"sac_tla": {"update_ms", "gflops",
"peak_fraction", ...}, "sac": ..., "tqc": ..., "td3": ..., "eager": {the same},
"matmul_gflops": ...}`` (the top level: compiled, as the standard budget trains).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
import warnings
from pathlib import Path
from typing import Any

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import flop_registry
from torchrl.collectors import Collector

from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.trainer import build_algorithm, make_train_env

ALGORITHMS = ("sac", "sac_tla", "tqc", "td3")  # SAC first: the others are x SAC
# Rows that are an algorithm plus model settings (--algorithms sac,sac_tla,sac_tla_set).
VARIANTS = {"sac_tla_set": ["algorithm=sac_tla", "model.obs_encoder=set"]}


class FlopCount(TorchDispatchMode):
    """Sums ``torch.utils.flop_counter``'s per-op counts over every aten op dispatched.

    ``FlopCounterMode`` itself trips over TensorDict modules in its module tracker; the
    registry's formulas are what it sums anyway.
    """

    def __init__(self) -> None:
        super().__init__()
        self.flops = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        formula = flop_registry.get(func._overloadpacket)
        if formula is not None:
            self.flops += formula(*args, **kwargs, out_val=out)
        return out


def matmul_gflops(size: int = 1024, seconds: float = 2.0) -> float:
    """This machine's dense float32 matmul rate at the current thread count (best of 3)."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    for _ in range(3):
        a @ b
    best = 0.0
    for _ in range(3):
        start, n = time.perf_counter(), 0
        while time.perf_counter() - start < seconds / 3:
            a @ b
            n += 1
        best = max(best, 2 * size**3 * n / (time.perf_counter() - start) / 1e9)
    return best


def measure(overrides: list[str], seconds: float) -> dict[str, Any]:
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
    collector.shutdown()
    warm = time.perf_counter()
    for _ in range(4):  # pays a compilation (both of TD3's graphs)
        algo.gradient_step(algo.buffer.sample())
    warmup_s = time.perf_counter() - warm
    # Time the step itself on pre-drawn samples, in blocks; the median block is robust to
    # a neighbour's burst on a shared machine. Sampling is timed apart.
    blocks = []
    deadline = time.perf_counter() + seconds / 2
    while time.perf_counter() < deadline or len(blocks) < 3:
        samples = [algo.buffer.sample() for _ in range(10)]
        start = time.perf_counter()
        for sample in samples:
            algo.gradient_step(sample)
        blocks.append((time.perf_counter() - start) / len(samples))
    update_s = statistics.median(blocks)
    start = time.perf_counter()
    for _ in range(20):
        algo.buffer.sample()
    sample_s = (time.perf_counter() - start) / 20
    with FlopCount() as counter:  # the same arithmetic as compiled; counted eagerly
        step = getattr(algo._update_step, "_torchdynamo_orig_callable", algo._update_step)
        step(algo.buffer.sample().to(algo.device), True)
    # End to end: collecting one frame costs 1/collect_fps, plus utd_ratio updates.
    train_fps = 1.0 / (1.0 / collect_fps + settings.algorithm.utd_ratio * (update_s + sample_s))
    return {
        "update_ms": 1e3 * update_s,
        "sample_ms": 1e3 * sample_s,
        "gflops": counter.flops / 1e9,
        "achieved_gflops_per_s": counter.flops / 1e9 / update_s,
        "warmup_s": warmup_s,
        "collect_fps": collect_fps,
        "train_fps": train_fps,
        "bytes_per_agent_transition": algo.buffer.bytes_per_frame() / settings.scenario.n_uav,
        "batch": settings.algorithm.batch_size,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--algorithms", default=",".join(ALGORITHMS))
    parser.add_argument("--modes", default="eager,compiled", help="eager, compiled or both")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    torch.set_num_threads(args.threads)
    common = [
        f"scenario={args.scenario}", f"algorithm.batch_size={args.batch_size}",
        f"env.num_envs={args.num_envs}", f"device={args.device}",
    ]  # fmt: skip
    peak = matmul_gflops()
    print(f"# marl_uav.bench.train  scenario={args.scenario}  batch={args.batch_size} env frames")
    print(f"# {platform.processor() or platform.machine()}, {args.threads} threads, torch "
          f"{torch.__version__}; dense float32 matmul: {peak:.0f} GFLOP/s")  # fmt: skip
    print("| algorithm | mode | update (ms) | x SAC | GFLOP/update | GFLOP/s | of matmul rate "
          "| compile (s) | train frames/s |")  # fmt: skip
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    results: dict[str, Any] = {"eager": {}}
    rows = []
    for mode in args.modes.split(","):
        out = results["eager"] if mode == "eager" else results
        for name in args.algorithms.split(","):
            compiled = f"algorithm.compile={mode == 'compiled'}"
            chosen = VARIANTS.get(name, [f"algorithm={name}"])
            r = out[name] = measure([*chosen, compiled, *common], args.seconds)
            r["peak_fraction"] = r["achieved_gflops_per_s"] / peak
            rows.append(r)
            ratio = r["update_ms"] / out["sac"]["update_ms"] if "sac" in out else float("nan")
            print(f"| {name} | {mode} | {r['update_ms']:.1f} | {ratio:.2f} | {r['gflops']:.3f} | "
                  f"{r['achieved_gflops_per_s']:.1f} | {100 * r['peak_fraction']:.1f} % | "
                  f"{r['warmup_s']:.0f} | {r['train_fps']:,.0f} |", flush=True)  # fmt: skip
    results.update(matmul_gflops=peak, threads=args.threads, batch=args.batch_size)
    per = rows[0]["bytes_per_agent_transition"]
    print(f"\nreplay buffer: {per:,.0f} bytes per agent-transition (windows rebuilt at sampling); "
          f"1,000,000 agent-transitions = {per * 1e6 / 2**30:.2f} GiB")  # fmt: skip
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
