"""A learned TorchRL policy as an ``obs -> action`` callable for ``marl_uav.training.episodes``.

It keeps the observation window as the collector's env does during training
(``marl_uav.envs.window``: zeros before the episode start, newest last) and a step counter,
so evaluation sees exactly the inputs the policy was trained on. Deterministic by default
(the TanhNormal's mode).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import Tensor
from torchrl.envs.utils import ExplorationType, set_exploration_type

from marl_uav.envs.keys import ACTION, OBSERVATION, STEP_COUNT, WINDOW, WINDOW_MASK
from marl_uav.envs.window import flatten_window, push_frame, window_mask


class LearnedPolicy:
    """Wraps ``policy`` (reading ``OBSERVATION``, or ``WINDOW`` and ``WINDOW_MASK``).

    Args:
        policy: the trained TensorDict policy.
        window: observation window length (1: plain observations).
        deterministic: act with the distribution's mode instead of sampling.
    """

    def __init__(self, policy: TensorDictModule, window: int, deterministic: bool = True) -> None:
        self.policy = policy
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
            action = self.policy(td).get(ACTION)
        self._steps = self._steps + 1
        return action
