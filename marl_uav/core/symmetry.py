"""The diagonal mirror: the one exact symmetry of the paper's field.

The field is the square ``[0, L]^2`` and MODEL.md's BS stands at ``(1000, 1000, 0)``, on the
line ``x = y``; every equation of the slot (the move and its clipping, DPAM, the G2A, A2A and
A2G links, the propulsion energy) reads positions through distances and speeds only. So the
map ``(x, y) -> (y, x)`` of every UAV and SN takes a state to another of the same
distribution (starts and resampled layouts are uniform on the square), and the mirrored
actions ``(a_y, a_x)`` give it the same rewards and the mirrored next state
(``tests/test_symmetry.py`` steps both). A teacher's label at a state is then a label at its
mirror, for free: ``algorithm.mirror_labels`` (DAgger) trains on both.
"""

from __future__ import annotations

from torch import Tensor

from marl_uav.core.config import ScenarioConfig
from marl_uav.core.observation import ObservationLayout, ObservationParts

__all__ = ["is_mirror_symmetric", "mirror_action", "mirror_observation"]


def is_mirror_symmetric(scenario: ScenarioConfig) -> bool:
    """Whether ``scenario``'s BS lies on the diagonal ``x = y`` (the field is square)."""
    x, y, _ = scenario.bs_position
    return x == y


def mirror_observation(obs: Tensor, layout: ObservationLayout) -> Tensor:
    """``obs (..., obs_dim)`` of the mirrored state: every position's ``x`` and ``y`` swapped,
    the AoI as it is (positions are divided by ``area_size``, so the mirror is the same)."""
    parts = layout.split(obs)
    return layout.join(
        ObservationParts(
            own=parts.own.flip(-1),
            uavs=parts.uavs.flip(-1),
            sn_positions=parts.sn_positions.flip(-1),
            sn_aoi=parts.sn_aoi,
        )
    )


def mirror_action(action: Tensor) -> Tensor:
    """``action (..., 2)`` mirrored: ``(a_x, a_y) -> (a_y, a_x)``."""
    return action.flip(-1)
