"""TensorDict modules of the policies and critics, built from ``ModelConfig``.

Keys: an agent reads ``("uav", "observation")`` (MLP encoder) or ``("uav", "obs_window")``
with the root ``step_count`` (TLA encoder, ``CatFrames`` layout ``(..., n_agents, n * obs)``).
With a shared encoder the features go to ``("uav", "embedding")`` and both the actor head
and the critics read them; the actor reads them detached (SAC-AE / DrQ): the critic loss
trains the encoder.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import NestedKey
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import Tensor, nn
from torchrl.modules import ProbabilisticActor, TanhDelta, TanhNormal

from marl_uav.core.config import ScenarioConfig
from marl_uav.models import ActorNet, CentralisedQNet, MLPEncoder, QNet, TLAEncoder
from marl_uav.training.config import ModelConfig
from marl_uav.training.replay import OBS, STEP, WINDOW, window_mask

ACTION = ("uav", "action")
EMBEDDING = ("uav", "embedding")
ACTION_DIM = 2


class WindowEncoder(nn.Module):
    """``TLAEncoder`` on the ``CatFrames`` layout ``(..., U, n * D)`` and ``step_count``."""

    def __init__(self, encoder: TLAEncoder) -> None:
        super().__init__()
        self.encoder = encoder
        self.out_dim = encoder.out_dim

    def forward(self, obs_window: Tensor, step_count: Tensor) -> Tensor:
        window = obs_window.unflatten(-1, (self.encoder.window, self.encoder.obs_dim))
        mask = window_mask(step_count.unsqueeze(-2), self.encoder.window)
        return self.encoder(window, mask.expand(window.shape[:-1]))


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


@dataclass
class Networks:
    """What an algorithm trains. ``encoder`` is set only for a shared encoder."""

    policy: TensorDictSequential  # exploration policy: (encoder) + actor
    actor: ProbabilisticActor  # what the loss calls
    critic: TensorDictModule
    encoder: TensorDictModule | None
    observation_keys: list[NestedKey]  # what the actor and critics read, in order


def observation_keys(model: ModelConfig) -> list[NestedKey]:
    return [OBS] if model.encoder == "mlp" else [WINDOW, STEP]


def make_encoder(model: ModelConfig, scenario: ScenarioConfig) -> nn.Module:
    """A fresh encoder of one agent's observation (``MLPEncoder`` or windowed ``TLAEncoder``),
    followed by the agent's one-hot index with ``model.agent_id``."""
    if model.encoder == "mlp":
        encoder: nn.Module = MLPEncoder(scenario.obs_dim, model.mlp_hidden, model.activation)
    else:
        tla = TLAEncoder(
            scenario.obs_dim, model.hidden_size, model.window, model.layer_norm,
            model.attention, activation=model.activation,
        )  # fmt: skip
        encoder = WindowEncoder(tla)
    return WithAgentId(encoder, scenario.n_uav) if model.agent_id else encoder


def tanh_normal_actor(module: TensorDictModule, action_spec: object) -> ProbabilisticActor:
    """A ``TanhNormal`` policy on ``module``'s ``("uav", "loc" / "scale")``, with log-probs."""
    return ProbabilisticActor(
        module,
        in_keys=[("uav", "loc"), ("uav", "scale")],
        out_keys=[ACTION],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
        log_prob_key=("uav", "action_log_prob"),
    )


def build_networks(
    model: ModelConfig,
    scenario: ScenarioConfig,
    action_spec: object,
    stochastic: bool = True,
    n_outputs: int = 1,
    device: str | torch.device = "cpu",
) -> Networks:
    """Actor and critic modules with one set of parameters shared by all UAVs.

    Args:
        model: network settings.
        scenario: observation and state sizes.
        action_spec: the env's ``("uav", "action")`` spec (bounds of the Tanh distribution).
        stochastic: ``TanhNormal`` policy (SAC, TQC) or deterministic ``TanhDelta`` (TD3).
        n_outputs: critic outputs per agent (TQC: quantiles).
        device: parameter device.
    """
    keys = observation_keys(model)
    shared = model.uses_shared_encoder
    encoder_module = None
    if shared:
        encoder = make_encoder(model, scenario)
        encoder_module = TensorDictModule(encoder, in_keys=keys, out_keys=[EMBEDDING])
        actor_keys: list[NestedKey] = [EMBEDDING]
        actor_encoder: nn.Module = Identity(encoder.out_dim)
    else:
        actor_keys = keys
        actor_encoder = make_encoder(model, scenario)

    out = 2 * ACTION_DIM if stochastic else ACTION_DIM
    if stochastic:
        head = ActorNet(
            actor_encoder, ACTION_DIM, model.actor_hidden, model.activation, detach_encoder=shared
        )
        actor_td = TensorDictModule(
            head, in_keys=actor_keys, out_keys=[("uav", "loc"), ("uav", "scale")]
        )
        actor = tanh_normal_actor(actor_td, action_spec)
    else:
        head = DeterministicHead(actor_encoder, model, detach=shared, out=out)
        actor_td = TensorDictModule(head, in_keys=actor_keys, out_keys=[("uav", "param")])
        actor = ProbabilisticActor(
            actor_td,
            in_keys=[("uav", "param")],
            out_keys=[ACTION],
            spec=action_spec,
            distribution_class=TanhDelta,
            # safe=False: no log-prob to guard, and the safe tanh does not compile
            distribution_kwargs={
                "low": -torch.ones(ACTION_DIM),
                "high": torch.ones(ACTION_DIM),
                "safe": False,
            },
        )

    if model.centralised_critic:
        critic_net = CentralisedQNet(
            scenario.state_dim, ACTION_DIM, scenario.n_uav, model.critic_hidden, n_outputs,
            model.activation, layer_norm=model.critic_layer_norm,
        )  # fmt: skip
        critic_keys: list[NestedKey] = ["state", ACTION]
    else:
        critic_encoder = (
            Identity(encoder_module.module.out_dim) if shared else make_encoder(model, scenario)
        )
        critic_net = QNet(
            critic_encoder,
            ACTION_DIM,
            model.critic_hidden,
            n_outputs,
            model.activation,
            layer_norm=model.critic_layer_norm,
        )
        critic_keys = [*(actor_keys if shared else keys), ACTION]
    critic = TensorDictModule(
        critic_net, in_keys=critic_keys, out_keys=[("uav", "state_action_value")]
    )
    policy = TensorDictSequential(encoder_module, actor) if shared else TensorDictSequential(actor)
    nets = Networks(
        policy=policy, actor=actor, critic=critic, encoder=encoder_module, observation_keys=keys
    )
    for module in (nets.policy, nets.critic):
        module.to(device)
    return nets


