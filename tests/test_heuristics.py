"""Heuristic policies and the batched evaluation: bounds, convergence, solvability, seeds."""

from __future__ import annotations

import math

import pytest
import torch

from marl_uav.core import Simulator, make_scenario
from marl_uav.policies import (
    GreedyPolicy,
    RandomPolicy,
    StaticPolicy,
    make_heuristic,
    parse_observation,
)
from marl_uav.training.episodes import evaluate, run_episodes

NAMES = ("random", "static", "greedy")


def _observations(scenario: str, num_envs: int, seed: int) -> torch.Tensor:
    """Observations of ``num_envs`` fresh environments with random AoI."""
    cfg = make_scenario(scenario)
    sim = Simulator(cfg, num_envs, seed=seed)
    aoi = torch.rand(num_envs, cfg.n_sn, generator=torch.Generator().manual_seed(seed))
    sim.reset(aoi=aoi * cfg.episode_length)
    return sim.observations()


@pytest.mark.parametrize("name", NAMES)
def test_actions_bounded_with_batched_shape(name: str) -> None:
    cfg = make_scenario("paper")
    obs = _observations("paper", 6, seed=3).reshape(2, 3, cfg.n_uav, cfg.obs_dim)
    actions = make_heuristic(name, cfg, seed=1)(obs)
    assert actions.shape == (2, 3, cfg.n_uav, 2)
    assert torch.isfinite(actions).all()
    assert actions.abs().max() <= 1.0 + 1e-6
    assert torch.linalg.vector_norm(actions, dim=-1).max() <= 1.0 + 1e-6
    # Not a policy that always hovers.
    assert actions.abs().max() > 0.1


@pytest.mark.parametrize("name", ("static", "greedy"))
def test_deterministic_policies_are_decentralised(name: str) -> None:
    """Each agent's action depends on its own row only: batching and slicing agree."""
    cfg = make_scenario("paper")
    obs = _observations("paper", 4, seed=5)
    policy = make_heuristic(name, cfg)
    together = policy(obs)
    for j in range(cfg.n_uav):
        alone = policy(obs[:, j : j + 1].contiguous().unsqueeze(1)).squeeze(1)
        # The agent's own row, alone, as a (B, 1, 1, obs_dim) batch.
        torch.testing.assert_close(alone[:, 0], together[:, j])


def test_parse_observation_recovers_positions() -> None:
    cfg = make_scenario("paper")
    sim = Simulator(cfg, 2, seed=0)
    sim.reset(aoi=torch.full((cfg.n_sn,), 7.0))
    view = parse_observation(sim.observations(), cfg)
    torch.testing.assert_close(view.uav_pos[:, :, 0], sim.uav_pos, atol=1e-3, rtol=0)
    # Agent 1 sees UAV 2 right after itself.
    torch.testing.assert_close(view.uav_pos[:, 1, 1], sim.uav_pos[:, 2], atol=1e-3, rtol=0)
    torch.testing.assert_close(view.sn_pos[:, 3], sim.sn_pos, atol=1e-3, rtol=0)
    torch.testing.assert_close(view.aoi, torch.full_like(view.aoi, 7.0))
    with pytest.raises(ValueError, match="observation size"):
        parse_observation(torch.zeros(2, cfg.n_uav, cfg.obs_dim + 1), cfg)


def test_make_heuristic_unknown_name_lists_allowed() -> None:
    with pytest.raises(KeyError, match="greedy"):
        make_heuristic("hover", make_scenario("small"))


def test_random_policy_reproducible_and_uniform() -> None:
    cfg = make_scenario("small")
    obs = torch.zeros(500, cfg.n_uav, cfg.obs_dim)
    first, again = RandomPolicy(cfg, seed=4)(obs), RandomPolicy(cfg, seed=4)(obs)
    torch.testing.assert_close(first, again, rtol=0, atol=0)
    assert not torch.equal(first, RandomPolicy(cfg, seed=5)(obs))
    radius = torch.linalg.vector_norm(first, dim=-1)
    assert radius.max() <= 1.0 + 1e-6
    # Uniform over the disc's area: half the mass lies outside radius 1/sqrt(2).
    assert abs((radius > 1 / math.sqrt(2)).float().mean().item() - 0.5) < 0.06
    box = RandomPolicy(cfg, seed=4, region="box")(obs)
    assert box.abs().max() <= 1.0 and (torch.linalg.vector_norm(box, dim=-1) > 1.0).any()


