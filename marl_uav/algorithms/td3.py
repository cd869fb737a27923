"""TD3: TorchRL's ``TD3Loss`` on a deterministic (``TanhDelta``) actor shared by all UAVs.

The three ingredients of Fujimoto et al. (2018):

* clipped double Q (twin critics, the minimum in the target);
* target policy smoothing: clipped Gaussian noise on the target action (``policy_noise``,
  ``noise_clip``, done inside ``TD3Loss``);
* delayed actor and target updates: one every ``policy_delay`` critic steps
  (the ``actor_step_due`` hook of ``Algorithm``'s step).

Exploration adds Gaussian noise to the actor's action while collecting (TorchRL's
``AdditiveGaussianModule`` appended to the policy); it is inactive under
``set_exploration_type(DETERMINISTIC)``, which evaluation uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs import EnvBase
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import LossModule, TD3Loss

from marl_uav.algorithms.actor_critic import Networks
from marl_uav.algorithms.base import Losses
from marl_uav.algorithms.capabilities import BuildContext
from marl_uav.algorithms.config import ModelConfig
from marl_uav.algorithms.off_policy import OffPolicyAlgorithm, OffPolicyConfig
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.checks import check_positive
from marl_uav.core.config import ScenarioConfig
from marl_uav.envs.keys import ACTION, EMBEDDING


@dataclass
class TD3Config(OffPolicyConfig):
    """TD3 hyperparameters."""

    # std of the Gaussian exploration noise added to collected actions (actions in [-1, 1])
    exploration_sigma: float = 0.1
    # std of the target policy smoothing noise
    policy_noise: float = 0.2
    # the smoothing noise is clipped to [-noise_clip, noise_clip]
    noise_clip: float = 0.5
    # critic steps per actor (and target) step
    policy_delay: int = 2
    # critics in the ensemble (twin Q)
    num_qvalue_nets: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("algorithm", "exploration_sigma", self.exploration_sigma, allow_zero=True)
        check_positive("algorithm", "policy_noise", self.policy_noise, allow_zero=True)
        check_positive("algorithm", "noise_clip", self.noise_clip, allow_zero=True)
        check_positive("algorithm", "policy_delay", self.policy_delay)
        check_positive("algorithm", "num_qvalue_nets", self.num_qvalue_nets)


class PassThrough(nn.Module):
    """Returns its inputs (to make a TensorDictModule carry keys along)."""

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor | tuple[torch.Tensor, ...]:
        return inputs[0] if len(inputs) == 1 else inputs


def per_agent_action_spec(action_spec: Any) -> Any:
    """The ``(n_agents, action_dim)`` spec of one env from the batched env's spec."""
    while len(action_spec.shape) > 2:
        action_spec = action_spec[0]
    return action_spec


@register_algorithm("td3", TD3Config)
class TD3(OffPolicyAlgorithm):
    """Twin delayed DDPG with parameters shared by all UAVs."""

    stochastic = False
    critic_loss_keys = ("loss_qvalue",)
    actor_loss_keys = ("loss_actor",)

    def __init__(
        self,
        cfg: TD3Config,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: EnvBase,
        device: str | torch.device,
        *,
        context: BuildContext | None = None,
    ) -> None:
        super().__init__(cfg, model, scenario, env, device, context=context)
        spec = per_agent_action_spec(env.full_action_spec[ACTION])
        self.exploration = AdditiveGaussianModule(
            spec=spec,
            sigma_init=float(cfg.exploration_sigma),
            sigma_end=float(cfg.exploration_sigma),
            annealing_num_steps=1,
            action_key=ACTION,
            device=self.device,
        )
        self._exploration_policy = TensorDictSequential(self.nets.policy, self.exploration)

    def make_loss(self, nets: Networks, action_spec: Any) -> LossModule:
        cfg: TD3Config = self.cfg
        spec = per_agent_action_spec(action_spec)
        low, high = spec.space.low[0], spec.space.high[0]  # (action_dim,): broadcasts
        # TD3Loss gives the target critic only the actor's inputs and outputs of the next
        # state; a centralised critic's "state" rides along through the actor.
        extra = [k for k in nets.critic.in_keys if k not in (*nets.actor.in_keys, ACTION)]
        actor = nets.actor
        if extra:
            actor = TensorDictSequential(
                nets.actor, TensorDictModule(PassThrough(), in_keys=extra, out_keys=extra)
            )
        return TD3Loss(
            actor,
            nets.critic,
            bounds=(low.to(self.device), high.to(self.device)),
            num_qvalue_nets=cfg.num_qvalue_nets,
            policy_noise=cfg.policy_noise,
            noise_clip=cfg.noise_clip,
            loss_function="l2",
        )

    @property
    def policy(self) -> TensorDictModule:
        return self._exploration_policy

    def actor_step_due(self) -> bool:
        """One actor (and target) step every ``policy_delay`` critic steps."""
        return self.updates % self.cfg.policy_delay == 0

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        actor_view = sample
        if self.nets.encoder is not None:
            with torch.no_grad():
                self.target_encoder(sample.get("next"))
            self.nets.encoder(sample)
            actor_view = sample.clone(False)
            actor_view.set(EMBEDDING, sample.get(EMBEDDING).detach())
        loss_qvalue, _ = self.loss.value_loss(sample)
        losses = {"loss_qvalue": loss_qvalue}
        if step_actor:
            # The critic parameters enter the actor loss detached (TD3Loss), so one
            # optimiser step updates each network with its own loss only.
            losses["loss_actor"], _ = self.loss.actor_loss(actor_view)
        return losses, {}
