"""The MPPI planner's own transitions, in the replay buffer's format: demonstrations for
planner-guided fine-tuning (``marl_uav.algorithms.finetune``).

The planner acts closed-loop (its shifted last plan as the warm start, as
``algorithm=mppi`` runs) as a TorchRL policy (``PlannerPolicy``) on the training env, and
``env.rollout`` records whole episodes: one **shard** is one episode of each of ``num_envs``
environments, a ``(num_envs, T)`` TensorDict with the keys the off-policy buffer stores
(``OffPolicyAlgorithm.stored_keys``), so it goes into a ``WindowReplayBuffer`` as a
collected batch does.

Shards are tensordict memmap directories (``<dir>/shard_<i>``) written under a temporary
name and renamed, so a shard is whole or absent; shard ``i``'s episodes and planner noise
are seeded by ``i``. A killed collection goes on from the first missing shard and writes
what the uninterrupted one would have; ``demos.json`` refuses a directory collected with
other settings. The directory is data, never committed (by default inside the run
directory, under ``outputs/``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, StepCounter, TransformedEnv

from marl_uav.checks import ConfigError
from marl_uav.core.config import ScenarioConfig
from marl_uav.envs.keys import ACTION, OBSERVATION, STEP_COUNT, TRAJ_IDS
from marl_uav.policies.labeller import PlannerSettings, _atomic_dir
from marl_uav.policies.mppi import MPPIPlanner, state_from_observations

SHARD = "shard_{:05d}"
JOB = "demos.json"
# Shard i's episodes come from env seed ``seed + i * _SHARD_SEED_STRIDE``.
_SHARD_SEED_STRIDE = 10_007


class PlannerPolicy(TensorDictModuleBase):
    """The MPPI planner as a TorchRL policy: reads ``OBSERVATION`` and ``STEP_COUNT``, writes
    ``ACTION``. Closed loop: each environment's last plan, shifted, warm-starts its next one;
    an environment at step 0 (a new episode) forgets its plan.

    Args:
        planner: the planner (its own seeded noise generator).
        scenario: the scenario the observations describe.
    """

    def __init__(self, planner: MPPIPlanner, scenario: ScenarioConfig) -> None:
        super().__init__()
        self.planner = planner
        self.scenario = scenario
        self.in_keys = [OBSERVATION, STEP_COUNT]
        self.out_keys = [ACTION]

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get(OBSERVATION)
        t = td.get(STEP_COUNT).reshape(obs.shape[0])
        self.planner.reset(t == 0)
        plan = self.planner.plan(state_from_observations(obs, self.scenario, t))
        td.set(ACTION, plan.action.to(obs.dtype))
        return td


def demo_job(
    scenario: ScenarioConfig,
    settings: PlannerSettings,
    num_envs: int,
    seed: int,
    proposal_id: str | None = None,
) -> dict[str, Any]:
    """What decides a demonstration set's shards: a resumed collection must match it."""
    job = {
        "scenario": dataclasses.asdict(scenario),
        "planner": dataclasses.asdict(settings),
        "num_envs": num_envs,
        "seed": seed,
    }
    if proposal_id is not None:  # absent without one: older directories still match
        job["proposal"] = proposal_id
    return job


def shard_paths(directory: str | Path) -> list[Path]:
    """The whole shards in ``directory``, in order (temporary ones are not listed)."""
    return sorted(Path(directory).glob("shard_*"))


