"""Start-up checks of config values: a bad value fails naming its key and what is allowed."""

from __future__ import annotations

import math


class ConfigError(ValueError):
    """A bad config value or command-line input, with the key named in the message.

    The entry points (``marl_uav.train``, ``marl_uav.evaluate``) print it as one line
    without a traceback (``HYDRA_FULL_ERROR=1`` shows the traceback); as a ``ValueError``
    it is caught where a ``ValueError`` was.
    """


def check_positive(section: str, key: str, value: float, allow_zero: bool = False) -> None:
    """Raise ``ConfigError`` naming ``section.key`` unless ``value`` is finite and > 0
    (>= 0 with ``allow_zero``); a bool is refused too."""
    ok = value >= 0 if allow_zero else value > 0
    if isinstance(value, bool) or not math.isfinite(value) or not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{section}.{key} must be {bound}, got {value!r}")


def check_choice(section: str, key: str, value: str, allowed: tuple[str, ...]) -> None:
    """Raise ``ConfigError`` naming ``section.key`` and the allowed values unless ``value`` is
    one of them."""
    if value not in allowed:
        raise ConfigError(f"{section}.{key} must be one of {list(allowed)}, got {value!r}")
