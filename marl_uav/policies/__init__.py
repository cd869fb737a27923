"""Policies that act from observations without training: the heuristic baselines (random,
static, greedy) here and the MPPI planner (``marl_uav.policies.mppi``). Learned policies are
the algorithms' TorchRL modules (``marl_uav.algorithms``)."""

from marl_uav.policies.heuristics import (
    HEURISTICS,
    GreedyPolicy,
    ObservationView,
    Policy,
    RandomPolicy,
    StaticPolicy,
    lloyd_kmeans,
    make_heuristic,
    parse_observation,
)

__all__ = [
    "HEURISTICS",
    "GreedyPolicy",
    "ObservationView",
    "Policy",
    "RandomPolicy",
    "StaticPolicy",
    "lloyd_kmeans",
    "make_heuristic",
    "parse_observation",
]
