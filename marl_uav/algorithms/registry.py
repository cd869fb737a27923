"""The algorithm registry: a name, its typed config and the class that builds and trains it.

Adding an algorithm is one module that calls ``register_algorithm``; a yaml file is
optional (the config dataclass's defaults are the values). The built-in ones live in this
package with their yaml in ``conf/algorithm/``; one from outside comes in through the
entry-point group ``marl_uav.algorithms`` or ``plugins=[module]``
(``marl_uav.console.plugins``), and may ship its own yaml (``config_file``). See
docs/adding_an_algorithm.md; the training loop is not edited.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from marl_uav.algorithms.capabilities import check_capabilities
from marl_uav.checks import ConfigError
from marl_uav.console.plugins import ENTRY_POINT_GROUP, KEY, load_entry_points, loading_plugin

if TYPE_CHECKING:
    from marl_uav.algorithms.base import Algorithm
    from marl_uav.algorithms.config import AlgorithmConfig

BUILT_IN = "marl_uav."


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registered algorithm; ``plugin`` is the module from outside the package that
    registered it (``None``: built in), which a run records as ``algorithm_plugin``."""

    name: str
    config_class: type[AlgorithmConfig]
    builder: type[Algorithm]
    plugin: str | None = None

    @property
    def module(self) -> str:
        """Where the class is defined."""
        return self.builder.__module__


_REGISTRY: dict[str, AlgorithmSpec] = {}


def register_algorithm(
    name: str, config_class: type[AlgorithmConfig], config_file: str | Path | None = None
):
    """Class decorator: register an ``Algorithm`` subclass under ``name``.

    Also stores ``config_class`` in Hydra's ConfigStore as ``algorithm/<name>_schema`` (a
    yaml file names it in its defaults list), and as ``algorithm/<name>`` the yaml
    ``config_file`` (a plugin's own, e.g. to pick its default model) or, when neither that
    nor ``conf/algorithm/<name>.yaml`` exists, ``config_class(name=name)``: so
    ``algorithm=<name>`` composes, with or without a yaml.

    The class's ``capabilities`` (``marl_uav.algorithms.capabilities``) are checked first: a
    declared capability that it does not implement is refused here, not in the trainer.

    Raises:
        ConfigError: ``name`` is taken by another module (both are named), or the class
            declares a capability it does not implement (the missing pieces are named).
    """

    def decorate(builder: type[Algorithm]) -> type[Algorithm]:
        from hydra.core.config_store import ConfigStore

        check_capabilities(name, builder, config_class)
        plugin = loading_plugin()
        if plugin is None and not builder.__module__.startswith(BUILT_IN):
            plugin = builder.__module__  # imported directly (a test, a notebook)
        taken = _REGISTRY.get(name)
        if taken is not None and _qualname(taken.builder) != _qualname(builder):
            raise ConfigError(
                f"algorithm {name!r} is already registered by {taken.module}; "
                f"{builder.__module__} cannot register it again: give it another name"
            )
        _REGISTRY[name] = AlgorithmSpec(name, config_class, builder, plugin)
        builder.name = name
        cs = ConfigStore.instance()
        cs.store(group="algorithm", name=f"{name}_schema", node=config_class(name=name))
        if config_file is not None:
            from omegaconf import OmegaConf

            node = OmegaConf.to_container(OmegaConf.load(config_file))
            cs.store(group="algorithm", name=name, node=node)
        elif not _has_yaml(name):
            cs.store(group="algorithm", name=name, node=config_class(name=name))
        return builder

    return decorate


def _qualname(builder: type) -> str:
    # Not identity: re-importing a module (importlib.reload) registers an equal class again.
    return f"{builder.__module__}.{builder.__qualname__}"


def _has_yaml(name: str) -> bool:
    from marl_uav.core.config import conf_dir

    try:
        return (conf_dir() / "algorithm" / f"{name}.yaml").exists()
    except FileNotFoundError:
        return False


def get_algorithm(name: str, plugin: str | None = None) -> AlgorithmSpec:
    """The spec of a registered algorithm.

    Args:
        name: the registered name.
        plugin: the module a run recorded as defining it, named in the error.

    Raises:
        KeyError: not registered; the message lists the registered names and says how an
            algorithm from outside the package comes in (``plugin`` is never imported here).
    """
    load_entry_points()
    if name not in _REGISTRY:
        raise KeyError(unknown_algorithm_message(name, plugin))
    return _REGISTRY[name]


def unknown_algorithm_message(name: str, plugin: str | None = None) -> str:
    """One line: the unknown ``name`` and where an outside algorithm comes from."""
    if plugin:
        how = (
            f"the run records that plugin module {plugin} defined it: pass {KEY}=[{plugin}] "
            "(it is not imported by itself)"
        )
    else:
        how = f"an algorithm from outside marl_uav needs {KEY}=[MODULE]"
    return (
        f"unknown algorithm {name!r}; {how}, or install its package (entry points "
        f"{ENTRY_POINT_GROUP}); allowed: {registered_algorithms()}"
    )


def registered_algorithms() -> list[str]:
    load_entry_points()
    return sorted(_REGISTRY)
