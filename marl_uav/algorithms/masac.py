"""MASAC: SAC with a centralised critic, the worked example of ``docs/adding_an_algorithm.md``.

Each UAV's Q is a function of the global ``state`` and every UAV's action
(``CentralisedQNet``, chosen by ``model.centralised_critic``, which
``conf/algorithm/masac.yaml`` sets); the actor still acts on its own observation, so
execution stays decentralised. The loss, entropy tuning and replay are SAC's: the replay
buffer stores ``state`` whenever the critic is centralised (``OffPolicyAlgorithm.stored_keys``).
"""

from __future__ import annotations

import torch
from torchrl.envs import EnvBase

from marl_uav.algorithms.capabilities import BuildContext
from marl_uav.algorithms.config import ModelConfig
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.algorithms.sac import SACAlgorithm, SACConfig
from marl_uav.core.config import ScenarioConfig


@register_algorithm("masac", SACConfig)
class MASAC(SACAlgorithm):
    """SAC whose twin critics see the global state and the joint action."""

    def __init__(
        self,
        cfg: SACConfig,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: EnvBase,
        device: str | torch.device,
        *,
        context: BuildContext | None = None,
    ) -> None:
        if not model.centralised_critic:
            raise ValueError(
                "algorithm=masac needs model.centralised_critic=true (its yaml sets it)"
            )
        if model.encoder == "tla" and model.shared_encoder:
            # The centralised critic reads the state, not the shared embedding, so nothing
            # would train a shared encoder (the actor reads it detached).
            raise ValueError(
                "algorithm=masac with model=tla needs model.shared_encoder=false: the "
                "centralised critic does not read the shared encoder, which would not train"
            )
        super().__init__(cfg, model, scenario, env, device, context=context)
