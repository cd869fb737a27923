"""REDQ (Chen et al., 2021): SAC with an ensemble of critics, a random ``sub_sample_len`` of
which give each Bellman target; TorchRL's ``REDQLoss`` on marl_uav's networks.

Registered from outside marl_uav: ``plugins=[marl_uav_ensemble_sac.redq]`` on any command,
or installed (``pip install -e examples/marl_uav_ensemble_sac``) through its entry point.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from torchrl.objectives import LossModule, REDQLoss

from marl_uav.algorithms import register_algorithm
from marl_uav.algorithms.actor_critic import Networks
from marl_uav.algorithms.off_policy import OffPolicyAlgorithm
from marl_uav.algorithms.sac import SACConfig
from marl_uav.checks import check_positive


@dataclass
class REDQConfig(SACConfig):
    """SAC's fields and defaults (gamma, alpha_init, target_entropy, ...), more critics."""

    # critics in the ensemble (REDQ's N)
    num_qvalue_nets: int = 10
    # critics drawn at random for each target (REDQ's M)
    sub_sample_len: int = 2
    # REDQLoss keeps alpha in [min_alpha, 10]: TorchRL's 0.1 is above SAC's alpha_init 0.01
    min_alpha: float = 1e-4

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("algorithm", "sub_sample_len", self.sub_sample_len)
        check_positive("algorithm", "min_alpha", self.min_alpha)


@register_algorithm("redq", REDQConfig, config_file=Path(__file__).with_name("redq.yaml"))
class REDQ(OffPolicyAlgorithm):
    """One ``REDQLoss`` forward gives all three losses; the trainer's one loop steps them."""

    critic_loss_keys = ("loss_qvalue",)
    actor_loss_keys = ("loss_actor", "loss_alpha")

    def make_loss(self, nets: Networks, action_spec: Any) -> LossModule:
        cfg: REDQConfig = self.cfg
        return REDQLoss(
            nets.actor,
            nets.critic,
            num_qvalue_nets=cfg.num_qvalue_nets,
            sub_sample_len=cfg.sub_sample_len,
            alpha_init=cfg.alpha_init,
            min_alpha=cfg.min_alpha,
            target_entropy=cfg.entropy_target,
            loss_function="l2",
        )
