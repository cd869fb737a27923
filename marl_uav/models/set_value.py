"""MAPPO's centralised value on the global state read as sets: any layout, any size.

The global state (``Simulator.state``, MODEL.md "Observation") holds every UAV's position,
every SN's position and every SN's AoI once, positions divided by ``area_size``:

=====================================  ===========  ===============================
slice                                  size         content
=====================================  ===========  ===============================
``[0, 2 N_UAV)``                       2 N_UAV      UAV positions ``x_0, y_0, ...``
``[2 N_UAV, 2 N_UAV + 2 N_SN)``        2 N_SN       SN positions
``[2 N_UAV + 2 N_SN, 2 N_UAV + 3 N_SN)``  N_SN      SN AoI ``min(A_i / T, 1)``
=====================================  ===========  ===============================

``CentralisedSetValueNet`` embeds each SN and each UAV with one shared MLP per element type,
pools both sets by mean and max (DeepSets, BenchMARL's ``Deepsets``), and gives each UAV
its value from its own embedding and the two pooled vectors. The SN set is read once per
state, not once per agent, and no weight depends on ``N_SN`` or ``N_UAV``: SNs in any order
give the same values, UAVs in another order give their values in that order.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from marl_uav.core.config import ScenarioConfig
from marl_uav.core.observation import ObservationLayout, StateParts
from marl_uav.models.encoders import Activation, mlp
from marl_uav.models.set_encoder import ElementMLP, normalised_comm_radius

__all__ = ["SN_STATE_FEATURES", "UAV_STATE_FEATURES", "CentralisedSetValueNet"]

# Per-element features computed from the state, in order (observation units).
SN_STATE_FEATURES = ("x", "y", "aoi", "nearest_uav_distance", "uavs_in_range")
UAV_STATE_FEATURES = ("x", "y", "nearest_uav_distance", "sns_in_range", "aoi_in_range")


class CentralisedSetValueNet(nn.Module):
    """Every UAV's state value from the global state as an SN set and a UAV set.

    Args:
        n_uav: UAVs in the scenario (splits the state: the UAVs come first).
        comm_radius: DPAM radius in observation units (``normalised_comm_radius``).
        embed_dim: size of every element embedding.
        hidden_sizes: hidden layers of the per-UAV value head.
        activation: activation name or class of every MLP.
        chunk_size: states whose SN sets are embedded and pooled at a time (``None``: all at
            once), as ``SetEncoder`` does: the ``(states, N_SN, embed_dim)`` tensors stay a
            few MB and in cache. The result does not depend on it.
    """

    def __init__(
        self,
        n_uav: int,
        comm_radius: float,
        embed_dim: int = 32,
        hidden_sizes: Sequence[int] = (256,),
        activation: Activation = "relu",
        chunk_size: int | None = 512,
    ) -> None:
        super().__init__()
        if n_uav < 1:
            raise ValueError(f"n_uav must be >= 1, got {n_uav}")
        if chunk_size is not None and chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1 or None, got {chunk_size!r}")
        self.chunk_size = chunk_size
        self.n_uav = n_uav
        self.comm_radius = float(comm_radius)  # a float: the weights load at any size
        # Features end in a ones column (ElementMLP: ~122,000 SN rows of 5 features a minibatch).
        self.sn_embed = ElementMLP(len(SN_STATE_FEATURES), (embed_dim,), activation)
        self.uav_embed = ElementMLP(len(UAV_STATE_FEATURES), (embed_dim,), activation)
        self.embed_dim = embed_dim
        # own embedding + mean and max of the UAV set + mean and max of the SN set
        self.head = mlp(5 * embed_dim, hidden_sizes, 1, activation)

    def resize(self, scenario: ScenarioConfig) -> None:
        """Read ``scenario``'s states from now on (its ``n_uav`` and DPAM radius in its
        field's units); the weights stay as they are."""
        self.n_uav = scenario.n_uav
        self.comm_radius = normalised_comm_radius(scenario)

    def split(self, state: Tensor) -> StateParts:
        """``state (..., 2 N_UAV + 3 N_SN)`` into UAV ``(..., U, 2)``, SN ``(..., N, 2)``
        positions and SN AoI ``(..., N)``; ``N_SN`` is inferred.

        Raises:
            ValueError: the size fits no ``N_SN >= 1`` with this ``N_UAV``.
        """
        layout = ObservationLayout.infer(self.n_uav, state.shape[-1], what="a state")
        return layout.split_state(state)

    def forward(self, state: Tensor) -> Tensor:
        """``state (..., state_dim)`` to every UAV's value ``(..., N_UAV, 1)``."""
        uav, sn, aoi = self.split(state)
        # (..., N, U) SN-UAV and (..., U, U) UAV-UAV distances: once per state.
        sn_uav = torch.cdist(sn, uav)
        in_range = (sn_uav <= self.comm_radius).to(state.dtype)
        uav_uav = torch.cdist(uav, uav)
        eye = torch.eye(self.n_uav, dtype=torch.bool, device=state.device)
        uav_uav = uav_uav.masked_fill(eye, float("inf")).amin(-1)
        if self.n_uav == 1:  # no other UAV: a distance of one side of the field
            uav_uav = torch.ones_like(uav_uav)
        sn_features = torch.stack(
            [sn[..., 0], sn[..., 1], aoi, sn_uav.amin(-1), in_range.mean(-1), torch.ones_like(aoi)],
            dim=-1,
        )
        uav_features = torch.stack(
            [
                uav[..., 0],
                uav[..., 1],
                uav_uav,
                in_range.mean(-2),
                (in_range * aoi.unsqueeze(-1)).sum(-2) / in_range.sum(-2).clamp(min=1.0),
                torch.ones_like(uav_uav),
            ],
            dim=-1,
        )
        uavs = self.uav_embed(uav_features)  # (..., U, E)
        pooled = torch.cat([uavs.mean(-2), uavs.amax(-2), self._pool_sns(sn_features)], dim=-1)
        # The head's first layer on [own, pooled]: the pooled part is the same for every UAV
        # of a state, so it is projected once per state, not once per UAV (exactly the layer;
        # with no hidden layer it is the output layer and head[1:] is empty).
        first = self.head[0]
        own_weight, pooled_weight = first.weight.split([self.embed_dim, 4 * self.embed_dim], 1)
        hidden = (
            F.linear(uavs, own_weight) + F.linear(pooled, pooled_weight, first.bias)[..., None, :]
        )
        return self.head[1:](hidden)

    def _pool_sns(self, features: Tensor) -> Tensor:
        """SN features ``(..., N, 6)`` to the mean and max of their embeddings ``(..., 2 E)``."""
        rows = features.reshape(-1, *features.shape[-2:])
        if self.chunk_size is None or rows.shape[0] <= self.chunk_size:
            chunks = [rows]
        else:
            chunks = rows.split(self.chunk_size)
        pooled = []
        for chunk in chunks:
            sns = self.sn_embed(chunk)  # (rows, N, E)
            pooled.append(torch.cat([sns.mean(-2), sns.amax(-2)], dim=-1))
        return torch.cat(pooled).reshape(*features.shape[:-2], 2 * self.embed_dim)
