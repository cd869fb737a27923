"""The one env factory: the env a method trains on, and the same env it is scored on.

Like ``make_environment`` of TorchRL's sota scripts, ``make_environment`` builds the
scenario's TorchRL env with every transform training uses: a step counter, each agent's
episode return (``RewardSum``) and, for a temporal model, the observation window
(``CatFrames``, ``marl_uav.envs.window``). The trainer collects on it
(``marl_uav.training.factory.make_train_env``); with a ``seed`` it is the evaluation env
that ``marl_uav.training.episodes`` steps through ``env.rollout`` for the trainer's
evaluations, ``evaluate``, the GIF, the generalisation bench and the learning check: all of
an evaluation's episodes side by side in one batched env.
"""

from __future__ import annotations

from typing import Any

import torch
from torchrl.envs import Compose, EnvBase, RewardSum, StepCounter, TransformedEnv

from marl_uav.algorithms.config import ModelConfig
from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.envs import make_torchrl_env
from marl_uav.envs.keys import EPISODE_REWARD, REWARD
from marl_uav.envs.torchrl_env import NativeUAVEnv
from marl_uav.envs.window import window_transform


def model_window(model: ModelConfig) -> int | None:
    """The observation window ``model`` reads from the env: its length for the temporal
    encoder (``encoder=tla``), ``None`` (no window transform) for the others."""
    return model.window if model.encoder == "tla" else None


def make_environment(
    scenario: str | ScenarioConfig | dict[str, Any],
    num_envs: int = 1,
    *,
    window: int | None = None,
    backend: str = "native",
    device: str | torch.device = "cpu",
    seed: int | None = None,
) -> TransformedEnv:
    """The scenario's TorchRL env with the training transforms.

    Args:
        scenario: a preset name, a ``ScenarioConfig`` or a mapping of its fields.
        num_envs: environments stepped together (an evaluation: its episodes).
        window: the observation window's length (``model_window``); ``None`` for none.
        backend: ``native`` (the batched simulator) or ``pettingzoo`` (training only).
        device: torch device of the env.
        seed: the seed of the episodes' starts, exactly as ``Simulator(cfg, num_envs,
            seed=seed)`` draws them (the native backend; the generator is seeded, not
            stepped, so the first ``reset`` draws the first episodes). ``None``: a random
            seed (the trainer seeds its collector's env itself).

    Raises:
        ValueError: a seed with the PettingZoo backend (its envs are seeded one by one).
    """
    if seed is None:
        base: EnvBase = make_torchrl_env(
            scenario, num_envs=num_envs, backend=backend, device=device
        )
    elif backend == "native":
        base = NativeUAVEnv(make_scenario(scenario), num_envs=num_envs, device=device, seed=seed)
    else:
        raise ValueError(f"a seeded (evaluation) env is native, got backend={backend!r}")
    transforms = [StepCounter(), RewardSum(in_keys=[REWARD], out_keys=[EPISODE_REWARD])]
    if window is not None:
        transforms.append(window_transform(window))
    return TransformedEnv(base, Compose(*transforms))
