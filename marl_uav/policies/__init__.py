"""Policies that act from observations: heuristic baselines (learned policies join later)."""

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
