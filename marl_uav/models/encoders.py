"""Observation encoders: the SAC-TLA temporal encoder and a plain MLP for the baselines.

Call convention (what ``ActorNet`` / ``QNet`` forward to their encoder, in this order, so a
``TensorDictModule``'s ``in_keys`` map onto it positionally):

==============  ===========================================  ============================
encoder         inputs                                       output
==============  ===========================================  ============================
``TLAEncoder``  ``obs_window (..., T, obs_dim)``,            ``(..., out_dim)``
                optional ``mask (..., T)`` bool (left pad)
``MLPEncoder``  ``obs (..., obs_dim)``                       ``(..., out_dim)``
==============  ===========================================  ============================

Leading dims are free (``(B,)``, ``(B, n_agents)``, ...); every encoder has ``out_dim``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from marl_uav.envs.window import unflatten_window
from marl_uav.models.attention import TemporalAttention
from marl_uav.models.lngru import LNGRU

__all__ = [
    "ACTIVATIONS",
    "Identity",
    "MLPEncoder",
    "TLAEncoder",
    "WindowEncoder",
    "WithAgentId",
    "make_activation",
    "mlp",
]

# Names usable from yaml configs.
ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "tanh": nn.Tanh,
    "silu": nn.SiLU,
    "gelu": nn.GELU,
    "leaky_relu": nn.LeakyReLU,
}

Activation = str | type[nn.Module]


def make_activation(activation: Activation) -> nn.Module:
    """Instantiates an activation given by name (``ACTIVATIONS``) or by class.

    Args:
        activation: e.g. ``"relu"`` or ``nn.ReLU``.
    """
    if isinstance(activation, str):
        if activation not in ACTIVATIONS:
            raise ValueError(
                f"unknown activation {activation!r}; choose one of {sorted(ACTIVATIONS)}"
            )
        return ACTIVATIONS[activation]()
    return activation()


def mlp(
    in_dim: int,
    hidden_sizes: Sequence[int],
    out_dim: int | None = None,
    activation: Activation = "relu",
    layer_norm: bool = False,
) -> nn.Sequential:
    """Builds ``Linear -> [LayerNorm ->] activation`` per hidden size, then an optional linear
    output layer.

    Args:
        in_dim: input size.
        hidden_sizes: sizes of the hidden layers, each followed by the activation.
        out_dim: size of a final linear layer without activation; none when ``None``.
        activation: activation name or class.
        layer_norm: a ``LayerNorm`` before each hidden activation (critics in RLPD, BRO).
    """
    layers: list[nn.Module] = []
    for size in hidden_sizes:
        layers.append(nn.Linear(in_dim, size))
        if layer_norm:
            layers.append(nn.LayerNorm(size))
        layers.append(make_activation(activation))
        in_dim = size
    if out_dim is not None:
        layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class MLPEncoder(nn.Module):
    """Encodes one observation with an MLP (non-temporal baselines: SAC, TD3, TQC, PPO).

    Args:
        obs_dim: observation size.
        hidden_sizes: hidden layer sizes, each followed by the activation; ``out_dim`` is the
            last one (``obs_dim`` if empty, i.e. identity).
        activation: activation name or class.
    """

    def __init__(
        self,
        obs_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        activation: Activation = "relu",
    ) -> None:
        super().__init__()
        self.obs_dim = obs_dim
        self.out_dim = hidden_sizes[-1] if hidden_sizes else obs_dim
        self.net = mlp(obs_dim, hidden_sizes, activation=activation)

    def forward(self, obs: Tensor) -> Tensor:
        """Encodes ``obs (..., obs_dim)`` into ``(..., out_dim)``."""
        return self.net(obs)


class TLAEncoder(nn.Module):
    """SAC-TLA encoder: input embedding, LNGRU over the window, temporal attention.

    Args:
        obs_dim: size of one observation.
        hidden_size: LNGRU hidden size ``H``; ``out_dim == H``.
        window: window length ``T`` the inputs must have (1 works: the GRU runs one step and
            the attention over one step is the identity).
        layer_norm: layer-normalised GRU (``False``: plain GRU, an ablation).
        attention: attention-weighted sum of the hidden states (``False``: the last hidden
            state, an ablation).
        input_layers: sizes of an MLP applied to each observation before the GRU, each layer
            followed by the activation; ``None`` gives ``(hidden_size,)``, which brings the
            188-wide observation down to ``H`` before the 3-gate projections; ``()`` feeds the
            raw observation to the GRU.
        activation: activation of the input MLP.
    """

    def __init__(
        self,
        obs_dim: int,
        hidden_size: int = 64,
        window: int = 8,
        layer_norm: bool = True,
        attention: bool = True,
        input_layers: Sequence[int] | None = None,
        activation: Activation = "relu",
    ) -> None:
        super().__init__()
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        if input_layers is None:
            input_layers = (hidden_size,)
        self.obs_dim = obs_dim
        self.window = window
        self.out_dim = hidden_size
        self.embed = mlp(obs_dim, input_layers, activation=activation)
        gru_input = input_layers[-1] if input_layers else obs_dim
        self.gru = LNGRU(gru_input, hidden_size, layer_norm=layer_norm)
        self.attention = TemporalAttention(hidden_size) if attention else None

    def encode(
        self, obs_window: Tensor, mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor | None]:
        """Encodes a window and also returns the attention weights (for analysis and plots).

        Args:
            obs_window: ``(..., T, obs_dim)`` observations, oldest first, ``T == window``.
            mask: optional ``(..., T)`` bool, ``False`` on padding before the episode start;
                padding is at the start of the window and the last step is valid.

        Returns:
            ``features (..., out_dim)`` and ``weights (..., T)`` (``None`` without attention).
        """
        if obs_window.dim() < 2 or obs_window.shape[-2:] != (self.window, self.obs_dim):
            raise ValueError(
                f"expected obs_window (..., {self.window}, {self.obs_dim}), "
                f"got {tuple(obs_window.shape)}"
            )
        hidden_states = self.gru(self.embed(obs_window), mask)
        if self.attention is None:
            return hidden_states[..., -1, :], None
        return self.attention(hidden_states, mask)

    def forward(self, obs_window: Tensor, mask: Tensor | None = None) -> Tensor:
        """Encodes ``obs_window (..., T, obs_dim)`` (and ``mask (..., T)``) into ``(..., out_dim)``.

        Args:
            obs_window: ``(..., T, obs_dim)`` observations, oldest first, ``T == window``.
            mask: optional ``(..., T)`` bool, ``False`` on left padding.
        """
        return self.encode(obs_window, mask)[0]


class WindowEncoder(nn.Module):
    """``TLAEncoder`` on the flat window ``(..., U, n * D)`` of ``marl_uav.envs.window`` and
    its mask ``(..., n)`` (the slots that hold the episode's frames, the same for every agent)."""

    def __init__(self, encoder: TLAEncoder) -> None:
        super().__init__()
        self.encoder = encoder
        self.out_dim = encoder.out_dim

    def forward(self, obs_window: Tensor, mask: Tensor) -> Tensor:
        window = unflatten_window(obs_window, self.encoder.window)
        return self.encoder(window, mask.unsqueeze(-2).expand(window.shape[:-1]))


class WithAgentId(nn.Module):
    """An encoder's features ``(..., U, F)`` followed by the one-hot index of each agent.

    Parameter sharing with agent indication (Terry et al. 2020; EPyMARL's
    ``obs_agent_id``): one set of weights, yet each UAV can learn its own role.
    """

    def __init__(self, encoder: nn.Module, n_agents: int) -> None:
        super().__init__()
        self.encoder = encoder
        self.n_agents = n_agents
        self.out_dim = encoder.out_dim + n_agents

    def forward(self, *inputs: Tensor) -> Tensor:
        features = self.encoder(*inputs)
        if features.shape[-2] != self.n_agents:
            raise ValueError(
                f"model.agent_id expects {self.n_agents} agents at dim -2, "
                f"got features of shape {tuple(features.shape)}"
            )
        ids = torch.eye(self.n_agents, dtype=features.dtype, device=features.device)
        return torch.cat([features, ids.expand(*features.shape[:-1], self.n_agents)], dim=-1)


class Identity(nn.Module):
    """The features themselves, for heads on a shared encoder's output."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.out_dim = dim

    def forward(self, features: Tensor) -> Tensor:
        return features
