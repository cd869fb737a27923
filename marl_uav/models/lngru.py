"""Layer-normalised GRU (LNGRU) of SAC-TLA.

The paper's candidate state is ``h~_t = tanh(LN(W_h x_t) + r_t * LN(U_h h_{t-1}))``; the gates
get the same treatment (Ba et al., 2016):

    r_t = sigmoid(LN(W_r x_t) + LN(U_r h_{t-1}))
    z_t = sigmoid(LN(W_z x_t) + LN(U_z h_{t-1}))
    h_t = (1 - z_t) * h~_t + z_t * h_{t-1}

Parameters use ``torch.nn.GRUCell``'s layout (``weight_ih (3H, I)``, ``weight_hh (3H, H)``,
``bias_ih``, ``bias_hh``, gate order r, z, n), so with ``layer_norm=False`` the cell is exactly
``nn.GRUCell``. Each projection side is one fused matmul, and the three per-gate layer norms of a
side are one ``F.layer_norm`` over a ``(..., 3, H)`` view with per-gate affine parameters.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["LNGRU", "LNGRUCell", "grouped_layer_norm"]

N_GATES = 3


def grouped_layer_norm(
    projections: Tensor, weight: Tensor, bias: Tensor, eps: float = 1e-5
) -> Tensor:
    """Layer-normalises each gate block of fused gate projections separately.

    Args:
        projections: ``(..., 3 * H)`` fused projections, gate blocks in order r, z, n.
        weight: ``(3, H)`` per-gate LN gain.
        bias: ``(3, H)`` per-gate LN shift.
        eps: variance epsilon of the layer norm.

    Returns:
        ``(..., 3 * H)`` tensor, each ``H`` block normalised to zero mean and unit variance, then
        scaled and shifted by its own gain and shift.
    """
    blocks = projections.unflatten(-1, weight.shape)
    normalised = F.layer_norm(blocks, blocks.shape[-1:], eps=eps)
    # F.layer_norm's affine would be shared by the 3 gates; addcmul gives per-gate params.
    return torch.addcmul(bias, normalised, weight).flatten(-2)


class LNGRUCell(nn.Module):
    """One step of the layer-normalised GRU.

    Args:
        input_size: size ``I`` of the input ``x_t``.
        hidden_size: size ``H`` of the hidden state.
        layer_norm: normalise each gate's input and hidden projection (``False`` gives exactly
            ``nn.GRUCell``).
        eps: variance epsilon of the layer norms.
    """

    def __init__(
        self, input_size: int, hidden_size: int, layer_norm: bool = True, eps: float = 1e-5
    ) -> None:
        super().__init__()
        self.input_size = input_size
        self.hidden_size = hidden_size
        self.layer_norm = layer_norm
        self.eps = eps
        self.weight_ih = nn.Parameter(torch.empty(N_GATES * hidden_size, input_size))
        self.weight_hh = nn.Parameter(torch.empty(N_GATES * hidden_size, hidden_size))
        self.bias_ih = nn.Parameter(torch.empty(N_GATES * hidden_size))
        self.bias_hh = nn.Parameter(torch.empty(N_GATES * hidden_size))
        if layer_norm:
            self.ln_ih_weight = nn.Parameter(torch.empty(N_GATES, hidden_size))
            self.ln_ih_bias = nn.Parameter(torch.empty(N_GATES, hidden_size))
            self.ln_hh_weight = nn.Parameter(torch.empty(N_GATES, hidden_size))
            self.ln_hh_bias = nn.Parameter(torch.empty(N_GATES, hidden_size))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Initialises like ``nn.GRUCell`` (uniform in ``±1/sqrt(H)``); LN gain 1, shift 0."""
        bound = 1.0 / math.sqrt(self.hidden_size)
        for weight in (self.weight_ih, self.weight_hh, self.bias_ih, self.bias_hh):
            nn.init.uniform_(weight, -bound, bound)
        if self.layer_norm:
            nn.init.ones_(self.ln_ih_weight)
            nn.init.zeros_(self.ln_ih_bias)
            nn.init.ones_(self.ln_hh_weight)
            nn.init.zeros_(self.ln_hh_bias)

    @torch.no_grad()
    def load_gru_cell_weights(self, gru_cell: nn.GRUCell) -> None:
        """Copies the weights and biases of an ``nn.GRUCell`` (same gate layout).

        Args:
            gru_cell: a cell with the same ``input_size`` and ``hidden_size`` and biases.
        """
        if (gru_cell.input_size, gru_cell.hidden_size) != (self.input_size, self.hidden_size):
            raise ValueError(
                f"GRUCell is ({gru_cell.input_size}, {gru_cell.hidden_size}), this cell is "
                f"({self.input_size}, {self.hidden_size})"
            )
        if not gru_cell.bias:
            raise ValueError("GRUCell must have biases (bias=True)")
        self.weight_ih.copy_(gru_cell.weight_ih)
        self.weight_hh.copy_(gru_cell.weight_hh)
        self.bias_ih.copy_(gru_cell.bias_ih)
        self.bias_hh.copy_(gru_cell.bias_hh)

    def input_gates(self, x: Tensor) -> Tensor:
        """Normalised input projections ``LN(W x)`` of all gates, ``(..., 3H)``.

        Independent of the hidden state, so ``LNGRU`` computes them for a whole window at once.

        Args:
            x: ``(..., I)`` input.
        """
        gates = F.linear(x, self.weight_ih, self.bias_ih)
        if self.layer_norm:
            gates = grouped_layer_norm(gates, self.ln_ih_weight, self.ln_ih_bias, self.eps)
        return gates

    def step(self, input_gates: Tensor, h: Tensor) -> Tensor:
        """One recurrence step from precomputed ``input_gates(x)``.

        Args:
            input_gates: ``(..., 3H)`` output of ``input_gates``.
            h: ``(..., H)`` previous hidden state.

        Returns:
            ``(..., H)`` next hidden state.
        """
        hidden_gates = F.linear(h, self.weight_hh, self.bias_hh)
        if self.layer_norm:
            hidden_gates = grouped_layer_norm(
                hidden_gates, self.ln_hh_weight, self.ln_hh_bias, self.eps
            )
        # split, not slicing: a slice's backward zero-fills the whole tensor, split's is one cat.
        sizes = (2 * self.hidden_size, self.hidden_size)
        input_rz, input_n = input_gates.split(sizes, dim=-1)
        hidden_rz, hidden_n = hidden_gates.split(sizes, dim=-1)
        # r and z share one sigmoid over their concatenated 2H block.
        reset, update = torch.sigmoid(input_rz + hidden_rz).chunk(2, dim=-1)
        candidate = torch.tanh(torch.addcmul(input_n, reset, hidden_n))
        # lerp(n, h, z) = (1 - z) * n + z * h, torch.nn.GRUCell's convention.
        return torch.lerp(candidate, h, update)

    def forward(self, x: Tensor, h: Tensor | None = None) -> Tensor:
        """Computes the next hidden state.

        Args:
            x: ``(..., I)`` input.
            h: ``(..., H)`` previous hidden state; zeros when ``None``.

        Returns:
            ``(..., H)`` next hidden state.
        """
        if h is None:
            h = x.new_zeros(*x.shape[:-1], self.hidden_size)
        return self.step(self.input_gates(x), h)

    def extra_repr(self) -> str:
        return f"{self.input_size}, {self.hidden_size}, layer_norm={self.layer_norm}"