class DeterministicHead(nn.Module):
    """TD3's deterministic actor head (pre-tanh action) on an encoder."""

    def __init__(self, encoder: nn.Module, model: ModelConfig, detach: bool, out: int) -> None:
        super().__init__()
        from marl_uav.models import mlp

        self.encoder = encoder
        self.detach = detach
        self.head = mlp(encoder.out_dim, model.actor_hidden, out, model.activation)

    def forward(self, *inputs: Tensor) -> Tensor:
        features = self.encoder(*inputs)
        return self.head(features.detach() if self.detach else features)


# --------------------------------------------------------------------------- on-policy (PPO)
STATE_VALUE = ("uav", "state_value")


class ValueNet(nn.Module):
    """Per-agent state value ``V(encoder(obs))``: PPO's critic, ``(..., 1)``."""

    def __init__(self, encoder: nn.Module, model: ModelConfig) -> None:
        super().__init__()
        from marl_uav.models import mlp

        self.encoder = encoder
        self.head = mlp(encoder.out_dim, model.critic_hidden, 1, model.activation)

    def forward(self, *inputs: Tensor) -> Tensor:
        return self.head(self.encoder(*inputs))


class CentralisedValueNet(nn.Module):
    """Every agent's state value from the global state (MAPPO's critic): ``(..., n_agents, 1)``."""

    def __init__(self, state_dim: int, n_agents: int, model: ModelConfig) -> None:
        super().__init__()
        from marl_uav.models import mlp

        self.head = mlp(state_dim, model.critic_hidden, n_agents, model.activation)

    def forward(self, state: Tensor) -> Tensor:
        return self.head(state).unsqueeze(-1)


@dataclass
class ActorCritic:
    """PPO's networks. ``encoder`` is set when the actor and the value share one trunk."""

    policy: ProbabilisticActor  # what the collector runs and ClipPPOLoss trains
    value: TensorDictModule  # writes ("uav", "state_value") (..., n_agents, 1)
    encoder: TensorDictModule | None
    observation_keys: list[NestedKey]


def build_actor_critic(
    model: ModelConfig,
    scenario: ScenarioConfig,
    action_spec: object,
    device: str | torch.device = "cpu",
) -> ActorCritic:
    """A ``TanhNormal`` policy returning its log-prob and a state-value network, for PPO.

    Parameters are shared by all UAVs. With ``model.shared_encoder`` and the TLA encoder, the
    actor and the value run one encoder trunk that the whole PPO loss trains (the classic
    shared actor-critic; unlike the off-policy algorithms, nothing is detached). Otherwise
    each has its own encoder. ``model.centralised_critic`` gives the value the global state
    instead (MAPPO), and the actor its own encoder.

    Args:
        model: network settings.
        scenario: observation and state sizes.
        action_spec: the env's ``("uav", "action")`` spec.
        device: parameter device.
    """
    keys = observation_keys(model)
    shared = model.uses_shared_encoder
    encoder_module = None
    if shared:
        encoder = make_encoder(model, scenario)
        encoder_module = TensorDictModule(encoder, in_keys=keys, out_keys=[EMBEDDING])
        actor_net = ActorNet(Identity(encoder.out_dim), ACTION_DIM, model.actor_hidden,
                             model.activation)  # fmt: skip
        head = TensorDictModule(
            actor_net, in_keys=[EMBEDDING], out_keys=[("uav", "loc"), ("uav", "scale")]
        )
        actor_module: TensorDictModule = TensorDictSequential(encoder_module, head)
        value_head = TensorDictModule(
            ValueNet(Identity(encoder.out_dim), model), in_keys=[EMBEDDING], out_keys=[STATE_VALUE]
        )
        value: TensorDictModule = TensorDictSequential(encoder_module, value_head)
    else:
        actor_net = ActorNet(make_encoder(model, scenario), ACTION_DIM, model.actor_hidden,
                             model.activation)  # fmt: skip
        actor_module = TensorDictModule(
            actor_net, in_keys=keys, out_keys=[("uav", "loc"), ("uav", "scale")]
        )
        if model.centralised_critic:
            value_net: nn.Module = CentralisedValueNet(scenario.state_dim, scenario.n_uav, model)
            value = TensorDictModule(value_net, in_keys=["state"], out_keys=[STATE_VALUE])
        else:
            value_net = ValueNet(make_encoder(model, scenario), model)
            value = TensorDictModule(value_net, in_keys=keys, out_keys=[STATE_VALUE])
    policy = tanh_normal_actor(actor_module, action_spec)
    policy.to(device)
    value.to(device)
    return ActorCritic(policy=policy, value=value, encoder=encoder_module, observation_keys=keys)
