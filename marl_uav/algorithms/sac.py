"""SAC and the paper's SAC-TLA (SAC on the temporal LNGRU + attention encoder).

Both are TorchRL's ``SACLoss`` (v2: twin Q, no value net) with automatic entropy tuning;
they differ only in the model they default to (``conf/algorithm/sac.yaml`` picks
``model: mlp``, ``sac_tla.yaml`` picks ``model: tla``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tensordict import TensorDictBase
from torchrl.objectives import LossModule, SACLoss

from marl_uav.algorithms.actor_critic import ACTION_DIM, Networks
from marl_uav.algorithms.base import Losses
from marl_uav.algorithms.off_policy import OffPolicyAlgorithm, OffPolicyConfig
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.checks import check_positive


@dataclass
class SACConfig(OffPolicyConfig):
    """SAC hyperparameters: the base of every soft actor-critic config (TQC's, an ensemble's
    from outside the package), whose defaults such a subclass inherits."""

    # initial entropy coefficient
    alpha_init: float = 0.01
    # target entropy per agent; null means -action_dim
    target_entropy: float | None = None
    # critics in the ensemble
    num_qvalue_nets: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("algorithm", "num_qvalue_nets", self.num_qvalue_nets)

    @property
    def entropy_target(self) -> float:
        """The target entropy per agent the loss tunes alpha to: ``target_entropy``, or
        ``-action_dim`` when it is null."""
        return -float(ACTION_DIM) if self.target_entropy is None else self.target_entropy


class SACAlgorithm(OffPolicyAlgorithm):
    critic_loss_keys = ("loss_qvalue",)
    actor_loss_keys = ("loss_actor", "loss_alpha")

    def make_loss(self, nets: Networks, action_spec: Any) -> LossModule:
        cfg: SACConfig = self.cfg
        return SACLoss(
            nets.actor,
            nets.critic,
            num_qvalue_nets=cfg.num_qvalue_nets,
            alpha_init=cfg.alpha_init,
            target_entropy=cfg.entropy_target,
            loss_function="l2",
        )

    def _shared_encoder_losses(self, sample: TensorDictBase) -> Losses:
        return soft_actor_critic_losses(self.loss, *self._shared_encoder_views(sample))


def soft_actor_critic_losses(
    loss: SACLoss, critic_view: TensorDictBase, actor_view: TensorDictBase
) -> Losses:
    """SAC-family losses (``SACLoss`` or its subclass ``TQCLoss``) from their parts, each
    computed once: the Q loss on the critic's view, the actor and entropy losses on the
    actor's detached view."""
    loss_q, _ = loss.qvalue_v2_loss(critic_view)
    loss_actor, meta = loss.actor_loss(actor_view)
    loss_alpha = loss.alpha_loss(meta["log_prob"])
    losses = {
        "loss_qvalue": loss_q.mean(),
        "loss_actor": loss_actor.mean(),
        "loss_alpha": loss_alpha.mean(),
    }
    alpha = loss.log_alpha.detach().exp()  # what the loss weighs the entropy with
    return losses, {"alpha": alpha, "entropy": -meta["log_prob"].mean()}


@register_algorithm("sac", SACConfig)
class SAC(SACAlgorithm):
    """Soft actor-critic with parameters shared by all UAVs (the paper's SAC baseline)."""


@register_algorithm("sac_critic_ln", SACConfig)
class SACCriticLN(SACAlgorithm):
    """SAC whose Q heads have SAC-TLA's layer norm (``model=mlp_ln``): a control row."""


@register_algorithm("sac_tla", SACConfig)
class SACTLA(SACAlgorithm):
    """SAC-TLA: SAC on a window of observations through an LNGRU and temporal attention."""
