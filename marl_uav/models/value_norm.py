"""Value normalisation: running moments of the value targets, as MAPPO's ``ValueNorm``.

MAPPO (Yu et al., 2022, "The Surprising Effectiveness of PPO in Cooperative Multi-Agent
Games", Sec. 4.1) trains the value network on targets standardised by running moments and
de-standardises its output wherever a value in the reward's units is needed (GAE). The
moments are debiased exponential averages (Adam's correction): after ``n`` updates with
decay ``d``, ``mean = sum_k (1 - d) d^(n-k) m_k / (1 - d^n)``.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["ValueNorm"]


class ValueNorm(nn.Module):
    """Running mean and variance of value targets; ``forward`` de-normalises.

    The moments are buffers (saved in a ``state_dict``, not trained). Before the first
    ``update`` the mean is 0 and the std 1, so the module is the identity.

    Args:
        decay: weight of the old moments at each ``update`` (per collected batch).
        epsilon: floor of the variance, and of the debiasing term.
    """

    def __init__(self, decay: float = 0.99, epsilon: float = 1e-5) -> None:
        super().__init__()
        if not 0.0 < decay < 1.0:
            raise ValueError(f"decay must be in (0, 1), got {decay!r}")
        self.decay = decay
        self.epsilon = epsilon
        self.register_buffer("running_mean", torch.zeros((), dtype=torch.float64))
        self.register_buffer("running_mean_sq", torch.zeros((), dtype=torch.float64))
        self.register_buffer("debiasing_term", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, targets: Tensor) -> None:
        """Moves the moments towards those of ``targets`` (any shape, all entries)."""
        x = targets.detach().to(torch.float64)
        d = self.decay
        self.running_mean.mul_(d).add_((1 - d) * x.mean())
        self.running_mean_sq.mul_(d).add_((1 - d) * (x * x).mean())
        self.debiasing_term.mul_(d).add_(1 - d)

    def moments(self) -> tuple[Tensor, Tensor]:
        """The debiased ``(mean, std)`` as float32 scalars (0 and 1 before any update)."""
        # Branch-free (no host sync: the compiled gradient step runs it).
        debias = self.debiasing_term.clamp(min=self.epsilon)
        mean = self.running_mean / debias
        var = (self.running_mean_sq / debias - mean * mean).clamp(min=self.epsilon)
        std = torch.where(self.debiasing_term > 0, var.sqrt(), torch.ones_like(var))
        return mean.float(), std.float()

    def normalize(self, values: Tensor) -> Tensor:
        """Values in the reward's units to the network's (standardised)."""
        mean, std = self.moments()
        return (values - mean) / std

    def forward(self, normalized: Tensor) -> Tensor:
        """The network's standardised values back in the reward's units."""
        mean, std = self.moments()
        return normalized * std + mean

    def extra_repr(self) -> str:
        return f"decay={self.decay}"
