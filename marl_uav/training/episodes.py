"""Evaluate a policy over K episodes run side by side in one batched ``Simulator``.

``run_episodes`` returns per-episode, per-agent tensors (for notebooks and plots);
``evaluate`` reduces them to the headline metrics of the paper: time-averaged AoI,
energy, forwarded fraction Q, coverage and the agents' returns.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from marl_uav.console.progress import progress_bar
from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.core.simulator import Simulator, SlotResult
from marl_uav.policies.heuristics import make_heuristic

PolicyLike = Callable[[Tensor], Tensor]


def as_policy(policy: Any, scenario: ScenarioConfig, seed: int = 0) -> PolicyLike:
    """The ``obs -> action`` callable that ``policy`` stands for.

    Args:
        policy: a heuristic name (``random``, ``static``, ``greedy``, built with ``seed``),
            an algorithm (anything with ``evaluation_policy``: its deterministic policy),
            or already a callable ``(B, U, obs_dim) -> (B, U, 2)`` (returned as it is).
        scenario: the scenario a heuristic given by name is built for.
        seed: seed of a heuristic given by name.

    Raises:
        TypeError: ``policy`` is none of these.
    """
    if isinstance(policy, str):
        return make_heuristic(policy, scenario, seed=seed)
    if callable(getattr(policy, "evaluation_policy", None)):
        return policy.evaluation_policy(deterministic=True)
    if not callable(policy):
        raise TypeError(
            f"policy must be a heuristic name, an algorithm or a callable, got {type(policy)!r}"
        )
    return policy


@dataclass
class EpisodeStats:
    """What K episodes produced. ``K`` episodes, ``T`` slots, ``U`` UAVs, ``S`` SNs.

    Attributes:
        rewards: ``(K, T, U)`` reward of every agent in every slot.
        energy: ``(K, U)`` energy of every UAV over the episode, in J.
        aoi: ``(K, T)`` slot AoI ``A(t)`` (mean over SNs after the update), in slots.
        q: ``(K, T)`` forwarded fraction ``Q`` of every slot.
        coverage: ``(K, U)`` share of the ``S T`` SN-slots served by each UAV (the sum
            over UAVs is the share served at all, since an SN has at most one UAV).
        rate_bs: ``(K, T)`` beamforming rate to the BS, in bit/s.
        speed: ``(K, T, U)`` flying speed, in m/s.
        collisions: ``(K, U)`` number of slots each UAV was in a collision.
        out_of_bounds: ``(K, U)`` number of slots each UAV aimed outside the area.
        trajectories: ``(K, T + 1, U, 2)`` UAV positions, from the start to the last slot.
    """

    rewards: Tensor
    energy: Tensor
    aoi: Tensor
    q: Tensor
    coverage: Tensor
    rate_bs: Tensor
    speed: Tensor
    collisions: Tensor
    out_of_bounds: Tensor
    trajectories: Tensor

    @property
    def returns(self) -> Tensor:
        """``(K, U)`` undiscounted episode return of every agent."""
        return self.rewards.sum(1)

    @property
    def time_avg_aoi(self) -> Tensor:
        """``(K,)`` time-averaged AoI of every episode (mean of ``A(t)`` over its slots)."""
        return self.aoi.mean(1)

    @property
    def energy_kj(self) -> Tensor:
        """``(K,)`` energy of all UAVs together per episode, in kJ."""
        return self.energy.sum(1) / 1e3

    @property
    def total_coverage(self) -> Tensor:
        """``(K,)`` share of SN-slots served by some UAV."""
        return self.coverage.sum(1)


def play(policy: PolicyLike, simulator: Simulator, steps: int) -> Iterator[SlotResult | None]:
    """Reset every environment of ``simulator`` (and the policy's memory: ``policy.reset``
    if it has one), then act for ``steps`` slots.

    Yields ``None`` once reset (the start), then each slot's result.
    """
    simulator.reset()
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(torch.ones(simulator.num_envs, dtype=torch.bool, device=simulator.device))
    yield None
    for _ in range(steps):
        yield simulator.step(policy(simulator.observations()))


@torch.no_grad()
def run_episodes(
    policy: PolicyLike,
    simulator: Simulator,
    max_steps: int | None = None,
    progress: bool = False,
) -> EpisodeStats:
    """Reset every environment of ``simulator`` and run ``policy`` for one episode in each.

    Calls ``policy.reset(mask)`` first if the policy has it (stateful learned policies).

    Args:
        policy: maps ``(B, U, obs_dim)`` observations to ``(B, U, 2)`` actions.
        simulator: its ``num_envs`` is the number of episodes ``K``; its seed fixes the starts.
        max_steps: slots to run; default the scenario's ``episode_length``.
        progress: a tqdm bar over the slots (on a terminal only, ``marl_uav.console.progress``).
    """
    c = simulator.config
    steps = c.episode_length if max_steps is None else int(max_steps)
    if steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {steps}")
    slots = play(policy, simulator, steps)
    next(slots)  # the start
    trajectory = [simulator.uav_pos.clone()]
    desc = f"{simulator.num_envs} episodes"
    # leave=False: the bar gives way to the caller's own line (or its outer bar) when done.
    slots = progress_bar(slots, enabled=progress, total=steps, desc=desc, unit="slot", leave=False)
    rewards, energy, aoi, q, served, rate_bs, speed, collision, oob = ([] for _ in range(9))
    for result in slots:
        trajectory.append(simulator.uav_pos.clone())
        rewards.append(result.reward)
        energy.append(result.energy)
        aoi.append(result.aoi_mean)
        q.append(result.q_fraction)
        served.append(result.served)
        rate_bs.append(result.rate_bs)
        speed.append(result.speed)
        collision.append(result.collision)
        oob.append(result.out_of_bounds)
    return EpisodeStats(
        rewards=torch.stack(rewards, 1),
        energy=torch.stack(energy, 1).sum(1),
        aoi=torch.stack(aoi, 1),
        q=torch.stack(q, 1),
        coverage=torch.stack(served, 1).sum(1).to(torch.float32) / (c.n_sn * steps),
        rate_bs=torch.stack(rate_bs, 1),
        speed=torch.stack(speed, 1),
        collisions=torch.stack(collision, 1).sum(1),
        out_of_bounds=torch.stack(oob, 1).sum(1),
        trajectories=torch.stack(trajectory, 1),
    )


def summarize(stats: EpisodeStats) -> dict[str, float]:
    """Reduce ``EpisodeStats`` to scalar metrics (means over episodes, plus some stds).

    Keys: ``time_avg_aoi``, ``energy_kj``, ``q_fraction``, ``coverage``, ``return_mean``,
    ``return_uav_{j}``, ``energy_kj_uav_{j}``, ``coverage_uav_{j}``, ``collision_rate``,
    ``out_of_bounds_rate``, ``episodes``, and
    ``*_std`` (standard deviation across episodes; 0 for one episode) of
    ``time_avg_aoi``, ``energy_kj``, ``coverage`` and ``return_mean``.
    """
    k, steps, u = stats.rewards.shape

    def std(x: Tensor) -> float:
        return float(x.std()) if x.numel() > 1 else 0.0

    returns = stats.returns
    out: dict[str, float] = {
        "time_avg_aoi": float(stats.time_avg_aoi.mean()),
        "time_avg_aoi_std": std(stats.time_avg_aoi),
        "energy_kj": float(stats.energy_kj.mean()),
        "energy_kj_std": std(stats.energy_kj),
        "q_fraction": float(stats.q.mean()),
        "coverage": float(stats.total_coverage.mean()),
        "coverage_std": std(stats.total_coverage),
        "return_mean": float(returns.mean()),
        "return_mean_std": std(returns.mean(1)),
    }
    out.update({f"return_uav_{j}": float(returns[:, j].mean()) for j in range(u)})
    # Per agent: each UAV's energy (kJ per episode) and share of SN-slots it served.
    out.update({f"energy_kj_uav_{j}": float(stats.energy[:, j].mean()) / 1e3 for j in range(u)})
    out.update({f"coverage_uav_{j}": float(stats.coverage[:, j].mean()) for j in range(u)})
    out["collision_rate"] = float(stats.collisions.sum()) / (k * steps * u)
    out["out_of_bounds_rate"] = float(stats.out_of_bounds.sum()) / (k * steps * u)
    out["episodes"] = k
    return out


def evaluate(
    policy: PolicyLike | str | Any,
    scenario: str | ScenarioConfig | dict[str, Any] = "paper",
    episodes: int = 10,
    seed: int = 0,
    device: str | torch.device = "cpu",
    progress: bool = False,
    max_steps: int | None = None,
    **overrides: Any,
) -> dict[str, float]:
    """Run ``episodes`` episodes at once in one ``Simulator(cfg, episodes, seed=seed)``.

    The same ``seed`` gives the same starts; a policy given by name is built with that
    seed too, so the whole evaluation repeats exactly. (A policy object with its own
    generator, such as ``RandomPolicy``, continues its stream: build a fresh one to repeat.)

    Args:
        policy: a callable ``(B, U, obs_dim) -> (B, U, 2)`` (a learned policy's ``reset``
            is called first), a heuristic name (``random``, ``static``, ``greedy``), or an
            algorithm (its deterministic ``evaluation_policy``).
        scenario: a preset name, a ``ScenarioConfig`` or a mapping of its fields.
        episodes: number of episodes ``K`` (the simulator's batch size).
        seed: seed of the simulator (UAV starts, resampled layouts).
        device: torch device of the simulator.
        progress: a tqdm bar over the slots (on a terminal only).
        max_steps: slots per episode; default the scenario's ``episode_length``.
        **overrides: scenario fields by name, e.g. ``n_sn=30``.

    Returns:
        The metrics of ``summarize``: ``time_avg_aoi``, ``energy_kj``, ``q_fraction``,
        ``coverage``, ``return_mean``, ``return_uav_{j}``, ``episodes`` and stds.
    """
    cfg = make_scenario(scenario, **overrides)
    policy = as_policy(policy, cfg, seed)
    simulator = Simulator(cfg, num_envs=episodes, device=device, seed=seed)
    return summarize(run_episodes(policy, simulator, max_steps=max_steps, progress=progress))
