"""Environments: the PettingZoo ParallelEnv and the TorchRL envs, thin simulator adapters."""

from marl_uav.envs.keys import GROUP
from marl_uav.envs.pettingzoo_env import UAVForwardingEnv, parallel_env
from marl_uav.envs.torchrl_env import BACKENDS, NativeUAVEnv, make_torchrl_env

__all__ = [
    "BACKENDS",
    "GROUP",
    "NativeUAVEnv",
    "UAVForwardingEnv",
    "make_torchrl_env",
    "parallel_env",
]