def test_static_policy_converges_to_kmeans_centroids_and_hovers() -> None:
    cfg = make_scenario("paper")
    sim = Simulator(cfg, 3, seed=2)
    stats = run_episodes(StaticPolicy(cfg), sim)
    # The end positions are a k-means fixed point: each UAV is the centroid of its
    # Voronoi cell of SNs (computed here without the policy's code).
    cell = torch.cdist(sim.sn_pos, sim.uav_pos).argmin(-1)  # (B, S)
    member = torch.nn.functional.one_hot(cell, cfg.n_uav).float()  # (B, S, U)
    centroid = member.transpose(1, 2) @ sim.sn_pos / member.sum(1).unsqueeze(-1)
    assert (member.sum(1) > 0).all()
    assert torch.linalg.vector_norm(centroid - sim.uav_pos, dim=-1).max() < 2.0
    assert stats.speed[:, -10:].max() < 0.1
    # It did have to fly there.
    assert stats.speed[:, :5].max() > 5.0
    # A UAV on its hover point gets a zero action.
    assert StaticPolicy(cfg)(sim.observations()).abs().max() < 1e-3


def test_greedy_target_is_aoi_weighted_cell_centroid() -> None:
    cfg = make_scenario("small", n_sn=3, n_uav=2)
    sim = Simulator(cfg, 1, seed=0)
    sn = torch.tensor([[20.0, 20.0], [40.0, 20.0], [180.0, 180.0]])
    uav = torch.tensor([[30.0, 60.0], [170.0, 170.0]])
    policy = GreedyPolicy(cfg)
    sim.reset(sn_positions=sn, uav_positions=uav, aoi=torch.zeros(3))
    targets = policy.targets(parse_observation(sim.observations(), cfg))[0]
    # Zero AoI: the plain centroid of the cell.
    torch.testing.assert_close(
        targets, torch.tensor([[30.0, 20.0], [180.0, 180.0]]), atol=1e-3, rtol=0
    )
    sim.reset(sn_positions=sn, uav_positions=uav, aoi=torch.tensor([1.0, 3.0, 0.0]))
    targets = policy.targets(parse_observation(sim.observations(), cfg))[0]
    torch.testing.assert_close(targets[0], torch.tensor([35.0, 20.0]), atol=1e-2, rtol=0)
    # Flying there: at most one full-speed move, pointing at the target.
    action = policy(sim.observations())[0, 0]
    torch.testing.assert_close(
        action, torch.tensor([0.5, -4.0]) / math.hypot(0.5, 4.0), atol=1e-3, rtol=0
    )


def test_greedy_beats_random_on_paper_scenario() -> None:
    greedy = evaluate("greedy", "paper", episodes=4, seed=0)
    random = evaluate("random", "paper", episodes=4, seed=0)
    static = evaluate("static", "paper", episodes=4, seed=0)
    assert greedy["time_avg_aoi"] < 0.6 * random["time_avg_aoi"]
    assert static["time_avg_aoi"] < random["time_avg_aoi"]
    assert greedy["return_mean"] > random["return_mean"]


def test_evaluate_reproducible_and_keys() -> None:
    first = evaluate("random", "small", episodes=3, seed=7)
    assert first == evaluate("random", "small", episodes=3, seed=7)
    assert first != evaluate("random", "small", episodes=3, seed=8)
    cfg = make_scenario("small")
    per_agent = [first[f"return_uav_{j}"] for j in range(cfg.n_uav)]
    assert f"return_uav_{cfg.n_uav}" not in first
    assert first["return_mean"] == pytest.approx(sum(per_agent) / cfg.n_uav)
    assert first["episodes"] == 3
    for key in ("time_avg_aoi_std", "energy_kj_std"):
        assert first[key] >= 0.0


