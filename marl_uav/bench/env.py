"""Environment throughput: PettingZoo steps/s against native batched env-steps/s, in one run.

    python -m marl_uav.bench.env [--scenario paper] [--seconds 5] [--num-envs 1 64 1024 4096]

Each configuration runs in its own subprocess, so its peak resident memory (``ru_maxrss``)
is its own. Random actions; environments that finish are reset as training would.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import time
import warnings

import numpy as np
import torch


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_pettingzoo(scenario: str, seconds: float) -> dict[str, float]:
    """Steps/s of the ParallelEnv with random actions (one environment)."""
    from marl_uav.envs import parallel_env

    env = parallel_env(scenario)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    n_agents = len(env.possible_agents)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(100):
            joint = rng.uniform(-1.0, 1.0, (n_agents, 2)).astype(np.float32)
            env.step(dict(zip(env.possible_agents, joint, strict=True)))
            if not env.agents:
                env.reset()
        steps += 100
    elapsed = time.perf_counter() - start
    return {"steps_per_s": steps / elapsed, "env_steps_per_s": steps / elapsed}


def bench_native(scenario: str, num_envs: int, seconds: float, device: str) -> dict[str, float]:
    """Env-steps/s of the native TorchRL env (``step_and_maybe_reset``, random actions)."""
    from marl_uav.envs import make_torchrl_env
    from marl_uav.envs.keys import ACTION

    env = make_torchrl_env(scenario, num_envs=num_envs, device=device, seed=0)
    td = env.reset()
    shape = env.full_action_spec[ACTION].shape
    gen = torch.Generator(device=device).manual_seed(0)

    def one_step(td):
        td.set(ACTION, torch.rand(shape, generator=gen, device=device) * 2 - 1)
        _, td = env.step_and_maybe_reset(td)
        return td

    for _ in range(5):
        td = one_step(td)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(10):
            td = one_step(td)
        steps += 10
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    elapsed = time.perf_counter() - start
    return {"steps_per_s": steps / elapsed, "env_steps_per_s": steps * num_envs / elapsed}


def _child(args: argparse.Namespace) -> None:
    warnings.filterwarnings("ignore")
    if args.child == "pettingzoo":
        out = bench_pettingzoo(args.scenario, args.seconds)
    else:
        out = bench_native(args.scenario, int(args.child), args.seconds, args.device)
    out["peak_rss_mb"] = _peak_rss_mb()
    print(json.dumps(out))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:
        _child(args)
        return

    def run(child: str) -> dict[str, float]:
        cmd = [sys.executable, "-m", "marl_uav.bench.env", "--child", child]
        cmd += ["--scenario", args.scenario, "--seconds", str(args.seconds)]
        cmd += ["--device", args.device]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        return json.loads(out.strip().splitlines()[-1])

    print(f"# marl_uav.bench.env  scenario={args.scenario}  device={args.device}")
    print(
        f"# {platform.processor() or platform.machine()}, {torch.get_num_threads()} threads, "
        f"torch {torch.__version__}"
    )
    pz = run("pettingzoo")
    print("| path | num_envs | env-steps/s | x PettingZoo | peak RSS (MB) |")
    print("|---|---:|---:|---:|---:|")
    print(f"| pettingzoo | 1 | {pz['env_steps_per_s']:,.0f} | 1.0 | {pz['peak_rss_mb']:,.0f} |")
    for n in args.num_envs:
        r = run(str(n))
        ratio = r["env_steps_per_s"] / pz["env_steps_per_s"]
        print(
            f"| native | {n} | {r['env_steps_per_s']:,.0f} | {ratio:,.1f} | "
            f"{r['peak_rss_mb']:,.0f} |"
        )


if __name__ == "__main__":
    main()
