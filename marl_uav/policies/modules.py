"""The policies of this package as TorchRL policies: modules that step the training env.

A heuristic or the MPPI planner is an ``obs -> action`` callable over the flat observation
(``(B, N_UAV, obs_dim) -> (B, N_UAV, 2)``). ``ObservationPolicy`` wraps one as a
``TensorDictModuleBase`` that reads the env's ``STEP_COUNT`` and the observation (by its
named parts, ``OBSERVATION_PARTS``, for a policy that acts on them: the heuristics'
``act(view)``, marked ``acts_on_parts``; else the flat ``OBSERVATION``) and writes ``ACTION``, so
``env.rollout(steps, ObservationPolicy(greedy))`` runs it on the same env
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

from marl_uav.core.observation import PART_NAMES, ObservationParts
from marl_uav.envs.keys import ACTION, OBSERVATION, OBSERVATION_PARTS, STEP_COUNT
from marl_uav.policies.heuristics import ObservationView


def acts_on_parts(policy: object) -> bool:
    """Whether ``policy`` is fed the named parts: a heuristic marked ``acts_on_parts`` whose
    ``__call__`` is the one of the class that set the mark (a subclass that overrides
    ``__call__`` wants to be called)."""
    mro = type(policy).__mro__
    marked = next((c for c in mro if "acts_on_parts" in vars(c)), None)
    called = next((c for c in mro if "__call__" in vars(c)), None)
    return bool(getattr(policy, "acts_on_parts", False)) and marked is called


class ObservationPolicy(TensorDictModuleBase):
    """An ``obs -> action`` callable as a TorchRL policy.

    Args:
        policy: ``(B, N_UAV, obs_dim) -> (B, N_UAV, 2)``; its ``reset(mask)``, if it has one,
            is called with the environments whose ``STEP_COUNT`` is 0 (a new episode).
    """

    def __init__(self, policy: Callable[[Tensor], Tensor]) -> None:
        super().__init__()
        self.policy = policy
        # A heuristic acts on the named parts (and its config undoes their normalisation).
        self.reads_parts = acts_on_parts(policy)
        parts = [(*OBSERVATION_PARTS, name) for name in PART_NAMES]
        self.in_keys = [*(parts if self.reads_parts else [OBSERVATION]), STEP_COUNT]
        self.out_keys = [ACTION]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        reset = getattr(self.policy, "reset", None)
        steps = tensordict.get(STEP_COUNT, None)
        if callable(reset) and steps is not None:
            starts = steps.reshape(tensordict.shape[0], -1)[:, 0] == 0
            if bool(starts.any()):
                reset(starts)
        if self.reads_parts:
            parts = ObservationParts(*(tensordict.get((*OBSERVATION_PARTS, n)) for n in PART_NAMES))
            action = self.policy.act(ObservationView.from_parts(parts, self.policy.config))
            dtype = parts.own.dtype
        else:
            obs = tensordict.get(OBSERVATION)
            action, dtype = self.policy(obs), obs.dtype
        tensordict.set(ACTION, action.to(dtype))
        return tensordict
