"""Decentralised heuristic policies that read only the agents' observations.

Every policy maps observations ``(..., N_UAV, obs_dim)`` to actions ``(..., N_UAV, 2)``
with ``||a|| <= 1``, over any leading batch shape, with no loop over environments, agents
or sensor nodes. Each agent's row is handled on its own (decentralised execution): agent
``j`` sees itself first and the others in the order ``j+1, ..., j-1``, so "own" is always
index 0 of its view.

| name | policy |
|---|---|
| ``random`` | uniform actions in the unit disc (or box), from its own generator |
| ``static`` | fly to, then hover at, the centroid of the UAV's k-means cluster of SNs |
| ``greedy`` | fly toward the AoI-weighted centroid of the SNs in the UAV's Voronoi cell |
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import torch
from torch import Tensor

from marl_uav.core.config import ScenarioConfig
from marl_uav.core.observation import ObservationLayout, ObservationParts


@runtime_checkable
class Policy(Protocol):
    """Anything that maps ``(..., N_UAV, obs_dim)`` observations to ``(..., N_UAV, 2)`` actions."""

    def __call__(self, obs: Tensor) -> Tensor: ...


class ObservationView(NamedTuple):
    """One agent's observation by its named parts, in metres and slots.

    Shapes (for observations ``(..., N_UAV, obs_dim)``): ``uav_pos`` ``(..., N_UAV, N_UAV, 2)``
    (own position at index 0, then the others starting after the agent), ``sn_pos``
    ``(..., N_UAV, N_SN, 2)``, ``aoi`` ``(..., N_UAV, N_SN)``.
    """

    uav_pos: Tensor
    sn_pos: Tensor
    aoi: Tensor

    @classmethod
    def from_parts(cls, parts: ObservationParts, config: ScenarioConfig) -> ObservationView:
        """Undo the normalisation of the parts (positions over ``area_size``, AoI over ``T``)."""
        size = config.area_size
        return cls(
            parts.uav_positions * size,
            parts.sn_positions * size,
            parts.sn_aoi * config.episode_length,
        )


def parse_observation(obs: Tensor, config: ScenarioConfig) -> ObservationView:
    """The named parts of flat observations (``ObservationLayout.split``), in metres and slots.

    Args:
        obs: ``(..., N_UAV, 2 N_UAV + 3 N_SN)`` observations.
        config: the scenario that produced them.

    Raises:
        ValueError: the last dimension is not ``config.obs_dim``.
    """
    if obs.shape[-1] != config.obs_dim:
        raise ValueError(f"observation size must be {config.obs_dim}, got {obs.shape[-1]}")
    return ObservationView.from_parts(ObservationLayout.from_scenario(config).split(obs), config)


def velocity_action(own: Tensor, target: Tensor, config: ScenarioConfig) -> Tensor:
    """Action that flies from ``own`` toward ``target`` (both ``(..., 2)``, metres).

    ``a = (target - own) / (v_max tau_move)``, capped at norm 1: a UAV reaches a target
    within one move's reach exactly, and hovers (``a = 0``) once it sits on it.
    """
    action = (target - own) / (config.v_max * config.move_time)
    norm = torch.linalg.vector_norm(action, dim=-1, keepdim=True)
    return action / norm.clamp(min=1.0)


def nearest_index(points: Tensor, centres: Tensor) -> Tensor:
    """Index of the nearest centre of every point; ties go to the lower index.

    Args:
        points: ``(..., N, 2)``; centres: ``(..., K, 2)``.

    Returns:
        ``(..., N)`` long.
    """
    d2 = (points.unsqueeze(-2) - centres.unsqueeze(-3)).square().sum(-1)
    return d2.argmin(-1)


def weighted_centroids(
    points: Tensor, assignment: Tensor, weights: Tensor, k: int, fallback: Tensor
) -> Tensor:
    """Weighted centroid of the points assigned to each of ``k`` clusters.

    Args:
        points: ``(..., N, 2)``; assignment: ``(..., N)`` long in ``[0, k)``;
        weights: ``(..., N)`` non-negative; k: number of clusters;
        fallback: ``(..., k, 2)`` value of empty clusters.
    """
    member = torch.nn.functional.one_hot(assignment, k).to(points.dtype) * weights.unsqueeze(-1)
    mass = member.sum(-2)  # (..., k)
    sums = member.transpose(-1, -2) @ points  # (..., k, 2)
    centroid = sums / mass.clamp(min=torch.finfo(points.dtype).tiny).unsqueeze(-1)
    return torch.where((mass > 0).unsqueeze(-1), centroid, fallback)


def lloyd_kmeans(points: Tensor, init: Tensor, max_iter: int = 100) -> tuple[Tensor, Tensor]:
    """Lloyd's k-means from given initial centres; empty clusters keep their centre.

    Deterministic and batched over the leading dims; stops early once no assignment
    changes anywhere in the batch (then every centre is a fixed point).

    Args:
        points: ``(..., N, 2)``; init: ``(..., K, 2)`` initial centres (centre ``k``
            stays cluster ``k``).
        max_iter: upper bound on the iterations.

    Returns:
        Centres ``(..., K, 2)`` and the assignment ``(..., N)`` of the last iteration.
    """
    k = init.shape[-2]
    ones = torch.ones(points.shape[:-1], dtype=points.dtype, device=points.device)
    centres = init
    assignment = nearest_index(points, centres)
    for _ in range(max_iter):
        centres = weighted_centroids(points, assignment, ones, k, centres)
        new_assignment = nearest_index(points, centres)
        if torch.equal(new_assignment, assignment):
            break
        assignment = new_assignment
    return centres, assignment


class RandomPolicy:
    """Uniform random actions, in the unit disc (default) or the box ``[-1, 1]^2``.

    Args:
        config: the scenario (only ``n_uav`` is used, for shape checks).
        seed: seed of the policy's own generator (actions are reproducible).
        region: ``"disc"`` (norm <= 1) or ``"box"`` (the simulator caps norms above 1).
    """

    def __init__(self, config: ScenarioConfig, seed: int = 0, region: str = "disc") -> None:
        if region not in ("disc", "box"):
            raise ValueError(f"region must be 'disc' or 'box', got {region!r}")
        self.config = config
        self.region = region
        # CPU generator: the same stream whatever device the observations live on.
        self.generator = torch.Generator().manual_seed(int(seed))

    def reset(self, mask: Tensor | None = None) -> None:
        """No state to reset."""

    def __call__(self, obs: Tensor) -> Tensor:
        shape = obs.shape[:-1]
        u = torch.rand(*shape, 2, generator=self.generator)
        if self.region == "box":
            action = 2.0 * u - 1.0
        else:
            # sqrt of the radius draw makes the density uniform over the disc's area.
            radius = u[..., 0].sqrt()
            angle = 2.0 * torch.pi * u[..., 1]
            action = torch.stack([radius * angle.cos(), radius * angle.sin()], -1)
        return action.to(device=obs.device, dtype=obs.dtype)


class StaticPolicy:
    """Fly to, then hover at, the centroid of the UAV's k-means cluster of SNs (k = N_UAV).

    Every agent runs Lloyd's algorithm on the SN positions it observes, started from the
    current UAV positions, and flies toward the centre that started at its own position.
    Stateless and deterministic: once the UAVs sit on a k-means fixed point, Lloyd from
    there returns the same centres, so each UAV keeps its cluster and hovers.

    Args:
        config: the scenario.
        max_iter: bound on Lloyd iterations per call.
    """

    # ``act(view)`` takes the observation's named parts (``ObservationPolicy`` feeds them)
    acts_on_parts = True

    def __init__(self, config: ScenarioConfig, max_iter: int = 100) -> None:
        self.config = config
        self.max_iter = max_iter

    def reset(self, mask: Tensor | None = None) -> None:
        """No state to reset."""

    def targets(self, view: ObservationView) -> Tensor:
        """``(..., N_UAV, 2)`` hover point of every agent, in metres."""
        centres, _ = lloyd_kmeans(view.sn_pos, view.uav_pos, self.max_iter)
        return centres[..., 0, :]

    def act(self, view: ObservationView) -> Tensor:
        """``(..., N_UAV, 2)`` actions from the observations' named parts."""
        return velocity_action(view.uav_pos[..., 0, :], self.targets(view), self.config)

    def __call__(self, obs: Tensor) -> Tensor:
        return self.act(parse_observation(obs, self.config))


