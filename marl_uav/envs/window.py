"""The observation window: one layout for everything that writes or reads one.

A window holds an agent's last ``n`` observations, oldest first and newest last, flattened
to ``(..., n_agents, n * obs_dim)``: TorchRL's ``CatFrames(dim=-1)``. Slots that hold no
frame of this episode are zeros, and the mask ``WINDOW_MASK`` ``(..., n)`` says which slots
hold one: ``window_mask`` of the step count in the env and the evaluation policy, the
frames the replay buffer found when it rebuilt the window (at the ring's overwrite point
fewer than the step count says).

Who uses it: the collector's env (``window_transform``), the replay buffer (which rebuilds
windows from single stored frames, ``marl_uav.algorithms.replay``), the evaluation policy
(``push_frame``, ``marl_uav.algorithms.policy_callable``) and the TLA encoder
(``unflatten_window`` and the mask, ``marl_uav.models.encoders.WindowEncoder``).
"""

from __future__ import annotations

import functools

import torch
from torch import Tensor
from torchrl.envs import CatFrames, Compose, UnaryTransform

from marl_uav.envs.keys import OBSERVATION, RESET, STEP_COUNT, WINDOW, WINDOW_MASK


def window_transform(window: int) -> Compose:
    """The transforms that write ``WINDOW`` from ``OBSERVATION`` and ``WINDOW_MASK`` from
    ``STEP_COUNT`` in the collector's env (after a ``StepCounter``)."""
    frames = CatFrames(
        N=window,
        dim=-1,
        in_keys=[OBSERVATION],
        out_keys=[WINDOW],
        padding="constant",
        reset_key=RESET,
    )
    mask = UnaryTransform(
        in_keys=[STEP_COUNT],
        out_keys=[WINDOW_MASK],
        fn=functools.partial(window_mask, window=window),
    )
    return Compose(frames, mask)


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
