"""The command line of ``marl_uav.train`` and ``marl_uav.evaluate``, before Hydra runs.

This module imports neither torch nor the package's models, so what it does takes about a
second:

- ``--help`` prints the app's curated page, the template of ``conf/hydra/help/<app>.yaml``
  (the same page Hydra's own ``--help`` renders: the app's config picks
  ``hydra/help: <app>``), without composing the config and so without importing torch;
- a group override that names no option (``algorithm=sac_tl``) fails before Hydra composes,
  in one line with the closest name (``difflib``) and the group's user-facing options
  (the ConfigStore's ``*_schema`` and ``base_*`` entries are left out);
- the modules of ``plugins=[...]`` and the installed entry points (``marl_uav.console.plugins``) are
  imported first, so an outside algorithm is an option like the others (in ``--help``, the
  check and its "did you mean"); only then is anything heavy imported, by the plugins;
- ``one_line_errors`` prints a ``ConfigError`` (or a missing or occupied file) raised by the
  app as one line on stderr and exits with status 1; ``HYDRA_FULL_ERROR=1`` keeps the
  traceback.
"""

from __future__ import annotations

import argparse
import difflib
import os
import string
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

from marl_uav.checks import ConfigError
from marl_uav.console.plugins import KEY as PLUGINS_KEY
from marl_uav.console.plugins import load_plugins, plugins_in_overrides
from marl_uav.paths import conf_dir

# The help templates list a group's options with ${marl_uav_options:GROUP}.
OPTIONS_RESOLVER = "marl_uav_options"
# Errors that mean "the input is wrong", printed without a traceback.
INPUT_ERRORS = (ConfigError, FileNotFoundError, FileExistsError)


def is_user_facing(name: str) -> bool:
    """Whether a group option is for users: not a schema (``sac_tla_schema``, ``base_model``)."""
    return not (name.endswith("_schema") or name.startswith("base_"))


def user_options(group: str) -> list[str]:
    """The options of a config group (``algorithm``, ``experiment/ablation``) a user may pick.

    Its yaml files under ``conf/`` and its ConfigStore entries (an algorithm registered from
    outside the package has no yaml file), without the schemas.
    """
    from hydra.core.config_store import ConfigStore

    names = {path.stem for path in (conf_dir() / group).glob("*.yaml")}
    try:
        stored = ConfigStore.instance().list(group)
    except OSError:  # no entry under this group
        stored = []
    names.update(name.removesuffix(".yaml") for name in stored if name.endswith(".yaml"))
    return sorted(name for name in names if is_user_facing(name))


def _exists(group: str, option: str) -> bool:
    """Whether ``group=option`` names a config: a yaml file, or a ConfigStore entry
    registered already (an algorithm registered from outside the package)."""
    from hydra.core.config_store import ConfigStore

    if (conf_dir() / group / f"{option}.yaml").is_file():
        return True
    try:
        return f"{option}.yaml" in ConfigStore.instance().list(group)
    except OSError:
        return False


def _is_group(name: str) -> bool:
    return name.split("/")[0] != "hydra" and (conf_dir() / name).is_dir()


def unknown_option_message(group: str, option: str) -> str:
    """One line: the bad choice, the closest option (if any is close) and all options."""
    options = user_options(group)
    close = difflib.get_close_matches(option, options, n=1, cutoff=0.6)
    hint = f"; did you mean {group}={close[0]}?" if close else ""
    if group == "algorithm":  # maybe one from outside whose module was not imported
        hint += f"; an algorithm from outside marl_uav needs {PLUGINS_KEY}=[ITS_MODULE]"
    return f"{group}={option}: no such option{hint} ({group}: {', '.join(options)})"


def check_group_overrides(overrides: Sequence[str]) -> None:
    """Refuse a group override whose option does not exist, before Hydra composes.

    A choice sweep (``algorithm=sac,sac_tl``) is checked option by option. Overrides that do
    not parse, and all of them when ``hydra.searchpath`` adds a config folder, are left to
    Hydra.

    Raises:
        ConfigError: ``unknown_option_message`` of the first unknown option.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except Exception:  # noqa: BLE001  a syntax error: Hydra's own message says more
        return
    if any(o.key_or_group == "hydra.searchpath" for o in parsed):
        return  # options may come from another config folder: Hydra knows them
    for override in parsed:
        group = override.key_or_group
        if override.is_delete() or not _is_group(group):
            continue
        try:
            values = (
                list(override.sweep_string_iterator())
                if override.is_sweep_override()
                else [override.value()]
            )
        except Exception:  # noqa: BLE001  a range or glob sweep: Hydra expands it
            continue
        for value in values:
            if isinstance(value, str) and not _exists(group, value):
                raise ConfigError(unknown_option_message(group, value))


def register_resolvers() -> None:
    """The resolver the help templates use (``${marl_uav_options:GROUP}``)."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver(OPTIONS_RESOLVER):
        OmegaConf.register_new_resolver(
            OPTIONS_RESOLVER, lambda group: ", ".join(user_options(str(group)))
        )


def render_help(app: str) -> str:
    """The ``--help`` page of ``app`` (``train`` or ``evaluate``).

    The template of ``conf/hydra/help/<app>.yaml`` as Hydra renders it: its interpolations
    resolved, then ``string.Template`` substitution (the templates use none of Hydra's
    ``$`` variables, which would need the composed config).
    """
    from omegaconf import OmegaConf

    register_resolvers()
    help_cfg = OmegaConf.load(conf_dir() / "hydra" / "help" / f"{app}.yaml")
    return string.Template(help_cfg.template).substitute()


def _flags(args: Sequence[str]) -> argparse.Namespace | None:
    """Hydra's reading of the command line (``None`` if it does not parse: Hydra reports)."""
    from hydra._internal.utils import get_args_parser

    parser = get_args_parser()
    parser.exit_on_error = False
    try:
        flags, _ = parser.parse_known_args(list(args))
    except argparse.ArgumentError:
        return None
    return flags


def handle_command_line(app: str, argv: Sequence[str] | None = None) -> bool:
    """What the command line can settle before Hydra and torch: ``--help``, bad group options.

    Args:
        app: ``train`` or ``evaluate`` (the help page's name).
        argv: the arguments (default ``sys.argv[1:]``).

    Returns:
        ``True`` when the help page was printed (nothing left to do), else ``False``.

    Raises:
        SystemExit: an unknown group option, or a plugin that does not import (one line on
            stderr; see ``one_line_errors``).
    """
    flags = _flags(sys.argv[1:] if argv is None else argv)
    if flags is None:
        return False
    with one_line_errors(app):  # an outside algorithm's options exist once it is imported
        load_plugins(plugins_in_overrides(flags.overrides))
    # Another config, or Hydra's own information: Hydra composes and prints it.
    own = flags.config_name or flags.config_path or flags.config_dir or flags.info
    if flags.help and not (flags.hydra_help or own):
        print(render_help(app))
        return True
    with one_line_errors(app):
        check_group_overrides(flags.overrides)
    return False


@contextmanager
def one_line_errors(app: str) -> Iterator[None]:
    """Print an input error (``INPUT_ERRORS``) as one line on stderr and exit with status 1.

    With ``HYDRA_FULL_ERROR=1`` the exception is raised as it is (its traceback shown).
    """
    try:
        yield
    except INPUT_ERRORS as err:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        message = " ".join(str(err).split())
        print(f"marl_uav.{app}: error: {message}", file=sys.stderr, flush=True)
        raise SystemExit(1) from None
