"""The heuristics (``random``, ``static``, ``greedy``) as evaluation-only algorithms.

``algorithm=static`` runs through the same apps and writes the same outputs
(``evaluation.json``, ``metrics.csv``, a GIF) as a trained policy, so sweeps and plots treat
heuristics and learners alike. ``algorithm=mppi`` is evaluation-only too, but it is a
privileged reference (it plans with the simulator itself), not a heuristic baseline.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from tensordict import TensorDictBase

from marl_uav.algorithms.base import Algorithm
from marl_uav.algorithms.config import AlgorithmConfig, PlannerConfig
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.policies.heuristics import HEURISTICS, make_heuristic
from marl_uav.policies.mppi import MPPIPlanner


@dataclass
class HeuristicConfig(AlgorithmConfig):
    """A heuristic has nothing to tune; ``seed`` of the run seeds ``random``."""


class HeuristicAlgorithm(Algorithm):
    trainable: ClassVar[bool] = False
    # What the evaluate app logs this as.
    description: ClassVar[str] = "heuristic"

    @property
    def policy(self):
        raise TypeError(f"{self.name} is a heuristic: it has no TorchRL policy to collect with")

    def evaluation_policy(
        self, deterministic: bool = True
    ) -> Callable[[torch.Tensor], torch.Tensor]:
        return make_heuristic(self.name, self.scenario, seed=self.seed)

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        raise TypeError(f"{self.name} is a heuristic: it cannot be trained")


for _name in HEURISTICS:
    register_algorithm(_name, HeuristicConfig)(
        type(f"{_name.title()}Heuristic", (HeuristicAlgorithm,), {})
    )


@dataclass
class MPPIConfig(PlannerConfig):
    """Settings of the MPPI planner (``marl_uav.policies.mppi.MPPIPlanner``)."""

    # A trained checkpoint or run directory (e.g. algorithm=dagger's) whose policy's
    # closed-loop sequence is a candidate beside greedy's; None: greedy only.
    proposal: str | None = None


@register_algorithm("mppi", MPPIConfig)
class MPPIReference(HeuristicAlgorithm):
    """MPPI over the simulator: a privileged reference (an upper bound for learners)."""

    description: ClassVar[str] = "privileged reference: plans with the simulator itself"

    # algorithm.proposal's trained policy, loaded by training.factory.build_algorithm (the
    # algorithms import no checkpoint loader: the layers stay layers)
    proposal_policy: Any = None

    def evaluation_policy(self, deterministic: bool = True) -> MPPIPlanner:
        c: MPPIConfig = self.cfg
        if c.proposal is not None and self.proposal_policy is None:
            raise ValueError(
                f"algorithm.proposal={c.proposal!r} is loaded by build_algorithm "
                "(marl_uav.training.factory); build the planner through it"
            )
        proposal = self.proposal_policy if c.proposal is not None else None
        return MPPIPlanner(
            self.scenario,
            **dataclasses.asdict(c.planner_settings()),
            seed=c.seed,
            num_threads=c.num_threads,
            proposal=proposal,
        )
