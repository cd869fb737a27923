"""Training throughput and the physical limit: what an update costs and how close to the
machine's matmul rate it runs, in one run.

    python -m marl_uav.bench.throughput [--batch-size 64] [--threads 1] [--json PATH]

For SAC-TLA, SAC, TQC and TD3 (eager and with ``algorithm.compile=true``; ``--algorithms``
also takes ``sac_tla_set``, SAC-TLA with ``model.obs_encoder=set``): the FLOPs of
one gradient step (counted with ``torch.utils.flop_counter``'s registry), its time, the
achieved GFLOP/s and their fraction of this machine's dense float32 matmul rate (measured
in the same run with the same threads), collection frames/s, and end-to-end training
frames/s at the algorithm's ``utd_ratio``; and the same step's matmuls replayed alone at
their own shapes, the ceiling of this model at this batch (small matmuls run below the
1024 x 1024 rate). Then the replay buffer's bytes per agent-transition. ``--json`` writes
``{"sac_tla": {"update_ms", "gflops", "peak_fraction", "gemm_ms", "gemm_peak_fraction",
...}, "sac": ..., "tqc": ..., "td3": ..., "eager": {the same}, "matmul_gflops": ...}`` (the
top level: compiled, as the standard budget trains). ``--repeats N`` measures the algorithms
N times in turn and adds ``"repeats": {mode: {"update_ms": {name: [...]}, "x_FIRST": {name:
[each repeat's ratio to the first algorithm's update]}}}``; each row is its median repeat
(``--algorithms sac_tla,sac_tla_set --modes eager --repeats 3``: the set encoder's cost
against the flat one, side by side in one run).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
import warnings
from pathlib import Path
from typing import Any, NamedTuple

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_map, tree_map_only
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
    registry's formulas are what it sums anyway. Every counted op (the matmuls) is also
    recorded with its operands' shapes and strides, so ``replay_seconds`` can time the
    update's matmuls alone.
    """

    def __init__(self) -> None:
        super().__init__()
        self.flops = 0
        self.calls: list[tuple[Any, tuple, dict]] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        formula = flop_registry.get(func._overloadpacket)
        if formula is not None:
            self.flops += formula(*args, **kwargs, out_val=out)
            self.calls.append((func, _specs(args), _specs(kwargs)))
        return out


class _TensorSpec(NamedTuple):
    """The size, stride and dtype of a recorded operand."""

    size: tuple[int, ...]
    stride: tuple[int, ...]
    dtype: torch.dtype


def _specs(tree: Any) -> Any:
    """Tensors replaced by ``_TensorSpec``, the rest kept (the args of a recorded op)."""
    return tree_map_only(
        torch.Tensor, lambda t: _TensorSpec(tuple(t.size()), t.stride(), t.dtype), tree
    )


