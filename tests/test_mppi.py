"""The MPPI planning reference: never below its greedy warm start, and wired as algorithm=mppi."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from marl_uav.core import Simulator, make_scenario
from marl_uav.policies.heuristics import GreedyPolicy
from marl_uav.policies.mppi import MPPIPlanner, state_from_observations
from marl_uav.training.episodes import evaluate, run_episodes

# Small and quick: 12 SNs, 2 UAVs, 30-slot episodes.
SMALL = {"episode_length": 30}
FAST = {"samples": 16, "horizon": 6, "iterations": 2}


def _greedy_return(sim: Simulator, horizon: int) -> torch.Tensor:
    """``(B,)`` fleet return of greedy, closed loop, over ``horizon`` slots from ``sim``."""
    ahead = sim.branch(1)
    policy, total = GreedyPolicy(sim.config), torch.zeros(sim.num_envs)
    for _ in range(min(horizon, sim.config.episode_length - int(sim.t.max()))):
        total += ahead.step(policy(ahead.observations())).reward.sum(-1)
    return total


@pytest.mark.parametrize("method", ["mppi", "cem"])
def test_every_plan_scores_at_least_greedy_from_the_same_state(method: str) -> None:
    cfg = make_scenario("small", **SMALL)
    sim = Simulator(cfg, 3, seed=1)
    sim.reset()
    planner = MPPIPlanner(cfg, **FAST, method=method, elites=4, seed=2)
    improved = 0
    for _ in range(cfg.episode_length):
        plan = planner.plan(sim.snapshot())
        assert plan.action.shape == (3, cfg.n_uav, 2)
        assert plan.sequence.shape == (3, FAST["horizon"], cfg.n_uav, 2)
        assert torch.linalg.vector_norm(plan.sequence, dim=-1).max() <= 1.0 + 1e-6
        # Candidate 0 is greedy's own closed-loop sequence: it scores what greedy scores.
        torch.testing.assert_close(plan.greedy_value, _greedy_return(sim, FAST["horizon"]))
        assert (plan.value >= plan.greedy_value).all()
        improved += int((plan.value > plan.greedy_value + 1e-3).sum())
        sim.step(plan.action)
    assert improved > 0
    # Planning left the simulator's own state alone: it reached the episode's end.
    assert bool(sim.last.truncated.all())


def test_planner_improves_on_greedy_over_whole_episodes() -> None:
    cfg = make_scenario("small", **SMALL)
    greedy = evaluate("greedy", cfg, episodes=4, seed=3)
    planned = evaluate(MPPIPlanner(cfg, **FAST, seed=0), cfg, episodes=4, seed=3)
    # The fleet return is what it plans for (AoI here is already near 0 under greedy).
    assert planned["return_mean"] > greedy["return_mean"]


def test_observations_and_simulator_give_the_same_plan_and_runs_repeat() -> None:
    cfg = make_scenario("small", **SMALL)
    sim = Simulator(cfg, 2, seed=4)
    sim.reset()
    from_obs, from_sim = MPPIPlanner(cfg, **FAST, seed=5), MPPIPlanner(cfg, **FAST, seed=5)
    from_obs.reset(torch.ones(2, dtype=torch.bool))
    for _ in range(8):
        state = state_from_observations(sim.observations(), cfg, sim.t.clone())
        torch.testing.assert_close(state.uav_pos, sim.uav_pos, rtol=0, atol=1e-4)
        torch.testing.assert_close(state.aoi, sim.aoi, rtol=0, atol=1e-5)
        action = from_obs(sim.observations())
        torch.testing.assert_close(action, from_sim.act(sim), rtol=0, atol=1e-4)
        sim.step(action)
    # The planner counts slots itself (observations do not hold t).
    torch.testing.assert_close(from_obs._t, sim.t)
    first = run_episodes(MPPIPlanner(cfg, **FAST, seed=6), Simulator(cfg, 2, seed=7))
    again = run_episodes(MPPIPlanner(cfg, **FAST, seed=6), Simulator(cfg, 2, seed=7))
    torch.testing.assert_close(first.rewards, again.rewards, rtol=0, atol=0)


def test_bad_settings_name_the_key() -> None:
    cfg = make_scenario("small")
    with pytest.raises(ValueError, match="samples must be an integer >= 2"):
        MPPIPlanner(cfg, samples=1)
    with pytest.raises(ValueError, match="method must be one of"):
        MPPIPlanner(cfg, method="ilqr")
    with pytest.raises(ValueError, match=r"elites must be in \[1, samples=8\]"):
        MPPIPlanner(cfg, samples=8, elites=9)


def _evaluate_app(overrides: list[str], run_dir: Path) -> dict:
    from marl_uav.experiments.evaluate import run_evaluation
    from marl_uav.training.config import compose_config

    return run_evaluation(compose_config(overrides, "evaluate"), run_dir, overrides)


def test_algorithm_mppi_runs_through_the_evaluate_app(tmp_path: Path) -> None:
    knobs = ["algorithm.samples=16", "algorithm.horizon=6", "algorithm.iterations=2"]
    overrides = ["algorithm=mppi", "scenario=small", "scenario.episode_length=30", "episodes=2"]
    result = _evaluate_app([*overrides, *knobs, "gif_steps=2", "gif_dpi=20"], tmp_path)
    assert result["algorithm"] == "mppi" and result["frames"] == 0
    assert Path(result["gif"]).exists()
    cfg = make_scenario("small", **SMALL)
    expected = evaluate(MPPIPlanner(cfg, **FAST, seed=0), cfg, episodes=2, seed=0)
    assert result["time_avg_aoi"] == pytest.approx(expected["time_avg_aoi"])
    with pytest.raises(ValueError, match="algorithm.temperature must be > 0"):
        _evaluate_app([*overrides, "algorithm.temperature=0"], tmp_path)
