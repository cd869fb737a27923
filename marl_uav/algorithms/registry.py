"""The algorithm registry: a name, its typed config and the class that builds and trains it.

Adding an algorithm is one module that calls ``register_algorithm`` and one yaml file in
``conf/algorithm/`` (see the README's "Adding an algorithm"); the training loop is not edited.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from marl_uav.algorithms.base import Algorithm
    from marl_uav.algorithms.config import AlgorithmConfig


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registered algorithm."""

    name: str
    config_class: type[AlgorithmConfig]
    builder: type[Algorithm]


_REGISTRY: dict[str, AlgorithmSpec] = {}


def register_algorithm(name: str, config_class: type[AlgorithmConfig]):
    """Class decorator: register an ``Algorithm`` subclass under ``name``.

    Also stores ``config_class`` in Hydra's ConfigStore as ``algorithm/<name>_schema``, so a
    yaml file can name it in its defaults list, and as ``algorithm/<name>`` itself when no
    yaml file of that name exists (an algorithm defined outside the package needs no yaml).
    """

    def decorate(builder: type[Algorithm]) -> type[Algorithm]:
        from hydra.core.config_store import ConfigStore

        if name in _REGISTRY and _REGISTRY[name].builder is not builder:
            raise ValueError(f"algorithm {name!r} is already registered")
        _REGISTRY[name] = AlgorithmSpec(name, config_class, builder)
        builder.name = name
        cs = ConfigStore.instance()
        cs.store(group="algorithm", name=f"{name}_schema", node=config_class(name=name))
        if not _has_yaml(name):
            cs.store(group="algorithm", name=name, node=config_class(name=name))
        return builder

    return decorate


def _has_yaml(name: str) -> bool:
    from marl_uav.core.config import conf_dir

    try:
        return (conf_dir() / "algorithm" / f"{name}.yaml").exists()
    except FileNotFoundError:
        return False


def get_algorithm(name: str) -> AlgorithmSpec:
    """The spec of a registered algorithm; ``KeyError`` lists the allowed names."""
    if name not in _REGISTRY:
        raise KeyError(f"unknown algorithm {name!r}; allowed: {registered_algorithms()}")
    return _REGISTRY[name]


def registered_algorithms() -> list[str]:
    return sorted(_REGISTRY)
