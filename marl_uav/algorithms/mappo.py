"""MAPPO and IPPO: on-policy MARL at scale, PPO's loss on large batched collection.

Both are ``PPO`` (TorchRL's ``ClipPPOLoss`` and ``GAE`` on the group keys: each UAV's
reward, ``done`` and ``terminated``, so truncation bootstraps; one actor shared by all UAVs)
with the settings of the multi-agent on-policy literature (MAPPO, Yu et al. 2022; IPPO,
de Witt et al. 2020): value normalisation (``ValueNorm``) and advantage normalisation on,
few epochs over very large batches. ``algorithm.compile=true`` compiles the gradient step;
it is off by default because it does not pay here (the step is ~75 % matmuls, measured).
They differ in what the value reads:

- ``mappo``: a centralised value on the global ``state`` (every UAV's and SN's part once;
  ``CentralisedValueNet``, or ``CentralisedSetValueNet`` with ``model.obs_encoder=set``),
  one value per UAV from one forward pass per state.
- ``ippo``: each UAV's value on its own observation (``ValueNet``, the actor's encoder type).

Their yaml files pick the large-batch groups ``env=batched`` (as many environments as make
rollouts of 32 slots: 1,024 at ``trainer=onpolicy``'s 32,768 frames a batch) and
``trainer=onpolicy``; ``trainer=tiny`` still gives a run of a few seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from marl_uav.algorithms.config import ModelConfig
from marl_uav.algorithms.ppo import PPO, PPOConfig
from marl_uav.algorithms.registry import register_algorithm


@dataclass
class MAPPOConfig(PPOConfig):
    """PPO's fields with large-batch defaults (``conf/algorithm/mappo.yaml`` holds the values)."""

    gamma: float = 0.95
    lr: float = 5e-4
    ppo_epochs: int = 5
    minibatch_size: int = 2048
    # ValueNorm standardises the targets, so the rewards keep their own scale
    reward_scale: float = 1.0
    value_norm: bool = True
    compile: bool | None = False

    # the ClipPPOLoss step compiles (off by default: no faster here, ~80 s to compile)
    compilable: ClassVar[bool] = True


@register_algorithm("mappo", MAPPOConfig)
class MAPPO(PPO):
    """PPO with a centralised value on the global state (MAPPO)."""

    def check_model(self, model: ModelConfig) -> None:
        if not model.centralised_critic:
            raise ValueError(
                "algorithm=mappo needs model.centralised_critic=true (its yaml sets it); "
                "algorithm=ippo is the same learner with each UAV's value on its own observation"
            )


@register_algorithm("ippo", MAPPOConfig)
class IPPO(PPO):
    """PPO with each UAV's value on its own observation (IPPO)."""

    def check_model(self, model: ModelConfig) -> None:
        if model.centralised_critic:
            raise ValueError(
                "algorithm=ippo needs model.centralised_critic=false (its yaml sets it); "
                "algorithm=mappo is the same learner with a value on the global state"
            )