@pytest.mark.parametrize("name", NAMES)
def test_metrics_in_sane_ranges(name: str) -> None:
    cfg = make_scenario("small")
    metrics = evaluate(name, cfg, episodes=3, seed=0, max_steps=30)
    assert 0.0 <= metrics["coverage"] <= 1.0
    assert 0.0 <= metrics["q_fraction"] <= 1.0
    assert 0.0 <= metrics["time_avg_aoi"] <= 30.0
    # A rotary-wing UAV draws more than 100 W at any speed (P(v) has its minimum near 10 m/s).
    assert metrics["energy_kj"] > cfg.n_uav * 30 * 0.1


def test_run_episodes_shapes_and_consistency() -> None:
    cfg = make_scenario("small")
    k, steps = 3, 12
    sim = Simulator(cfg, k, seed=1)
    resets: list[torch.Tensor] = []

    class Recorder(GreedyPolicy):
        def reset(self, mask: torch.Tensor | None = None) -> None:
            resets.append(mask)

    stats = run_episodes(Recorder(cfg), sim, max_steps=steps)
    assert len(resets) == 1 and resets[0].shape == (k,) and bool(resets[0].all())
    u = cfg.n_uav
    assert stats.rewards.shape == (k, steps, u)
    assert stats.returns.shape == stats.energy.shape == stats.coverage.shape == (k, u)
    assert stats.aoi.shape == stats.q.shape == (k, steps)
    assert stats.trajectories.shape == (k, steps + 1, u, 2)
    torch.testing.assert_close(stats.trajectories[:, -1], sim.uav_pos)
    # One-slot moves are at most v_max * tau_move.
    hop = torch.linalg.vector_norm(stats.trajectories.diff(dim=1), dim=-1)
    assert hop.max() <= cfg.v_max * cfg.move_time + 1e-4
    assert (stats.total_coverage <= 1.0 + 1e-6).all() and (stats.coverage >= 0).all()
    assert (stats.energy_kj > 0).all()
    metrics = evaluate(Recorder(cfg), cfg, episodes=k, seed=1, max_steps=steps)
    assert metrics["time_avg_aoi"] == pytest.approx(float(stats.time_avg_aoi.mean()))
    assert metrics["coverage"] == pytest.approx(float(stats.total_coverage.mean()))


@pytest.mark.parametrize("name", NAMES)
def test_heuristic_algorithms_evaluate_like_their_names(name: str) -> None:
    """The registry's evaluation-only entries run the same policy as the heuristic's name;
    they are policies, not ``Algorithm``s with methods that raise."""
    from marl_uav.algorithms import get_algorithm
    from marl_uav.algorithms.base import Algorithm
    from marl_uav.algorithms.capabilities import BuildContext
    from marl_uav.algorithms.config import ModelConfig

    cfg = make_scenario("small")
    spec = get_algorithm(name)
    assert not spec.builder.trainable and not issubclass(spec.builder, Algorithm)
    assert spec.plugin is None  # built in: a run records no plugin module for it
    config = spec.config_class(name=name)
    algo = spec.builder(config, ModelConfig("mlp", 1), cfg, context=BuildContext(seed=5))
    # ``evaluate`` takes the algorithm itself and asks it for its evaluation policy.
    by_algorithm = evaluate(algo, cfg, episodes=2, seed=5, max_steps=20)
    assert by_algorithm == evaluate(name, cfg, episodes=2, seed=5, max_steps=20)
    assert not hasattr(algo, "update") and not hasattr(algo, "policy")


def test_evaluate_rejects_what_is_not_a_policy() -> None:
    with pytest.raises(TypeError, match="heuristic name, an algorithm or a callable"):
        evaluate(3.5, "small", episodes=1, max_steps=1)


def test_per_agent_energy_and_coverage_add_up_to_the_fleet_totals():
    from marl_uav.training.episodes import evaluate

    out = evaluate("greedy", scenario="small", episodes=3, seed=1)
    n = 2
    assert sum(out[f"energy_kj_uav_{j}"] for j in range(n)) == pytest.approx(out["energy_kj"])
    assert sum(out[f"coverage_uav_{j}"] for j in range(n)) == pytest.approx(out["coverage"])
    assert all(out[f"coverage_uav_{j}"] > 0 for j in range(n))
