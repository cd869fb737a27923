"""The policies of this package as TorchRL policies: modules that step the training env.

A heuristic or the MPPI planner is an ``obs -> action`` callable over the flat observation
(``(B, N_UAV, obs_dim) -> (B, N_UAV, 2)``). ``ObservationPolicy`` wraps one as a
``TensorDictModuleBase`` that reads ``OBSERVATION`` and the env's ``STEP_COUNT`` and writes
``ACTION``, so ``env.rollout(steps, ObservationPolicy(greedy))`` runs it on the same env
(``marl_uav.training.environment``) a learned policy trains and is scored on. A policy
with memory (the planner's warm start and slot count) is told where episodes start: its
``reset(mask)`` is called for the environments at step 0.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor

from marl_uav.envs.keys import ACTION, OBSERVATION, STEP_COUNT


class ObservationPolicy(TensorDictModuleBase):
    """An ``obs -> action`` callable as a TorchRL policy.

    Args:
        policy: ``(B, N_UAV, obs_dim) -> (B, N_UAV, 2)``; its ``reset(mask)``, if it has one,
            is called with the environments whose ``STEP_COUNT`` is 0 (a new episode).
    """

    def __init__(self, policy: Callable[[Tensor], Tensor]) -> None:
        super().__init__()
        self.policy = policy
        self.in_keys = [OBSERVATION, STEP_COUNT]
        self.out_keys = [ACTION]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs = tensordict.get(OBSERVATION)
        reset = getattr(self.policy, "reset", None)
        steps = tensordict.get(STEP_COUNT, None)
        if callable(reset) and steps is not None:
            starts = steps.reshape(obs.shape[0], -1)[:, 0] == 0
            if bool(starts.any()):
                reset(starts)
        tensordict.set(ACTION, self.policy(obs).to(obs.dtype))
        return tensordict