def replay_seconds(calls: list[tuple[Any, tuple, dict]], seconds: float = 1.0) -> float:
    """Time of one pass over ``calls`` (``FlopCount.calls``) on fresh operands of the same
    shapes, strides and dtypes, median of repeated passes: what the update's matmuls cost
    with every other op, and every kernel launch between them, taken away."""

    def make(spec: Any) -> Any:
        if isinstance(spec, _TensorSpec):
            # the same layout over random storage (an expanded operand has stride 0)
            span = 1 + sum((n - 1) * step for n, step in zip(spec.size, spec.stride, strict=True))
            storage = torch.empty(span if 0 not in spec.size else 0, dtype=spec.dtype)
            return storage.uniform_(-1, 1).as_strided(spec.size, spec.stride)
        return spec

    def is_spec(node: Any) -> bool:  # a leaf: a NamedTuple is a pytree node otherwise
        return isinstance(node, _TensorSpec)

    live = [
        (func, *(tree_map(make, tree, is_leaf=is_spec) for tree in (args, kwargs)))
        for func, args, kwargs in calls
    ]
    passes = []
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline or len(passes) < 5:
        start = time.perf_counter()
        for func, args, kwargs in live:
            func(*args, **kwargs)
        passes.append(time.perf_counter() - start)
    return statistics.median(passes)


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
        env,
        algo.policy,
        frames_per_batch=frames_per_batch,
        total_frames=-1,
        auto_register_policy_transforms=False,
    )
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
    gemm_s = replay_seconds(counter.calls, seconds / 8)
    # End to end: collecting one frame costs 1/collect_fps, plus utd_ratio updates.
    train_fps = 1.0 / (1.0 / collect_fps + settings.algorithm.utd_ratio * (update_s + sample_s))
    return {
        "update_ms": 1e3 * update_s,
        "sample_ms": 1e3 * sample_s,
        "gflops": counter.flops / 1e9,
        "achieved_gflops_per_s": counter.flops / 1e9 / update_s,
        # the update's matmuls alone, at their own shapes: the ceiling of this model and batch
        "gemm_ms": 1e3 * gemm_s,
        "gemm_gflops_per_s": counter.flops / 1e9 / gemm_s,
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
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="measure the algorithms this many times, in turn (a ratio between two of them "
        "from one run: a neighbour's load falls on both); each row is its median repeat",
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    warnings.filterwarnings("ignore")
    torch.set_num_threads(args.threads)
    common = [
        f"scenario={args.scenario}",
        f"algorithm.batch_size={args.batch_size}",
        f"env.num_envs={args.num_envs}",
        f"device={args.device}",
    ]
    peak = matmul_gflops()
    print(
        f"# marl_uav.bench.throughput  scenario={args.scenario}  batch={args.batch_size} env frames"
    )
    print(
        f"# {platform.processor() or platform.machine()}, {args.threads} threads, torch "
        f"{torch.__version__}; dense float32 matmul: {peak:.0f} GFLOP/s"
    )
    print(
        "| algorithm | mode | update (ms) | x SAC | GFLOP/update | GFLOP/s | of matmul rate "
        "| its matmuls alone (ms) | their rate, of matmul rate | compile (s) "
        "| train frames/s |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    results: dict[str, Any] = {"eager": {}}
    rows = []
    names = args.algorithms.split(",")
    for mode in args.modes.split(","):
        out = results["eager"] if mode == "eager" else results
        compiled = f"algorithm.compile={mode == 'compiled'}"
        runs: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
        for _ in range(args.repeats):  # in turn, so that slow spells fall on every row
            for name in names:
                chosen = VARIANTS.get(name, [f"algorithm={name}"])
                runs[name].append(measure([*chosen, compiled, *common], args.seconds))
        # each repeat's ratio to the first algorithm's update in the same repeat
        first = names[0]
        ratios = {
            name: [
                r["update_ms"] / f["update_ms"]
                for r, f in zip(runs[name], runs[first], strict=True)
            ]
            for name in names[1:]
        }
        if args.repeats > 1:
            results.setdefault("repeats", {})[mode] = {
                "update_ms": {name: [r["update_ms"] for r in runs[name]] for name in names},
                f"x_{first}": ratios,
            }
        for name in names:
            ordered = sorted(runs[name], key=lambda r: r["update_ms"])
            r = out[name] = ordered[(len(ordered) - 1) // 2]  # the median repeat (lower)
            r["peak_fraction"] = r["achieved_gflops_per_s"] / peak
            r["gemm_peak_fraction"] = r["gemm_gflops_per_s"] / peak
            rows.append(r)
            ratio = r["update_ms"] / out["sac"]["update_ms"] if "sac" in out else float("nan")
            print(
                f"| {name} | {mode} | {r['update_ms']:.1f} | {ratio:.2f} | {r['gflops']:.3f} | "
                f"{r['achieved_gflops_per_s']:.1f} | {100 * r['peak_fraction']:.1f} % | "
                f"{r['gemm_ms']:.1f} | {100 * r['gemm_peak_fraction']:.1f} % | "
                f"{r['warmup_s']:.0f} | {r['train_fps']:,.0f} |",
                flush=True,
            )
        for name, turns in ratios.items() if args.repeats > 1 else ():
            shown = ", ".join(f"{x:.2f}" for x in turns)
            print(f"{mode}: {name} / {first} update, repeat by repeat: {shown}")
    results.update(matmul_gflops=peak, threads=args.threads, batch=args.batch_size)
    per = rows[0]["bytes_per_agent_transition"]
    print(
        f"\nreplay buffer: {per:,.0f} bytes per agent-transition (windows rebuilt at sampling); "
        f"1,000,000 agent-transitions = {per * 1e6 / 2**30:.2f} GiB"
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
