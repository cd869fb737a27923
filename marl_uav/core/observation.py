"""The observation and global-state layouts: the one place that says where each part sits.

The flat observation of UAV ``j`` (``Simulator.observations``, MODEL.md "Observation") is,
every position divided by ``area_size`` (so in ``[0, 1]``):

=========================================  ===============  ======================================
slice                                      size             content (``ObservationParts``)
=========================================  ===============  ======================================
``[0, 2)``                                 2                ``own``: own position ``x_j, y_j``
``[2, 2 N_UAV)``                           2 (N_UAV - 1)    ``uavs``: the other UAVs' ``x, y``,
                                                            cyclic order ``j+1, ..., j-1``
``[2 N_UAV, 2 N_UAV + 2 N_SN)``            2 N_SN           ``sn_positions``: ``x_0, y_0, ...``
``[2 N_UAV + 2 N_SN, 2 N_UAV + 3 N_SN)``   N_SN             ``sn_aoi``: ``min(A_i / T, 1)``
=========================================  ===============  ======================================

The global state (``Simulator.state``, a centralised critic's input) is every UAV's position
in index order, then the SN positions and AoI: ``StateParts``.

The simulator writes both with ``join`` / ``join_state``; the TorchRL env exposes the parts
as a composite beside the flat vector (``marl_uav.envs.keys.OBSERVATION_PARTS``); the
heuristics, the MPPI planner and the set encoders read them with ``split`` /
``split_state``. Nothing else slices an observation by offsets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor

from marl_uav.core.config import ScenarioConfig

__all__ = ["PART_NAMES", "ObservationLayout", "ObservationParts", "StateParts"]

# The parts' names, in the order of the flat vector.
PART_NAMES = ("own", "uavs", "sn_positions", "sn_aoi")


class ObservationParts(NamedTuple):
    """One UAV's observation by element type (``split`` returns views, no copies).

    Shapes: ``own (..., 2)`` and ``uavs (..., N_UAV - 1, 2)`` positions, ``sn_positions
    (..., N_SN, 2)``, ``sn_aoi (..., N_SN)``; ``sns`` joins the last two as ``(..., N_SN, 3)``.
    """

    own: Tensor
    uavs: Tensor
    sn_positions: Tensor
    sn_aoi: Tensor

    @property
    def sns(self) -> Tensor:
        """``(..., N_SN, 3)``: each SN's ``x, y, aoi`` (a copy)."""
        return torch.cat([self.sn_positions, self.sn_aoi.unsqueeze(-1)], dim=-1)

    @property
    def uav_positions(self) -> Tensor:
        """``(..., N_UAV, 2)``: every UAV's position, the observer first (a copy)."""
        return torch.cat([self.own.unsqueeze(-2), self.uavs], dim=-2)


class StateParts(NamedTuple):
    """The global state by element type: ``uav_positions (..., N_UAV, 2)`` in index order,
    ``sn_positions (..., N_SN, 2)``, ``sn_aoi (..., N_SN)`` (views of the flat state)."""

    uav_positions: Tensor
    sn_positions: Tensor
    sn_aoi: Tensor


def _sn_count(n_uav: int, size: int, what: str) -> int:
    sn_values = size - 2 * n_uav
    if sn_values < 3 or sn_values % 3:
        raise ValueError(
            f"{what} of {size} values fits no layout with n_uav={n_uav}: it must be "
            f"2 n_uav + 3 n_sn = {2 * n_uav} + 3 n_sn with n_sn >= 1 (is it built for the "
            "scenario's n_uav?)"
        )
    return sn_values // 3


@dataclass(frozen=True)
class ObservationLayout:
    """Where each part of one UAV's flat observation, and of the global state, sits.

    Args:
        n_uav: number of UAVs (the observing one included), ``>= 1``.
        n_sn: number of sensor nodes, ``>= 1``.
    """

    n_uav: int
    n_sn: int

    def __post_init__(self) -> None:
        for key in ("n_uav", "n_sn"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"ObservationLayout.{key} must be an integer >= 1, got {value!r}")

    @classmethod
    def from_scenario(cls, scenario: ScenarioConfig) -> ObservationLayout:
        """The layout of ``scenario``'s observations."""
        return cls(n_uav=scenario.n_uav, n_sn=scenario.n_sn)

    @classmethod
    def infer(cls, n_uav: int, obs_dim: int, what: str = "an observation") -> ObservationLayout:
        """The layout with ``n_uav`` UAVs whose observation (or state: the same size) has
        ``obs_dim`` values (``what`` names it in the error).

        Raises:
            ValueError: ``obs_dim`` is not ``2 n_uav + 3 n_sn`` for any ``n_sn >= 1``.
        """
        return cls(n_uav=n_uav, n_sn=_sn_count(n_uav, obs_dim, what))

    @property
    def obs_dim(self) -> int:
        """``2 N_UAV + 3 N_SN``, as ``ScenarioConfig.obs_dim``."""
        return 2 * self.n_uav + 3 * self.n_sn

    @property
    def state_dim(self) -> int:
        """The global state's size: the same ``2 N_UAV + 3 N_SN`` values."""
        return self.obs_dim

    @property
    def part_shapes(self) -> dict[str, tuple[int, ...]]:
        """Each part's trailing shape (after ``(..., N_UAV)``), in ``PART_NAMES`` order."""
        return {
            "own": (2,),
            "uavs": (self.n_uav - 1, 2),
            "sn_positions": (self.n_sn, 2),
            "sn_aoi": (self.n_sn,),
        }

    def _check(self, x: Tensor, what: str) -> None:
        if x.shape[-1] != self.obs_dim:
            raise ValueError(
                f"expected {what} (..., {self.obs_dim}) for n_uav={self.n_uav}, "
                f"n_sn={self.n_sn}, got {tuple(x.shape)}"
            )

    def split(self, obs: Tensor) -> ObservationParts:
        """Splits ``obs (..., obs_dim)`` into own position, other UAVs and SNs (views).

        Raises:
            ValueError: the last dim is not ``obs_dim``.
        """
        self._check(obs, "observations")
        u, n = self.n_uav, self.n_sn
        own, uavs, sn_xy, sn_aoi = obs.split((2, 2 * (u - 1), 2 * n, n), dim=-1)
        return ObservationParts(
            own=own,
            uavs=uavs.unflatten(-1, (u - 1, 2)),
            sn_positions=sn_xy.unflatten(-1, (n, 2)),
            sn_aoi=sn_aoi,
        )

    def join(self, parts: ObservationParts) -> Tensor:
        """The flat ``(..., obs_dim)`` observation of ``parts`` (``split``'s inverse)."""
        return torch.cat(
            [parts.own, parts.uavs.flatten(-2), parts.sn_positions.flatten(-2), parts.sn_aoi],
            dim=-1,
        )

    def split_state(self, state: Tensor) -> StateParts:
        """Splits the global ``state (..., state_dim)`` (views).

        Raises:
            ValueError: the last dim is not ``state_dim``.
        """
        self._check(state, "states")
        u, n = self.n_uav, self.n_sn
        uav, sn_xy, sn_aoi = state.split((2 * u, 2 * n, n), dim=-1)
        return StateParts(uav.unflatten(-1, (u, 2)), sn_xy.unflatten(-1, (n, 2)), sn_aoi)

    def join_state(self, parts: StateParts) -> Tensor:
        """The flat ``(..., state_dim)`` state of ``parts`` (``split_state``'s inverse)."""
        return torch.cat(
            [parts.uav_positions.flatten(-2), parts.sn_positions.flatten(-2), parts.sn_aoi],
            dim=-1,
        )
