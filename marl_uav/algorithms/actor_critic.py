"""TensorDict modules of the policies and critics, built from ``ModelConfig``.

Keys (``marl_uav.envs.keys``): an agent reads ``OBSERVATION`` (MLP encoder) or ``WINDOW``
with the root ``WINDOW_MASK`` (TLA encoder, the layout of ``marl_uav.envs.window``). With a
shared encoder the features go to ``EMBEDDING`` and both the actor head and the critics
read them; the actor reads them detached (SAC-AE / DrQ): the critic loss trains the encoder.
The networks themselves are in ``marl_uav.models``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import NestedKey
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import ProbabilisticActor, TanhDelta, TanhNormal

from marl_uav.algorithms.config import ModelConfig
from marl_uav.core.config import ScenarioConfig
from marl_uav.envs.keys import (
    ACTION,
    EMBEDDING,
    LOC,
    LOG_PROB,
    OBSERVATION,
    PARAM,
    SCALE,
    STATE,
    STATE_ACTION_VALUE,
    STATE_VALUE,
    WINDOW,
    WINDOW_MASK,
)
from marl_uav.models import (
    ActorNet,
    CentralisedQNet,
    CentralisedValueNet,
    DeterministicHead,
    Identity,
    MLPEncoder,
    QNet,
    SetEncoder,
    SetTLAEncoder,
    TLAEncoder,
    ValueNet,
    WindowEncoder,
    WithAgentId,
)
from marl_uav.models.set_encoder import normalised_comm_radius
from marl_uav.models.set_value import CentralisedSetValueNet

ACTION_DIM = 2
# Target actions are clamped this far inside the tanh's open interval before their
# log-likelihood (a planner's action may sit on the bound, where it is -inf).
ACTION_EPS = 1e-3


@dataclass
class Networks:
    """What an algorithm trains. ``encoder`` is set only for a shared encoder."""

    policy: TensorDictSequential  # exploration policy: (encoder) + actor
    actor: ProbabilisticActor  # what the loss calls
    critic: TensorDictModule
    encoder: TensorDictModule | None
    observation_keys: list[NestedKey]  # what the actor and critics read, in order


def observation_keys(model: ModelConfig) -> list[NestedKey]:
    return [OBSERVATION] if model.encoder == "mlp" else [WINDOW, WINDOW_MASK]


def make_encoder(model: ModelConfig, scenario: ScenarioConfig) -> nn.Module:
    """A fresh encoder of one agent's observation, followed by the agent's one-hot index with
    ``model.agent_id``.

    ``model.encoder`` picks the current observation (mlp) or a window (tla);
    ``model.obs_encoder`` how one observation is read: ``MLPEncoder`` / ``TLAEncoder`` on the
    flat vector, or ``SetEncoder`` / ``SetTLAEncoder`` on its sets (output
    ``mlp_hidden[-1]`` / ``hidden_size`` wide, like the flat ones).
    """
    if model.obs_encoder == "set":
        options = {
            "embed_dim": model.set_embed_dim,
            "pooling": model.set_pooling,
            "activation": model.activation,
        }
        if model.encoder == "mlp":
            encoder: nn.Module = SetEncoder.from_scenario(
                scenario, out_dim=model.mlp_hidden[-1], **options
            )
        else:
            encoder = WindowEncoder(
                SetTLAEncoder.from_scenario(
                    scenario,
                    hidden_size=model.hidden_size,
                    window=model.window,
                    layer_norm=model.layer_norm,
                    attention=model.attention,
                    **options,
                )
            )
    elif model.encoder == "mlp":
        encoder = MLPEncoder(scenario.obs_dim, model.mlp_hidden, model.activation)
    else:
        tla = TLAEncoder(
            scenario.obs_dim,
            model.hidden_size,
            model.window,
            model.layer_norm,
            model.attention,
            activation=model.activation,
        )
        encoder = WindowEncoder(tla)
    return WithAgentId(encoder, scenario.n_uav) if model.agent_id else encoder


def shared_encoder(model: ModelConfig, scenario: ScenarioConfig) -> TensorDictModule | None:
    """The encoder trunk the actor and the critics (or PPO's value) share with
    ``model.shared_encoder``, writing ``EMBEDDING``; ``None`` when each has its own."""
    if not model.uses_shared_encoder:
        return None
    encoder = make_encoder(model, scenario)
    return TensorDictModule(encoder, in_keys=observation_keys(model), out_keys=[EMBEDDING])


def resize_networks(module: nn.Module, scenario: ScenarioConfig) -> None:
    """Make every set module under ``module`` (``SetEncoder``, ``CentralisedSetValueNet``)
    read ``scenario``'s sizes from now on, with the same weights (training across sizes).

    Raises:
        ValueError: ``module`` holds an encoder sized by the scenario (a flat one, an agent
            one-hot) whose size would change.
    """
    for part in module.modules():
        if isinstance(part, (SetEncoder, CentralisedSetValueNet)):
            part.resize(scenario)
        elif isinstance(part, WithAgentId) and part.n_agents != scenario.n_uav:
            raise ValueError(f"model.agent_id fixes n_uav={part.n_agents}: cannot resize")
        elif isinstance(part, (MLPEncoder, TLAEncoder)) and part.obs_dim != scenario.obs_dim:
            raise ValueError(
                f"{type(part).__name__} is sized by n_uav and n_sn (model.obs_encoder=flat): "
                "cannot resize"
            )


def tanh_normal_actor(module: TensorDictModule, action_spec: object) -> ProbabilisticActor:
    """A ``TanhNormal`` policy on ``module``'s ``LOC`` / ``SCALE``, with log-probs."""
    return ProbabilisticActor(
        module,
        in_keys=[LOC, SCALE],
        out_keys=[ACTION],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
        log_prob_key=LOG_PROB,
    )


def tanh_normal_log_prob(dist: TanhNormal, action: torch.Tensor) -> torch.Tensor:
    """The log-likelihood of each target ``action`` (a teacher's, clamped inside the tanh's
    interval) under a ``TanhNormal`` policy's ``dist``."""
    return dist.log_prob(action.clamp(-1.0 + ACTION_EPS, 1.0 - ACTION_EPS))


def tanh_normal_nll(dist: TanhNormal, action: torch.Tensor) -> torch.Tensor:
    """The mean negative log-likelihood of target ``action`` s (a teacher's) under a
    ``TanhNormal`` policy's ``dist``: DAgger's loss and the fine-tunes' behaviour cloning."""
    return -tanh_normal_log_prob(dist, action).mean()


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
        action_spec: the env's ``ACTION`` spec (bounds of the Tanh distribution).
        stochastic: ``TanhNormal`` policy (SAC, TQC) or deterministic ``TanhDelta`` (TD3).
        n_outputs: critic outputs per agent (TQC: quantiles).
        device: parameter device.
    """
    keys = observation_keys(model)
    encoder_module = shared_encoder(model, scenario)
    shared = encoder_module is not None
    if shared:
        actor_keys: list[NestedKey] = [EMBEDDING]
        actor_encoder: nn.Module = Identity(encoder_module.module.out_dim)
    else:
        actor_keys = keys
        actor_encoder = make_encoder(model, scenario)

    out = 2 * ACTION_DIM if stochastic else ACTION_DIM
    if stochastic:
        head = ActorNet(
            actor_encoder, ACTION_DIM, model.actor_hidden, model.activation, detach_encoder=shared
        )
        actor_td = TensorDictModule(head, in_keys=actor_keys, out_keys=[LOC, SCALE])
        actor = tanh_normal_actor(actor_td, action_spec)
    else:
        head = DeterministicHead(
            actor_encoder, model.actor_hidden, out, model.activation, detach_encoder=shared
        )
        actor_td = TensorDictModule(head, in_keys=actor_keys, out_keys=[PARAM])
        actor = ProbabilisticActor(
            actor_td,
            in_keys=[PARAM],
            out_keys=[ACTION],
            spec=action_spec,
            distribution_class=TanhDelta,
            # safe=False: no log-prob to guard, and the safe tanh does not compile
            distribution_kwargs={
                "low": -torch.ones(ACTION_DIM, device=device),
                "high": torch.ones(ACTION_DIM, device=device),
                "safe": False,
            },
        )

    if model.centralised_critic:
        critic_net = CentralisedQNet(
            scenario.state_dim,
            ACTION_DIM,
            scenario.n_uav,
            model.critic_hidden,
            n_outputs,
            model.activation,
            layer_norm=model.critic_layer_norm,
        )
        critic_keys: list[NestedKey] = [STATE, ACTION]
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
    critic = TensorDictModule(critic_net, in_keys=critic_keys, out_keys=[STATE_ACTION_VALUE])
    policy = TensorDictSequential(encoder_module, actor) if shared else TensorDictSequential(actor)
    nets = Networks(
        policy=policy, actor=actor, critic=critic, encoder=encoder_module, observation_keys=keys
    )
    for module in (nets.policy, nets.critic):
        module.to(device)
    return nets


def make_centralised_value(model: ModelConfig, scenario: ScenarioConfig) -> nn.Module:
    """MAPPO's value: every UAV's from the global state, read once. A flat MLP on the state
    vector (sized by ``n_sn``), or with ``model.obs_encoder=set`` the state as an SN set and a
    UAV set (``CentralisedSetValueNet``: any layout and size, like the set actor)."""
    if model.obs_encoder == "set":
        return CentralisedSetValueNet(
            scenario.n_uav,
            normalised_comm_radius(scenario),
            embed_dim=model.set_embed_dim,
            hidden_sizes=model.critic_hidden,
            activation=model.activation,
        )
    return CentralisedValueNet(
        scenario.state_dim, scenario.n_uav, model.critic_hidden, model.activation
    )


@dataclass
class ActorCritic:
    """PPO's networks. ``encoder`` is set when the actor and the value share one trunk."""

    policy: ProbabilisticActor  # what the collector runs and ClipPPOLoss trains
    value: TensorDictModule  # writes STATE_VALUE (..., n_agents, 1)
    encoder: TensorDictModule | None
    observation_keys: list[NestedKey]


def build_actor_critic(
    model: ModelConfig,
    scenario: ScenarioConfig,
    action_spec: object,
    device: str | torch.device = "cpu",
    value_key: NestedKey = STATE_VALUE,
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
        action_spec: the env's ``ACTION`` spec.
        device: parameter device.
        value_key: where the value network writes (``NORMALISED_VALUE`` under value
            normalisation, which then maps it to ``STATE_VALUE``).
    """
    keys = observation_keys(model)
    encoder_module = shared_encoder(model, scenario)
    if encoder_module is not None:
        encoder = encoder_module.module
        actor_net = ActorNet(
            Identity(encoder.out_dim), ACTION_DIM, model.actor_hidden, model.activation
        )
        head = TensorDictModule(actor_net, in_keys=[EMBEDDING], out_keys=[LOC, SCALE])
        actor_module: TensorDictModule = TensorDictSequential(encoder_module, head)
        value_head = TensorDictModule(
            ValueNet(Identity(encoder.out_dim), model.critic_hidden, model.activation),
            in_keys=[EMBEDDING],
            out_keys=[value_key],
        )
        value: TensorDictModule = TensorDictSequential(encoder_module, value_head)
    else:
        actor_net = ActorNet(
            make_encoder(model, scenario), ACTION_DIM, model.actor_hidden, model.activation
        )
        actor_module = TensorDictModule(actor_net, in_keys=keys, out_keys=[LOC, SCALE])
        if model.centralised_critic:
            value_net: nn.Module = make_centralised_value(model, scenario)
            value = TensorDictModule(value_net, in_keys=[STATE], out_keys=[value_key])
        else:
            value_net = ValueNet(
                make_encoder(model, scenario), model.critic_hidden, model.activation
            )
            value = TensorDictModule(value_net, in_keys=keys, out_keys=[value_key])
    policy = tanh_normal_actor(actor_module, action_spec)
    policy.to(device)
    value.to(device)
    return ActorCritic(policy=policy, value=value, encoder=encoder_module, observation_keys=keys)
