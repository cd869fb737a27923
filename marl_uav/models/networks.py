"""Actor and critic networks: plain ``nn.Module`` s for a trainer to wrap in ``TensorDictModule``.

Each network forwards its leading positional inputs to its encoder (see ``encoders``: a
``TLAEncoder`` takes ``(obs_window[, mask])``, an ``MLPEncoder`` takes ``(obs)``), so a
``TensorDictModule``'s ``in_keys`` are the encoder's inputs followed, for critics, by the action:

=====================  ======================================  ===============================
network                forward inputs                          output
=====================  ======================================  ===============================
``ActorNet``           ``*encoder_inputs``                     ``loc, scale (..., action_dim)``
``QNet``               ``*encoder_inputs, action``             ``(..., n_outputs)``
``CentralisedQNet``    ``*state_inputs, actions``              ``(..., n_agents, n_outputs)``
=====================  ======================================  ===============================

``n_outputs > 1`` is for TQC quantiles. Leading dims are free.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torchrl.modules import NormalParamExtractor

from marl_uav.models.encoders import Activation, make_activation, mlp

__all__ = [
    "ActorNet",
    "CentralisedQNet",
    "CentralisedValueNet",
    "DeterministicHead",
    "QNet",
    "ValueNet",
]


def _out_dim(encoder: nn.Module) -> int:
    out_dim = getattr(encoder, "out_dim", None)
    if not isinstance(out_dim, int):
        raise TypeError(f"encoder {type(encoder).__name__} must have an int attribute out_dim")
    return out_dim


class ActorNet(nn.Module):
    """Gaussian policy head on an encoder: ``(loc, scale)`` for a ``TanhNormal``.

    Args:
        encoder: module with ``out_dim`` mapping the inputs to features.
        action_dim: action size.
        hidden_sizes: hidden layers of the head after the encoder.
        activation: activation name or class of the head.
        detach_encoder: stop the actor's gradient at the encoder output, for an encoder shared
            with (and trained by) the critic, as in SAC-AE / DrQ.
        scale_mapping: ``NormalParamExtractor`` mapping of the raw scale (softplus by default).
        scale_lb: lower bound of the scale.
    """

    def __init__(
        self,
        encoder: nn.Module,
        action_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        activation: Activation = "relu",
        detach_encoder: bool = False,
        scale_mapping: str = "biased_softplus_1.0",
        scale_lb: float = 1e-4,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.action_dim = action_dim
        self.detach_encoder = detach_encoder
        self.head = mlp(_out_dim(encoder), hidden_sizes, 2 * action_dim, activation)
        self.param_extractor = NormalParamExtractor(scale_mapping=scale_mapping, scale_lb=scale_lb)

    def forward(self, *encoder_inputs: Tensor) -> tuple[Tensor, Tensor]:
        """Maps the encoder inputs to ``loc, scale``, each ``(..., action_dim)``."""
        features = self.encoder(*encoder_inputs)
        if self.detach_encoder:
            features = features.detach()
        return self.param_extractor(self.head(features))


class QNet(nn.Module):
    """Per-agent critic ``Q(encoder(obs), action)``.

    Args:
        encoder: module with ``out_dim`` mapping the observation inputs to features.
        action_dim: action size.
        hidden_sizes: hidden layers of the head on ``[features, action]``.
        n_outputs: output size (1 for SAC/TD3, the number of quantiles for TQC).
        activation: activation name or class of the head.
        layer_norm: a ``LayerNorm`` before each hidden activation of the head.
    """

    def __init__(
        self,
        encoder: nn.Module,
        action_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        n_outputs: int = 1,
        activation: Activation = "relu",
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.action_dim = action_dim
        self.n_outputs = n_outputs
        self.head = mlp(
            _out_dim(encoder) + action_dim, hidden_sizes, n_outputs, activation, layer_norm
        )

    def forward(self, *inputs: Tensor) -> Tensor:
        """Computes Q.

        Args:
            *inputs: the encoder inputs, then ``action (..., action_dim)``.

        Returns:
            ``(..., n_outputs)`` values.
        """
        *encoder_inputs, action = inputs
        features = self.encoder(*encoder_inputs)
        return self.head(torch.cat([features, action], dim=-1))


class CentralisedQNet(nn.Module):
    """Centralised critic: each agent's Q from the global state and the joint action.

    The agent id enters as a learned per-agent vector added to the first hidden layer, which is
    the same function as concatenating a one-hot id to the input, without repeating the state
    and joint action for every agent in the first (largest) matmul.

    Args:
        state_dim: size of the global state (ignored when ``state_encoder`` is given, whose
            ``out_dim`` is used instead).
        action_dim: action size of one agent.
        n_agents: number of agents.
        hidden_sizes: hidden layers (at least one: the agent id enters the first).
        n_outputs: output size per agent (1, or the number of TQC quantiles).
        activation: activation name or class.
        state_encoder: optional encoder of the state inputs (e.g. a ``TLAEncoder`` over a state
            window); without one the state is used as it is.
        layer_norm: a ``LayerNorm`` before each hidden activation.
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        n_agents: int,
        hidden_sizes: Sequence[int] = (256, 256),
        n_outputs: int = 1,
        activation: Activation = "relu",
        state_encoder: nn.Module | None = None,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        if not hidden_sizes:
            raise ValueError("CentralisedQNet needs at least one hidden layer for the agent id")
        self.action_dim = action_dim
        self.n_agents = n_agents
        self.n_outputs = n_outputs
        self.state_encoder = state_encoder
        feature_dim = state_dim if state_encoder is None else _out_dim(state_encoder)
        self.joint_layer = nn.Linear(feature_dim + n_agents * action_dim, hidden_sizes[0])
        self.agent_embedding = nn.Parameter(torch.zeros(n_agents, hidden_sizes[0]))
        nn.init.normal_(self.agent_embedding, std=hidden_sizes[0] ** -0.5)
        self.joint_norm = nn.LayerNorm(hidden_sizes[0]) if layer_norm else nn.Identity()
        self.activation = make_activation(activation)
        self.head = mlp(hidden_sizes[0], hidden_sizes[1:], n_outputs, activation, layer_norm)

    def forward(self, *inputs: Tensor) -> Tensor:
        """Computes every agent's Q.

        Args:
            *inputs: the state (``(..., state_dim)``, or the state encoder's inputs), then the
                joint action ``(..., n_agents, action_dim)``.

        Returns:
            ``(..., n_agents, n_outputs)`` values.
        """
        *state_inputs, actions = inputs
        if actions.shape[-2:] != (self.n_agents, self.action_dim):
            raise ValueError(
                f"expected actions (..., {self.n_agents}, {self.action_dim}), "
                f"got {tuple(actions.shape)}"
            )
        if self.state_encoder is not None:
            state = self.state_encoder(*state_inputs)
        elif len(state_inputs) == 1:
            state = state_inputs[0]
        else:
            raise ValueError(f"expected (state, actions), got {len(inputs)} inputs")
        joint = self.joint_layer(torch.cat([state, actions.flatten(-2)], dim=-1))
        hidden = self.activation(self.joint_norm(joint.unsqueeze(-2) + self.agent_embedding))
        return self.head(hidden)


