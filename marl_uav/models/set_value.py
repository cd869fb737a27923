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
from torch import Tensor, nn

from marl_uav.core.observation import ObservationLayout, StateParts
from marl_uav.models.encoders import Activation, mlp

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
    """

    def __init__(
        self,
        n_uav: int,
        comm_radius: float,
        embed_dim: int = 32,
        hidden_sizes: Sequence[int] = (256,),
        activation: Activation = "relu",
    ) -> None:
        super().__init__()
        if n_uav < 1:
            raise ValueError(f"n_uav must be >= 1, got {n_uav}")
        self.n_uav = n_uav
        self.comm_radius = float(comm_radius)  # a float: the weights load at any size
        self.sn_embed = mlp(len(SN_STATE_FEATURES), (embed_dim,), activation=activation)
        self.uav_embed = mlp(len(UAV_STATE_FEATURES), (embed_dim,), activation=activation)
        # own embedding + mean and max of the UAV set + mean and max of the SN set
        self.head = mlp(5 * embed_dim, hidden_sizes, 1, activation)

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
            [sn[..., 0], sn[..., 1], aoi, sn_uav.amin(-1), in_range.mean(-1)], dim=-1
        )
        uav_features = torch.stack(
            [
                uav[..., 0],
                uav[..., 1],
                uav_uav,
                in_range.mean(-2),
                (in_range * aoi.unsqueeze(-1)).sum(-2) / in_range.sum(-2).clamp(min=1.0),
            ],
            dim=-1,
        )
        sns = self.sn_embed(sn_features)  # (..., N, E)
        uavs = self.uav_embed(uav_features)  # (..., U, E)
        pooled = torch.cat(
            [uavs.mean(-2), uavs.amax(-2), sns.mean(-2), sns.amax(-2)], dim=-1
        ).unsqueeze(-2)
        joint = torch.cat([uavs, pooled.expand(*uavs.shape[:-1], pooled.shape[-1])], dim=-1)
        return self.head(joint)
