"""TQC: truncated quantile critics (Kuznetsov et al., 2020) with TorchRL's ``TQCLoss``.

SAC's actor and entropy tuning; each of ``num_qvalue_nets`` critics predicts
``n_quantiles`` return quantiles per agent (critic output ``(..., n_agents, n_quantiles)``),
and the Bellman target pools the target critics' atoms and drops the
``top_quantiles_to_drop_per_net * num_qvalue_nets`` largest, which controls overestimation.

``TQCLoss`` is written for one agent: it checks that the critic output has exactly one
quantile dimension after the TensorDict's batch dimensions. So the loss sees a per-agent
view: the sampled ``(batch,)`` transitions become a ``(batch, n_agents)`` TensorDict
(``agent_batched``; group keys as they are, root keys such as ``step_count`` and ``state``
repeated per agent), and its networks run through ``GroupBatch``, which hands the wrapped
network the ``(batch,)`` layout it was built for. Nothing else changes, so a centralised
critic (global state + joint action) and the TLA encoders work as for SAC.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModuleBase
from torchrl.objectives import LossModule, TQCLoss

from marl_uav.algorithms.actor_critic import Networks
from marl_uav.algorithms.base import Losses
from marl_uav.algorithms.off_policy import OffPolicyAlgorithm
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.algorithms.sac import SACConfig, soft_actor_critic_losses
from marl_uav.checks import check_positive
from marl_uav.envs.keys import GROUP


@dataclass
class TQCConfig(SACConfig):
    """TQC hyperparameters: SAC's (entropy tuning, ``num_qvalue_nets`` critics) and the
    quantiles (25 quantiles and 2 dropped per net as in Kuznetsov et al.; 2 critics, their
    N=2 setting, instead of 5: see conf/algorithm/tqc.yaml)."""

    # quantiles predicted by each critic
    n_quantiles: int = 25
    # largest target atoms dropped per critic (times num_qvalue_nets in all)
    top_quantiles_to_drop_per_net: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("algorithm", "n_quantiles", self.n_quantiles)
        check_positive(
            "algorithm",
            "top_quantiles_to_drop_per_net",
            self.top_quantiles_to_drop_per_net,
            allow_zero=True,
        )
        if self.top_quantiles_to_drop_per_net >= self.n_quantiles:
            raise ValueError(
                "algorithm.top_quantiles_to_drop_per_net must be < algorithm.n_quantiles, got "
                f"{self.top_quantiles_to_drop_per_net} >= {self.n_quantiles}"
            )


def _is_group_key(key: NestedKey) -> bool:
    key = (key,) if isinstance(key, str) else key
    return GROUP in key[:-1]


def agent_batched(td: TensorDictBase, n_agents: int) -> TensorDict:
    """A ``(*batch, n_agents)`` view of ``(*batch,)`` transitions.

    Group entries (``(GROUP, ...)``, ``("next", GROUP, ...)``) already have the agent
    dimension; root entries (``step_count``, ``state``, ...) are expanded along it.
    """
    shape = (*td.batch_size, n_agents)
    out = TensorDict(batch_size=shape, device=td.device)
    for key, value in td.items(include_nested=True, leaves_only=True):
        if not _is_group_key(key):
            value = value.unsqueeze(td.ndim).expand(*shape, *value.shape[td.ndim :])
        out.set(key, value)
    return out


class GroupBatch(TensorDictModuleBase):
    """Runs a group network (built for ``(*batch,)`` TensorDicts) on an ``agent_batched`` one.

    Root inputs are taken from the first agent (``agent_batched`` repeated them); the
    outputs, all group entries ``(*batch, n_agents, ...)``, are written back.
    """

    def __init__(self, module: TensorDictModuleBase) -> None:
        super().__init__()
        self.module = module
        self.in_keys = list(module.in_keys)
        self.out_keys = list(module.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        agent_dim = tensordict.ndim - 1
        inner = TensorDict(batch_size=tensordict.batch_size[:-1], device=tensordict.device)
        for key in self.in_keys:
            value = tensordict.get(key)
            inner.set(key, value if _is_group_key(key) else value.select(agent_dim, 0))
        inner = self.module(inner)
        for key in self.out_keys:
            tensordict.set(key, inner.get(key))
        return tensordict


@register_algorithm("tqc", TQCConfig)
class TQC(OffPolicyAlgorithm):
    """Truncated quantile critics with parameters shared by all UAVs."""

    critic_loss_keys = ("loss_qvalue",)
    actor_loss_keys = ("loss_actor", "loss_alpha")

    def n_outputs(self) -> int:
        return self.cfg.n_quantiles

    def make_loss(self, nets: Networks, action_spec: Any) -> LossModule:
        cfg: TQCConfig = self.cfg
        # The same parameters as nets.actor / nets.critic (and so as the collector's policy).
        actor = ProbabilisticTensorDictSequential(GroupBatch(nets.actor[0]), nets.actor[1])
        return TQCLoss(
            actor,
            GroupBatch(nets.critic),
            num_qvalue_nets=cfg.num_qvalue_nets,
            top_quantiles_to_drop_per_net=cfg.top_quantiles_to_drop_per_net,
            alpha_init=cfg.alpha_init,
            target_entropy=cfg.entropy_target,
        )

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        if self.nets.encoder is None:
            sample = self._loss_view(sample)
        # With a shared encoder the view is taken after encoding (_shared_encoder_losses).
        return super().losses(sample, step_actor)

    def _loss_view(self, td: TensorDictBase) -> TensorDictBase:
        return agent_batched(td, self.scenario.n_uav)

    def _shared_encoder_losses(self, sample: TensorDictBase) -> Losses:
        return soft_actor_critic_losses(self.loss, *self._shared_encoder_views(sample))