class GreedyPolicy:
    """Fly toward the AoI-weighted centroid of the SNs in the UAV's Voronoi cell.

    The cell is the set of SNs nearer to this UAV than to any other (ties to the agent
    itself). Weights are ``AoI + epsilon`` so an all-zero AoI gives the plain centroid;
    a UAV with an empty cell hovers.

    Args:
        config: the scenario.
        epsilon: weight added to every AoI, in slots.
    """

    # ``act(view)`` takes the observation's named parts (``ObservationPolicy`` feeds them)
    acts_on_parts = True

    def __init__(self, config: ScenarioConfig, epsilon: float = 1e-3) -> None:
        self.config = config
        self.epsilon = epsilon

    def reset(self, mask: Tensor | None = None) -> None:
        """No state to reset."""

    def targets(self, view: ObservationView) -> Tensor:
        """``(..., N_UAV, 2)`` point every agent flies toward, in metres."""
        cell = nearest_index(view.sn_pos, view.uav_pos)
        centres = weighted_centroids(
            view.sn_pos, cell, view.aoi + self.epsilon, self.config.n_uav, view.uav_pos
        )
        return centres[..., 0, :]

    def act(self, view: ObservationView) -> Tensor:
        """``(..., N_UAV, 2)`` actions from the observations' named parts."""
        return velocity_action(view.uav_pos[..., 0, :], self.targets(view), self.config)

    def __call__(self, obs: Tensor) -> Tensor:
        return self.act(parse_observation(obs, self.config))


# The registry of heuristics: every list of them is this one (``algorithm=<name>`` too), in
# the order tables show them (the baselines a learner must beat, then random for scale).
HEURISTICS: dict[str, type] = {
    "static": StaticPolicy,
    "greedy": GreedyPolicy,
    "random": RandomPolicy,
}


def make_heuristic(
    name: str, config: ScenarioConfig, seed: int = 0
) -> RandomPolicy | StaticPolicy | GreedyPolicy:
    """Build a heuristic policy by name.

    Args:
        name: ``random``, ``static`` or ``greedy``.
        config: the scenario.
        seed: seed of the random policy (the others are deterministic).

    Raises:
        KeyError: an unknown name (the allowed names are listed).
    """
    if name not in HEURISTICS:
        raise KeyError(f"unknown heuristic {name!r}; allowed: {sorted(HEURISTICS)}")
    if name == "random":
        return RandomPolicy(config, seed=seed)
    return HEURISTICS[name](config)