class DeterministicHead(nn.Module):
    """TD3's deterministic actor head on an encoder: the pre-tanh action ``(..., out_dim)``.

    Args:
        encoder: module with ``out_dim`` mapping the inputs to features.
        hidden_sizes: hidden layers of the head after the encoder.
        out_dim: output size (the action size).
        activation: activation name or class of the head.
        detach_encoder: stop the gradient at the encoder output (a shared encoder).
    """

    def __init__(
        self,
        encoder: nn.Module,
        hidden_sizes: Sequence[int],
        out_dim: int,
        activation: Activation = "relu",
        detach_encoder: bool = False,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.detach = detach_encoder
        self.head = mlp(_out_dim(encoder), hidden_sizes, out_dim, activation)

    def forward(self, *inputs: Tensor) -> Tensor:
        features = self.encoder(*inputs)
        return self.head(features.detach() if self.detach else features)


class ValueNet(nn.Module):
    """Per-agent state value ``V(encoder(obs))``: PPO's critic, ``(..., 1)``.

    Args:
        encoder: module with ``out_dim`` mapping the inputs to features.
        hidden_sizes: hidden layers of the head after the encoder.
        activation: activation name or class of the head.
    """

    def __init__(
        self, encoder: nn.Module, hidden_sizes: Sequence[int], activation: Activation = "relu"
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.head = mlp(_out_dim(encoder), hidden_sizes, 1, activation)

    def forward(self, *inputs: Tensor) -> Tensor:
        return self.head(self.encoder(*inputs))


class CentralisedValueNet(nn.Module):
    """Every agent's state value from the global state (MAPPO's critic): ``(..., n_agents, 1)``.

    Args:
        state_dim: size of the global state.
        n_agents: number of agents.
        hidden_sizes: hidden layers.
        activation: activation name or class.
    """

    def __init__(
        self,
        state_dim: int,
        n_agents: int,
        hidden_sizes: Sequence[int],
        activation: Activation = "relu",
    ) -> None:
        super().__init__()
        self.head = mlp(state_dim, hidden_sizes, n_agents, activation)

    def forward(self, state: Tensor) -> Tensor:
        return self.head(state).unsqueeze(-1)
