"""The heuristics (``random``, ``static``, ``greedy``) as evaluation-only algorithms.

``algorithm=static`` runs through the same apps and writes the same outputs
(``evaluation.json``, ``metrics.csv``, a GIF) as a trained policy, so sweeps and plots treat
heuristics and learners alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from tensordict import TensorDictBase

from marl_uav.algorithms.base import Algorithm
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.policies.heuristics import make_heuristic
from marl_uav.training.config import AlgorithmConfig


@dataclass
class HeuristicConfig(AlgorithmConfig):
    """A heuristic has nothing to tune; ``seed`` of the run seeds ``random``."""


class HeuristicAlgorithm(Algorithm):
    trainable: ClassVar[bool] = False

    @property
    def policy(self):
        raise TypeError(f"{self.name} is a heuristic: it has no TorchRL policy to collect with")

    def evaluation_policy(
        self, deterministic: bool = True
    ) -> Callable[[torch.Tensor], torch.Tensor]:
        return make_heuristic(self.name, self.scenario, seed=self.seed)

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        raise TypeError(f"{self.name} is a heuristic: it cannot be trained")

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


for _name in ("random", "static", "greedy"):
    register_algorithm(_name, HeuristicConfig)(
        type(f"{_name.title()}Heuristic", (HeuristicAlgorithm,), {})
    )
