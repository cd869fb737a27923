"""Neural networks: the LNGRU, temporal attention, observation encoders, actor and critics."""

from __future__ import annotations

from marl_uav.models.attention import TemporalAttention
from marl_uav.models.encoders import MLPEncoder, TLAEncoder, make_activation, mlp
from marl_uav.models.lngru import LNGRU, LNGRUCell, grouped_layer_norm
from marl_uav.models.networks import ActorNet, CentralisedQNet, QNet

__all__ = [
    "LNGRU",
    "ActorNet",
    "CentralisedQNet",
    "LNGRUCell",
    "MLPEncoder",
    "QNet",
    "TLAEncoder",
    "TemporalAttention",
    "grouped_layer_norm",
    "make_activation",
    "mlp",
]
