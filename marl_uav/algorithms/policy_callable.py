"""A learned TorchRL policy as an ``obs -> action`` callable for ``marl_uav.training.episodes``.

It keeps the observation window as the collector's env does during training
(``marl_uav.envs.window``: zeros before the episode start, newest last) and a step counter,
so evaluation sees exactly the inputs the policy was trained on. Deterministic by default
(the TanhNormal's mode).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import Tensor
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor

from marl_uav.envs.keys import ACTION, OBSERVATION, STEP_COUNT, WINDOW, WINDOW_MASK
from marl_uav.envs.window import flatten_window, push_frame, window_mask


class ModeActor(TensorDictModuleBase):
    """A probabilistic actor's deterministic action, without the log-probability it also
    computes: its network, then its distribution's ``deterministic_sample``, the action the
    actor writes under ``ExplorationType.DETERMINISTIC`` bit for bit. The ``log_prob`` it skips
    is about a fifth of a small network's decision (docs/benchmarks.md)."""

    def __init__(self, actor: ProbabilisticActor) -> None:
        super().__init__()
        self.net, self.dist = actor.module[0], actor.module[-1]
        self.action_key = self.dist.out_keys[0]
        self.in_keys = list(self.net.in_keys)
        self.out_keys = [*self.net.out_keys, self.action_key]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict = self.net(tensordict)
        return tensordict.set(self.action_key, self.dist.get_dist(tensordict).deterministic_sample)


def acting_module(policy: TensorDictModuleBase, deterministic: bool) -> TensorDictModuleBase:
    """The module that acts: deterministic, each network-then-distribution actor in it (the
    policy itself or a step of a sequence) as a ``ModeActor``; else ``policy`` itself."""
    if not deterministic:
        return policy
    if isinstance(policy, ProbabilisticActor):
        return ModeActor(policy) if len(policy.module) == 2 else policy
    if isinstance(policy, TensorDictSequential):
        steps = [acting_module(step, True) for step in policy.module]
        if any(new is not old for new, old in zip(steps, policy.module, strict=True)):
            return TensorDictSequential(*steps)
    return policy


class LearnedPolicy:
    """Wraps ``policy`` (reading ``OBSERVATION``, or ``WINDOW`` and ``WINDOW_MASK``).

    Args:
        policy: the trained TensorDict policy.
        window: observation window length (1: plain observations).
        deterministic: act with the distribution's mode instead of sampling.
    """

    def __init__(self, policy: TensorDictModule, window: int, deterministic: bool = True) -> None:
        self.policy = policy
        # what acts: the same actions, the deterministic ones without their log-probability
        self.module = acting_module(policy, deterministic)
        self.window = window
        self.exploration = (
            ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
        )
        self._frames: Tensor | None = None
        self._steps: Tensor | None = None

    def reset(self, mask: Tensor | None = None) -> None:
        """Forget the window of the environments in ``mask`` (all when ``None``)."""
        if self._frames is None:
            return
        if mask is not None and mask.shape[0] != self._frames.shape[0]:
            self._frames = self._steps = None  # a new batch size: start over at the next call
            return
        if mask is None:
            mask = torch.ones(self._frames.shape[0], dtype=torch.bool, device=self._frames.device)
        self._frames[mask] = 0.0
        self._steps[mask] = 0

    @torch.no_grad()
    def __call__(self, obs: Tensor) -> Tensor:
        b = obs.shape[0]
        if self._frames is None or self._frames.shape[0] != b:
            self._frames = obs.new_zeros(*obs.shape[:-1], self.window, obs.shape[-1])
            self._steps = torch.zeros(b, 1, dtype=torch.long, device=obs.device)
        self._frames = push_frame(self._frames, obs)
        td = TensorDict(
            {
                OBSERVATION: obs,
                WINDOW: flatten_window(self._frames),
                WINDOW_MASK: window_mask(self._steps, self.window),
                STEP_COUNT: self._steps,
            },
            batch_size=[b],
        )
        with set_exploration_type(self.exploration):
            action = self.module(td).get(ACTION)
        self._steps = self._steps + 1
        return action
