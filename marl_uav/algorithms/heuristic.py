"""The evaluation-only methods: the heuristics (``random``, ``static``, ``greedy``) and the
MPPI planner, as policies behind the algorithm registry.

An ``EvaluationOnly`` entry is not an ``Algorithm``: it has no collector policy, no update
and no checkpoint, only ``evaluation_policy``. ``algorithm=static`` still runs through the
same apps and writes the same outputs (``evaluation.json``, ``metrics.csv``, a GIF) as a
trained policy, so sweeps and plots treat heuristics and learners alike: the trainer scores
it once, at frame 0. ``algorithm=mppi`` is a privileged reference (it plans with the
simulator itself), not a heuristic baseline.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import torch

from marl_uav.algorithms.capabilities import BuildContext, Capabilities
from marl_uav.algorithms.config import AlgorithmConfig, ModelConfig, PlannerConfig
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.core.config import ScenarioConfig
from marl_uav.policies.heuristics import HEURISTICS, make_heuristic
from marl_uav.policies.mppi import MPPIPlanner


class EvaluationOnly(ABC):
    """A registered method that is scored, never trained: it gives one policy.

    Built like an algorithm (``build_algorithm``: the same arguments, the run's seed in
    ``context``) so every app builds either kind the same way; the env and device are not
    needed and may be ``None``.
    """

    name: ClassVar[str] = "?"
    trainable: ClassVar[bool] = False
    # Nothing is collected; only Capabilities.proposal means anything here.
    capabilities: ClassVar[Capabilities] = Capabilities(random_warmup=False)
    # What the evaluate app logs this as.
    description: ClassVar[str] = "heuristic"

    def __init__(
        self,
        cfg: AlgorithmConfig,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: Any = None,
        device: str | torch.device = "cpu",
        *,
        context: BuildContext | None = None,
    ) -> None:
        self.cfg = cfg
        self.model = model
        self.scenario = scenario
        self.context = context or BuildContext()

    @abstractmethod
    def evaluation_policy(
        self, deterministic: bool = True
    ) -> Callable[[torch.Tensor], torch.Tensor]:
        """``obs (B, U, D) -> actions (B, U, 2)`` (with ``reset``) for
        ``marl_uav.training.episodes``; a fresh object each call."""


@dataclass
class HeuristicConfig(AlgorithmConfig):
    """A heuristic has nothing to tune; ``seed`` of the run seeds ``random``."""


class Heuristic(EvaluationOnly):
    """``marl_uav.policies.heuristics``' policy of the registered name."""

    def evaluation_policy(
        self, deterministic: bool = True
    ) -> Callable[[torch.Tensor], torch.Tensor]:
        return make_heuristic(self.name, self.scenario, seed=self.context.seed)


for _name in HEURISTICS:
    # __module__ given: type() under ABCMeta would say "abc", and the registry would record
    # that as the plugin module of a built-in heuristic (algorithm_plugin: abc).
    _class = type(f"{_name.title()}Heuristic", (Heuristic,), {"__module__": __name__})
    register_algorithm(_name, HeuristicConfig)(_class)


@dataclass
class MPPIConfig(PlannerConfig):
    """Settings of the MPPI planner (``marl_uav.policies.mppi.MPPIPlanner``)."""

    # A trained checkpoint or run directory (e.g. algorithm=dagger's) whose policy's
    # closed-loop sequence is a candidate beside greedy's; None: greedy only.
    proposal: str | None = None


@register_algorithm("mppi", MPPIConfig)
class MPPIReference(EvaluationOnly):
    """MPPI over the simulator: a privileged reference (an upper bound for learners)."""

    description: ClassVar[str] = "privileged reference: plans with the simulator itself"
    # algorithm.proposal's trained policy comes in loaded, as context.proposal
    # (build_algorithm: the algorithms import no checkpoint loader, the layers stay layers)
    capabilities: ClassVar[Capabilities] = Capabilities(random_warmup=False, proposal=True)

    def evaluation_policy(self, deterministic: bool = True) -> MPPIPlanner:
        c: MPPIConfig = self.cfg
        proposal = self.context.proposal if c.proposal is not None else None
        if c.proposal is not None and proposal is None:
            raise ValueError(
                f"algorithm.proposal={c.proposal!r} is loaded by build_algorithm "
                "(marl_uav.training.factory); build the planner through it"
            )
        return MPPIPlanner(
            self.scenario,
            **dataclasses.asdict(c.planner_settings()),
            seed=c.seed,
            num_threads=c.num_threads,
            proposal=proposal,
        )
