"""MARL algorithms behind one trainer: ``sac_tla`` (the paper's), ``sac``, and the registry."""

from marl_uav.algorithms.registry import (
    AlgorithmSpec,
    get_algorithm,
    register_algorithm,
    registered_algorithms,
)

# Importing the modules registers the built-in algorithms.
from marl_uav.algorithms import dagger, finetune, heuristic, mappo, masac, ppo, sac, td3, tqc  # noqa: E402, F401  isort: skip

__all__ = ["AlgorithmSpec", "get_algorithm", "register_algorithm", "registered_algorithms"]