def collect_demonstrations(
    directory: str | Path,
    frames: int,
    scenario: ScenarioConfig,
    settings: PlannerSettings,
    keys: list[NestedKey],
    num_envs: int = 16,
    seed: int = 0,
    num_threads: int | None = 1,
    device: str | torch.device = "cpu",
    on_shard: Callable[[int], None] | None = None,
    proposal: Callable[[torch.Tensor], torch.Tensor] | None = None,
    proposal_id: str | None = None,
) -> list[TensorDict]:
    """At least ``frames`` planner frames (whole shards, ``num_envs * T`` frames each) in
    ``directory``: the shards already there are kept, the missing ones collected.

    Args:
        directory: where the shards go (created; outside git).
        frames: env steps wanted, all UAVs of an environment together (rounded up to shards).
        scenario: the training env's scenario.
        settings: the planner's settings.
        keys: what each frame keeps (the off-policy buffer's ``stored_keys``).
        num_envs: environments of one shard.
        seed: seeds shard ``i``'s episodes and planner noise.
        num_threads: intra-op threads while planning.
        device: where the env steps.
        on_shard: called with ``i`` after shard ``i`` is written (a test stops there).
        proposal: an ``obs -> action`` policy (with ``reset``) whose closed-loop sequence is
            one more candidate of the planner (``MPPIPlanner``'s ``proposal``).
        proposal_id: what the proposal is (e.g. the student's path), kept in ``demos.json``:
            a resumed collection must have the same one.

    Returns:
        The shards, ``(num_envs, T)`` TensorDicts in memory, with ``TRAJ_IDS`` unique per
        episode across shards.

    Raises:
        ConfigError: ``directory`` holds demonstrations of other settings.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if (proposal is None) != (proposal_id is None):
        raise ValueError("collect_demonstrations: give proposal and proposal_id together")
    job = demo_job(scenario, settings, num_envs, seed, proposal_id)
    job_path = directory / JOB
    if job_path.exists():
        saved = json.loads(job_path.read_text())
        if saved != job:
            raise ConfigError(
                f"algorithm.demos={str(directory)!r} holds demonstrations of other settings "
                f"({saved} != {job}); give another directory or delete that one"
            )
    else:
        tmp = job_path.with_name(f".{JOB}.tmp")
        tmp.write_text(json.dumps(job, indent=2))
        os.replace(tmp, job_path)
    env: EnvBase | None = None
    shards = []
    for i in range(math.ceil(frames / (num_envs * scenario.episode_length))):
        path = directory / SHARD.format(i)
        if not path.exists():
            if env is None:
                env = demo_env(scenario, num_envs, device)
            shard = _rollout_shard(env, scenario, settings, keys, i, seed, num_threads, proposal)
            _atomic_dir(lambda tmp, shard=shard: shard.memmap(tmp), path)
            if on_shard is not None:
                on_shard(i)
        shards.append(TensorDict.load_memmap(path).to_tensordict())
    return shards


def demo_env(scenario: ScenarioConfig, num_envs: int, device: str | torch.device) -> EnvBase:
    """The training env as the planner needs it: the scenario's TorchRL env and its step
    counter (the buffer rebuilds observation windows itself; no window transform)."""
    from marl_uav.envs import make_torchrl_env

    base = make_torchrl_env(scenario, num_envs=num_envs, device=device)
    return TransformedEnv(base, StepCounter())


def _rollout_shard(
    env: EnvBase,
    scenario: ScenarioConfig,
    settings: PlannerSettings,
    keys: list[NestedKey],
    index: int,
    seed: int,
    num_threads: int | None,
    proposal: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> TensorDict:
    """One episode of every environment under the closed-loop planner."""
    planner = MPPIPlanner(
        scenario,
        **dataclasses.asdict(settings),
        seed=seed + index,
        num_threads=num_threads,
        proposal=proposal,
    )
    env.set_seed(seed + index * _SHARD_SEED_STRIDE)
    steps = scenario.episode_length
    rollout = env.rollout(
        steps, PlannerPolicy(planner, scenario), auto_reset=True, break_when_any_done=False
    )
    num_envs = rollout.batch_size[0]
    episode = torch.arange(num_envs, device=rollout.device) + index * num_envs
    rollout.set(TRAJ_IDS, episode.unsqueeze(1).expand(num_envs, steps).clone())
    return rollout.select(*keys).to_tensordict().to("cpu")
