"""Global soft (Luong "general") attention over the LNGRU hidden states of SAC-TLA.

``alpha_t = softmax_t(h_t^T W_a h_c)`` with ``h_c`` the last hidden state (it summarises the
whole window), and the encoder feature is ``sum_t alpha_t h_t``.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["TemporalAttention"]


class TemporalAttention(nn.Module):
    """Attention of the window's last hidden state over all of the window's hidden states.

    Args:
        hidden_size: size ``H`` of the hidden states.
    """

    def __init__(self, hidden_size: int) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        # W_a, applied to the query h_c: score_t = h_t . (W_a h_c).
        self.query_proj = nn.Linear(hidden_size, hidden_size, bias=False)

    def forward(self, hidden_states: Tensor, mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """Attends over the window.

        Args:
            hidden_states: ``(..., T, H)`` hidden states, oldest first.
            mask: optional ``(..., T)`` bool, ``False`` on padded steps. The last step must be
                valid (it is the current observation), else the softmax has no valid entry.

        Returns:
            ``context (..., H)`` and ``weights (..., T)``: the weights sum to one over ``T`` and
            are exactly zero on padded steps.
        """
        query = self.query_proj(hidden_states[..., -1, :])
        scores = (hidden_states @ query.unsqueeze(-1)).squeeze(-1)
        if mask is not None:
            scores = scores.masked_fill(~mask, float("-inf"))
        weights = torch.softmax(scores, dim=-1)
        context = (weights.unsqueeze(-2) @ hidden_states).squeeze(-2)
        return context, weights

    def extra_repr(self) -> str:
        return f"{self.hidden_size}"
