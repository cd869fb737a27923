"""Neural networks: the LNGRU, temporal attention, observation encoders, actor and critics."""

from __future__ import annotations

from marl_uav.models.attention import TemporalAttention
from marl_uav.models.encoders import (
    Identity,
    MLPEncoder,
    TLAEncoder,
    WindowEncoder,
    WithAgentId,
    make_activation,
    mlp,
)
from marl_uav.models.lngru import LNGRU, LNGRUCell, grouped_layer_norm
from marl_uav.models.networks import (
    ActorNet,
    CentralisedQNet,
    CentralisedValueNet,
    DeterministicHead,
    QNet,
    ValueNet,
)
from marl_uav.models.set_encoder import SetEncoder, SetTLAEncoder

__all__ = [
    "LNGRU",
    "ActorNet",
    "CentralisedQNet",
    "CentralisedValueNet",
    "DeterministicHead",
    "Identity",
    "LNGRUCell",
    "MLPEncoder",
    "QNet",
    "SetEncoder",
    "SetTLAEncoder",
    "TLAEncoder",
    "TemporalAttention",
    "ValueNet",
    "WindowEncoder",
    "WithAgentId",
    "grouped_layer_norm",
    "make_activation",
    "mlp",
]
