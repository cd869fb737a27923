"""The observation window: one layout for everything that writes or reads one.

A window holds an agent's last ``n`` observations, oldest first and newest last, flattened
to ``(..., n_agents, n * obs_dim)``: TorchRL's ``CatFrames(dim=-1)``. Slots before the
episode's first observation are zeros, and ``window_mask`` tells which slots hold this
episode's frames.

Who uses it: the collector's env (``window_transform``), the replay buffer (which rebuilds
windows from single stored frames, ``marl_uav.algorithms.replay``), the evaluation policy
(``push_frame``, ``marl_uav.algorithms.policy``) and the TLA encoder
(``unflatten_window`` and the mask, ``marl_uav.models.encoders.WindowEncoder``).
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchrl.envs import CatFrames

from marl_uav.envs.keys import OBSERVATION, RESET, WINDOW


def window_transform(window: int) -> CatFrames:
    """The transform that writes ``WINDOW`` from ``OBSERVATION`` in the collector's env."""
    return CatFrames(
        N=window, dim=-1, in_keys=[OBSERVATION], out_keys=[WINDOW], padding="constant",
        reset_key=RESET,
    )  # fmt: skip


def push_frame(frames: Tensor, obs: Tensor) -> Tensor:
    """``(..., n, obs_dim)`` frames without the oldest, with ``obs (..., obs_dim)`` last."""
    return torch.cat([frames[..., 1:, :], obs.unsqueeze(-2)], dim=-2)


def flatten_window(frames: Tensor) -> Tensor:
    """``(..., n, obs_dim)`` frames as the flat window ``(..., n * obs_dim)``."""
    return frames.flatten(-2)


def unflatten_window(window: Tensor, length: int) -> Tensor:
    """The flat window ``(..., n * obs_dim)`` as ``(..., n, obs_dim)`` frames."""
    return window.unflatten(-1, (length, -1))


def window_mask(step_count: Tensor, window: int) -> Tensor:
    """``(..., window)`` bool: which window slots hold this episode's frames.

    The newest frame is last; slot ``k`` is valid when ``window - 1 - k <= step_count``.

    Args:
        step_count: ``(..., 1)`` steps taken in the episode before this observation.
        window: the window's length.
    """
    back = torch.arange(window - 1, -1, -1, device=step_count.device)
    return back <= step_count.to(back.dtype)
