"""Algorithms from outside the package: the ``plugins=[...]`` key and the entry-point group.

Two ways in, as pytest plugins and Gymnasium environments do it:

- an installed distribution declares an entry point in the group ``marl_uav.algorithms``
  (``[project.entry-points."marl_uav.algorithms"] redq = "my_pkg.redq"``); the registry
  imports every such module the first time it is asked for an algorithm
  (``load_entry_points``), and one that fails is reported in one line while the others work;
- a module on the path is named on the command line, ``plugins=[my_pkg.redq]``, a top-level
  key that every app reads (``load_plugins``).

Importing the module registers its algorithms (``register_algorithm``); the registry notes
which plugin module did, and a run records it. A checkpoint's recorded plugin is never
imported by itself: a file must not choose what code runs. This module imports no torch;
the plugins themselves do.
"""

from __future__ import annotations

import contextlib
import importlib
import re
import sys
from collections.abc import Iterator, Sequence

from marl_uav.checks import ConfigError

ENTRY_POINT_GROUP = "marl_uav.algorithms"
KEY = "plugins"
# The plugin module being imported (its registrations are credited to it), innermost last.
_loading: list[str] = []
_entry_points_loaded = False


def loading_plugin() -> str | None:
    """The plugin module being imported now (``None`` outside ``load_plugins``)."""
    return _loading[-1] if _loading else None


@contextlib.contextmanager
def _crediting(module: str) -> Iterator[None]:
    _loading.append(module)
    try:
        yield
    finally:
        _loading.pop()


def _one_line(error: BaseException) -> str:
    return " ".join(f"{type(error).__name__}: {error}".split())


def load_plugins(modules: Sequence[str] | None) -> None:
    """Import each module named by ``plugins=[...]`` (again: a no-op), and the entry points.

    Raises:
        ConfigError: a module that does not import, in one line naming it and the error.
    """
    load_entry_points()
    for module in modules or ():
        module = str(module).strip()
        if not module or module in sys.modules:
            continue
        try:
            with _crediting(module):
                importlib.import_module(module)
        except Exception as error:  # noqa: BLE001  any failure of the user's module
            message = f"{KEY}=[{module}]: importing {module} failed: {_one_line(error)}"
            raise ConfigError(message) from error


def load_entry_points() -> None:
    """Import the modules of the ``marl_uav.algorithms`` entry points, once per process.

    One that fails is reported in one line on stderr; the other algorithms still work.
    """
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True  # first: a plugin's own imports must not come back here
    from importlib.metadata import entry_points

    for point in entry_points(group=ENTRY_POINT_GROUP):
        module = point.value.split(":")[0].strip()
        try:
            with _crediting(module):
                point.load()
        except Exception as error:  # noqa: BLE001  a broken installed plugin must not stop us
            dist = getattr(point.dist, "name", None) or "?"
            print(
                f"marl_uav: entry point {point.name} = {point.value} (group {ENTRY_POINT_GROUP}, "
                f"distribution {dist}) failed to import, its algorithms are left out: "
                f"{_one_line(error)}",
                file=sys.stderr,
                flush=True,
            )


def parse_plugins(value: object) -> list[str]:
    """The modules of a ``plugins`` value: a list, or the text ``[a,b]`` / ``a,b``."""
    if value is None:
        return []
    if isinstance(value, str):
        return [m for m in re.split(r"[,\s]+", value.strip().strip("[]")) if m]
    return [str(m) for m in value]  # a list, or OmegaConf's ListConfig


def plugins_in_overrides(overrides: Sequence[str]) -> list[str]:
    """The modules of a ``plugins=[...]`` among Hydra overrides (``+plugins=`` too)."""
    found: list[str] = []
    for item in overrides:
        key, sep, value = item.partition("=")
        if sep and key.lstrip("+") == KEY:
            found += parse_plugins(value)
    return found


def take_plugins(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split an argparse tool's arguments into the plugins (``plugins=[a,b]``, ``--plugins
    a,b`` or ``--plugins=a,b``, anywhere) and the rest."""
    plugins: list[str] = []
    rest: list[str] = []
    args = list(argv)
    while args:
        arg = args.pop(0)
        if arg == f"--{KEY}" and args:
            plugins += parse_plugins(args.pop(0))
        elif arg.startswith((f"--{KEY}=", f"{KEY}=")):
            plugins += parse_plugins(arg.split("=", 1)[1])
        else:
            rest.append(arg)
    return plugins, rest


PLUGINS_HELP = (
    f"plugins=[MODULE,...] (or --plugins MODULE,...): modules to import first, which register "
    f"algorithms from outside marl_uav (installed ones register through the entry-point group "
    f"{ENTRY_POINT_GROUP})"
)
