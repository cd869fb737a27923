"""Update throughput of every algorithm at one batch size, in one run.

    python -m marl_uav.bench.algorithms [--scenario paper] [--batch-size 256] [--steps 50]
                                        [--device auto] [--only sac td3 ...]

For each algorithm with its default model (plus SAC-TLA with a shared and with separate
encoders) it times gradient steps and prints a markdown table: gradient steps/s and
samples/s (env frames, each holding every UAV; agent transitions are that times
``n_uav``). Off-policy algorithms: a step is ``buffer.sample()`` (with the observation
windows rebuilt) plus one optimiser step, on a buffer filled with random-action frames.
PPO: ``update(batch)`` on one on-policy batch of ``8 * batch_size`` frames, i.e. GAE once
and ``ppo_epochs`` x 8 minibatch steps of ``batch_size`` frames.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import torch

from marl_uav.training.config import compose_config, resolve_device, validate_config
from marl_uav.training.trainer import build_algorithm, make_train_env

# (label, overrides); every run adds the scenario, device and batch size.
CONFIGS: list[tuple[str, list[str]]] = [
    ("sac", ["algorithm=sac"]),
    ("td3", ["algorithm=td3"]),
    ("tqc", ["algorithm=tqc"]),
    ("ppo", ["algorithm=ppo"]),
    ("masac", ["algorithm=masac"]),
    ("sac_tla (shared encoder)", ["algorithm=sac_tla"]),
    ("sac_tla (separate encoders)", ["algorithm=sac_tla", "model.shared_encoder=false"]),
]
PPO_MINIBATCHES = 8
PPO_EPOCHS = 4


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _collect(env, policy, frames: int, random_actions: bool):
    from torchrl.collectors import Collector
    from torchrl.envs.utils import ExplorationType

    collector = Collector(
        env,
        policy,
        frames_per_batch=frames,
        total_frames=frames,
        init_random_frames=frames if random_actions else 0,
        exploration_type=ExplorationType.RANDOM,
        auto_register_policy_transforms=False,
    )
    batch = next(iter(collector))
    collector.shutdown()
    return batch


def bench_one(overrides: list[str], batch_size: int, steps: int, device: str) -> dict[str, float]:
    """Gradient steps/s and samples/s of one algorithm (see the module docstring)."""
    name = overrides[0].split("=")[1]
    size = (
        f"algorithm.minibatch_size={batch_size}"
        if name == "ppo"
        else (f"algorithm.batch_size={batch_size}")
    )
    settings = validate_config(compose_config([*overrides, f"device={device}", size]))
    env = make_train_env(settings)
    env.set_seed(0)
    algo = build_algorithm(settings, env)
    params = sum(p.numel() for p in algo.optimizer.param_groups[0]["params"])
    num_envs = settings.env.num_envs
    if algo.capabilities.on_policy:
        frames = PPO_MINIBATCHES * batch_size
        batch = _collect(env, algo.policy, -(-frames // num_envs) * num_envs, False)
        algo.cfg.ppo_epochs = 1
        algo.update(batch.clone())  # warm-up
        algo.cfg.ppo_epochs = PPO_EPOCHS
        _sync(device)
        start, before = time.perf_counter(), algo.updates
        algo.update(batch)
        _sync(device)
        elapsed, done = time.perf_counter() - start, algo.updates - before
        samples = done * batch_size  # the last minibatch may be smaller: counted as full
    else:
        for _ in range(2):
            algo.buffer.extend(_collect(env, algo.policy, 100 * num_envs, True))
        for _ in range(5):  # warm-up
            algo.gradient_step(algo.buffer.sample())
        _sync(device)
        start = time.perf_counter()
        for _ in range(steps):
            algo.gradient_step(algo.buffer.sample())
        _sync(device)
        elapsed, done = time.perf_counter() - start, steps
        samples = steps * batch_size
    return {
        "steps_per_s": done / elapsed,
        "samples_per_s": samples / elapsed,
        "agent_transitions_per_s": samples * settings.scenario.n_uav / elapsed,
        "params": params,
        "encoder": settings.model.encoder,
        "window": settings.model.window,
    }


def machine_info(device: str) -> str:
    import torchrl

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    info = f"{cpu}, {os.cpu_count()} CPUs, {torch.get_num_threads()} torch threads"
    if device.startswith("cuda"):
        info += f", {torch.cuda.get_device_name(device)}"
    return info + f"; torch {torch.__version__}, torchrl {torchrl.__version__}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--device", default="auto")
    parser.add_argument("--only", nargs="+", default=None, help="labels to run (prefix match)")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    device = resolve_device(args.device)
    torch.manual_seed(0)
    configs = [
        (label, overrides)
        for label, overrides in CONFIGS
        if args.only is None or any(label.startswith(o) for o in args.only)
    ]
    print(
        f"# marl_uav.bench.algorithms  scenario={args.scenario}  batch_size={args.batch_size} "
        f"frames  device={device}"
    )
    print(f"# {machine_info(device)}")
    print(
        "| algorithm | model | parameters | gradient steps/s | samples/s (frames) "
        "| agent transitions/s |"
    )
    print("|---|---|---:|---:|---:|---:|")
    for label, overrides in configs:
        r = bench_one(
            [*overrides, f"scenario={args.scenario}"], args.batch_size, args.steps, device
        )
        model = r["encoder"] + (f" (window {r['window']})" if r["window"] > 1 else "")
        print(
            f"| {label} | {model} | {r['params']:,} | {r['steps_per_s']:,.1f} "
            f"| {r['samples_per_s']:,.0f} | {r['agent_transitions_per_s']:,.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
