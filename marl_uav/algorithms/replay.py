"""A replay buffer that stores single frames and rebuilds observation windows when sampling.

The collector's env runs ``CatFrames`` so the policy sees the last ``n`` observations, but
the buffer must not keep ``n`` copies of each frame. Frames are written time-major
(``index = t * num_envs + env``) into a TorchRL ``LazyTensorStorage``, so the previous frame
of the same environment is ``index - num_envs``. ``WindowSampler`` draws transitions and
returns the ``(batch, n)`` indices of their windows; ``assemble_windows`` turns those frames
into ``WINDOW`` / ``("next", *WINDOW)`` exactly as ``CatFrames`` wrote them during
collection (zeros before the episode start), using the collector's trajectory ids and the
step counter to find episode starts, and masks them by the frames it found.

With ``n_steps > 1`` the sampler also returns the ``n - 1`` frames after each transition
and ``assemble_windows`` turns it into an n-step transition (discounted reward sum up to
the episode's end, the ``next`` entries of the last step, the next window ending there)
with ``STEPS_TO_NEXT``, which TorchRL's TD(0) estimator reads as ``gamma ** m``. The
window layout is ``marl_uav.envs.window``'s.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.data.replay_buffers.storages import Storage

from marl_uav.envs.keys import (
    OBSERVATION,
    REWARD,
    STEP_COUNT,
    STEPS_TO_NEXT,
    TRAJ_IDS,
    WINDOW,
    WINDOW_MASK,
)
from marl_uav.envs.window import flatten_window

NEXT_REWARD = ("next", *REWARD)


class WindowSampler(Sampler):
    """Uniform transitions, returned as ``(batch, window + n_steps - 1)`` storage indices:
    the transition's window (the transition at position ``window - 1``) and the
    ``n_steps - 1`` frames after it.

    Args:
        window: frames per window (the sampled transition is the last).
        num_envs: environments per collector batch (the stride between a frame and its
            predecessor in the time-major storage).
        n_steps: steps per return (1: one-step transitions).
    """

    def __init__(self, window: int, num_envs: int, n_steps: int = 1) -> None:
        super().__init__()
        self.window = window
        self.num_envs = num_envs
        self.n_steps = n_steps

    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        filled = len(storage)
        if filled == 0:
            raise RuntimeError("cannot sample from an empty replay buffer")
        last = torch.randint(0, filled, (batch_size,))
        offset = torch.arange(1 - self.window, self.n_steps) * self.num_envs
        # Wraps around the ring; frames from another trajectory are masked when assembled.
        index = (last.unsqueeze(-1) + offset) % filled
        return index, {}

    def _empty(self) -> None:
        pass

    def dumps(self, path: Any) -> None:  # stateless: nothing to save
        pass

    def loads(self, path: Any) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        pass


def assemble_windows(
    frames: TensorDictBase, window: int, n_steps: int = 1, gamma: float = 1.0
) -> TensorDictBase:
    """From ``(batch, window + n_steps - 1)`` frames to a ``(batch,)`` transition.

    Writes ``WINDOW`` and ``("next", *WINDOW)``, each ``(batch, n_agents, window * obs_dim)``
    in the layout of ``marl_uav.envs.window``, padding with zeros, and their masks
    ``WINDOW_MASK`` / ``("next", WINDOW_MASK)`` ``(batch, window)``: the slots that hold a
    frame of this episode. Where the ring has overwritten a window's older frames (or they
    belong to an earlier episode) those slots are zeros and masked, whatever the step
    count says.

    With ``n_steps > 1``, the transition runs ``m = min(n_steps, steps to the episode's
    end, frames stored)`` steps: ``("next", *REWARD)`` is ``sum_k gamma^k r_{t+k}`` over
    them, every other ``next`` entry is the last step's, and ``STEPS_TO_NEXT``
    (``(batch, n_agents, 1)``, like the reward) holds ``m``.
    """
    t = window - 1  # position of the sampled transition
    cur = frames[:, t]
    if window == 1 and n_steps == 1:
        out = cur.clone(False)
        out.set(WINDOW, cur.get(OBSERVATION))
        out.set(("next", *WINDOW), cur.get(("next", *OBSERVATION)))
        every = torch.ones(cur.batch_size[0], 1, dtype=torch.bool, device=cur.device)
        out.set(WINDOW_MASK, every)
        out.set(("next", WINDOW_MASK), every.clone())
        return out
    batch = frames.batch_size[0]
    device = frames.device  # the buffer's: index helpers are made there, not on the CPU
    offset = torch.arange(-t, n_steps, device=device)
    same_traj = frames.get(TRAJ_IDS) == cur.get(TRAJ_IDS).unsqueeze(-1)
    steps = frames.get(STEP_COUNT).squeeze(-1)
    consistent = steps == cur.get(STEP_COUNT).squeeze(-1).unsqueeze(-1) + offset
    valid = same_traj & consistent  # (batch, window + n_steps - 1)
    out = cur.clone(False)
    if n_steps > 1:
        ahead = valid[:, t:].long().cumprod(-1)  # this episode's frames from t on
        m = ahead.sum(-1)  # >= 1: the transition itself is always valid
        rows = torch.arange(batch, device=device)
        out.set("next", frames.get("next")[rows, t + m - 1])
        discount = gamma ** torch.arange(n_steps, dtype=torch.float32, device=device) * ahead
        reward = frames.get(NEXT_REWARD)[:, t:]
        out.set(NEXT_REWARD, (reward * discount.view(batch, n_steps, 1, 1)).sum(1))
        out.set(STEPS_TO_NEXT, m.view(batch, 1, 1).expand_as(out.get(NEXT_REWARD)).float())
    else:
        m = torch.ones(batch, dtype=torch.long, device=device)
    obs = frames.get(OBSERVATION) * valid[..., None, None]  # (batch, L, agents, obs_dim)
    obs = obs.transpose(1, 2)  # (batch, agents, L, obs_dim)
    # The next window ends at t + m: the frames before it, then the last step's next obs.
    padded = torch.cat([obs, torch.zeros_like(obs[..., :1, :])], dim=-2)
    # (batch, 1, window, 1)
    index = (m.view(batch, 1, 1) + torch.arange(window, device=device)).unsqueeze(-1)
    next_window = padded.gather(-2, index.expand(-1, obs.shape[1], -1, obs.shape[-1]))
    next_window[..., -1, :] = out.get(("next", *OBSERVATION))
    out.set(WINDOW, flatten_window(obs[..., :window, :]))
    out.set(("next", *WINDOW), flatten_window(next_window))
    # The masks: the frames found (the next window's last, the next observation, always).
    out.set(WINDOW_MASK, valid[:, :window])
    padded_valid = torch.cat([valid, torch.zeros_like(valid[:, :1])], dim=-1)
    next_mask = padded_valid.gather(-1, index[:, 0, :, 0])
    next_mask[:, -1] = True
    out.set(("next", WINDOW_MASK), next_mask)
    return out


class WindowReplayBuffer:
    """TorchRL ``TensorDictReplayBuffer`` of single frames with windows rebuilt at sampling.

    Args:
        capacity: frames (env steps, all agents together) kept; rounded up to a multiple of
            ``num_envs``.
        num_envs: environments in each collected batch.
        window: observation window (1: plain transitions).
        batch_size: transitions per sample (``None``: given to each ``sample``).
        keys: the keys stored per frame (everything else of the batch is dropped).
        device: storage device.
        n_steps: steps per return (1: one-step transitions).
        gamma: discount of the n-step reward sum.
    """

    def __init__(
        self,
        capacity: int,
        num_envs: int,
        window: int,
        batch_size: int | None,
        keys: list[NestedKey],
        device: str | torch.device = "cpu",
        n_steps: int = 1,
        gamma: float = 1.0,
    ) -> None:
        capacity = -(-capacity // num_envs) * num_envs
        self.window = window
        self.n_steps = n_steps
        self.gamma = gamma
        self.num_envs = num_envs
        self.keys = keys
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(capacity, device=device),
            sampler=WindowSampler(window, num_envs, n_steps),
            batch_size=batch_size,
        )

    def __len__(self) -> int:
        return len(self.buffer)

    def extend(self, batch: TensorDictBase) -> None:
        """Add a collector batch of shape ``(num_envs, T)``, time-major."""
        if batch.batch_size[0] != self.num_envs or batch.ndim != 2:
            raise ValueError(
                f"expected a (num_envs={self.num_envs}, T) batch, got {tuple(batch.batch_size)}"
            )
        frames = batch.select(*self.keys).transpose(0, 1).contiguous().reshape(-1)
        self.buffer.extend(frames)

    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        """A ``(batch_size,)`` batch of transitions with ``obs_window`` rebuilt (``batch_size``
        defaults to the buffer's)."""
        frames = self.buffer.sample(batch_size)
        frames = frames.exclude("index") if "index" in frames.keys() else frames  # noqa: SIM118
        # Contiguous: the first frame of each sampled run is a strided view, and strided
        # inputs make every vmapped critic layer copy (3.5x slower SAC updates at n_steps=3).
        return assemble_windows(frames, self.window, self.n_steps, self.gamma).contiguous()

    def bytes_per_frame(self) -> float:
        """Storage bytes per stored frame (all agents together)."""
        storage = self.buffer.storage
        if len(storage) == 0:
            raise RuntimeError("the buffer is empty; extend it first")
        # The storage is preallocated for its whole capacity, frame by frame alike.
        frame = storage[0]
        return float(sum(t.numel() * t.element_size() for t in frame.values(True, True)))

    def state_dict(self) -> dict[str, Any]:
        return self.buffer.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.buffer.load_state_dict(state)