class LNGRU(nn.Module):
    """Runs an ``LNGRUCell`` over a window of observations from a zero initial state.

    Any leading dims are batch dims (e.g. ``(batch, n_agents, T, I)``).

    Args:
        input_size: size ``I`` of each step's input.
        hidden_size: size ``H`` of the hidden state.
        layer_norm: use the layer-normalised cell (``False``: plain GRU).
        eps: variance epsilon of the layer norms.
    """

    def __init__(
        self, input_size: int, hidden_size: int, layer_norm: bool = True, eps: float = 1e-5
    ) -> None:
        super().__init__()
        self.input_size = input_size
        self.hidden_size = hidden_size
        self.cell = LNGRUCell(input_size, hidden_size, layer_norm=layer_norm, eps=eps)

    def forward(self, x: Tensor, mask: Tensor | None = None, h0: Tensor | None = None) -> Tensor:
        """Returns the hidden state after every step of the window.

        Args:
            x: ``(..., T, I)`` window, oldest step first.
            mask: optional ``(..., T)`` bool, ``False`` on padding steps. Padding must be at the
                start of the window (episode start); a padded step leaves the hidden state as it
                is, so the result equals running on the valid suffix alone.
            h0: optional ``(..., H)`` initial state; zeros when ``None``.

        Returns:
            ``(..., T, H)`` hidden states ``h_1 .. h_T``; on padded steps the carried state
            (``h0``, i.e. zeros by default).
        """
        if x.shape[-1] != self.input_size:
            raise ValueError(f"expected input size {self.input_size}, got shape {tuple(x.shape)}")
        if mask is not None and mask.shape != x.shape[:-1]:
            raise ValueError(
                f"mask shape {tuple(mask.shape)} does not match window shape {tuple(x.shape[:-1])}"
            )
        # Input projections do not depend on h: one matmul and one LN for the whole window.
        input_gates = self.cell.input_gates(x)
        h = x.new_zeros(*x.shape[:-2], self.hidden_size) if h0 is None else h0
        # unbind, not indexing: one stack in backward instead of T zero-filled full-size grads.
        step_masks = [None] * x.shape[-2] if mask is None else mask.unsqueeze(-1).unbind(-2)
        hidden_states = []
        for step_gates, step_mask in zip(input_gates.unbind(-2), step_masks, strict=True):
            h_next = self.cell.step(step_gates, h)
            h = h_next if step_mask is None else torch.where(step_mask, h_next, h)
            hidden_states.append(h)
        return torch.stack(hidden_states, dim=-2)

    def extra_repr(self) -> str:
        return f"{self.input_size}, {self.hidden_size}"
