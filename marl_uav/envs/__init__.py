"""Environments: the PettingZoo ParallelEnv and the TorchRL envs, thin simulator adapters.

The names are imported on first use (module ``__getattr__``): ``marl_uav.envs.keys`` or the
TorchRL env alone does not import PettingZoo and gymnasium, nor the other way round.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from marl_uav.envs.keys import GROUP
    from marl_uav.envs.pettingzoo_env import UAVForwardingEnv, parallel_env
    from marl_uav.envs.torchrl_env import BACKENDS, NativeUAVEnv, make_torchrl_env

_HOMES = {
    "BACKENDS": "marl_uav.envs.torchrl_env",
    "GROUP": "marl_uav.envs.keys",
    "NativeUAVEnv": "marl_uav.envs.torchrl_env",
    "UAVForwardingEnv": "marl_uav.envs.pettingzoo_env",
    "make_torchrl_env": "marl_uav.envs.torchrl_env",
    "parallel_env": "marl_uav.envs.pettingzoo_env",
}

__all__ = [
    "BACKENDS",
    "GROUP",
    "NativeUAVEnv",
    "UAVForwardingEnv",
    "make_torchrl_env",
    "parallel_env",
]


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value  # once
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES})
