"""Evaluation steps the env a method trains on: the same episodes, bit for bit, as the
raw-simulator loop it replaced (``old_run_episodes``, kept here as the reference), for a
heuristic and for a learner with a window."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
import torch
from tensordict import TensorDict

from marl_uav.core import Simulator, make_scenario
from marl_uav.envs.keys import ACTION, OBSERVATION, STEP_COUNT, WINDOW
from marl_uav.policies.modules import ObservationPolicy
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.environment import make_environment, model_window
from marl_uav.training.episodes import (
    EpisodeStats,
    evaluation_policy,
    make_evaluation_env,
    run_episodes,
)
from marl_uav.training.trainer import build_algorithm, make_train_env


@torch.no_grad()
def old_run_episodes(policy: Any, simulator: Simulator) -> EpisodeStats:
    """The raw-simulator loop of ``run_episodes`` before it stepped the training env:
    ``policy(simulator.observations())`` on a bare ``Simulator`` (a learner behind
    ``LearnedPolicy``, with its own window), the metrics from each slot's ``SlotResult``."""
    c = simulator.config
    steps = c.episode_length
    simulator.reset()
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(torch.ones(simulator.num_envs, dtype=torch.bool, device=simulator.device))
    trajectory = [simulator.uav_pos.clone()]
    slots = []
    for _ in range(steps):
        slots.append(simulator.step(policy(simulator.observations())))
        trajectory.append(simulator.uav_pos.clone())

    def stack(name: str) -> torch.Tensor:
        return torch.stack([getattr(s, name) for s in slots], 1)

    return EpisodeStats(
        rewards=stack("reward"),
        energy=stack("energy").sum(1),
        aoi=stack("aoi_mean"),
        q=stack("q_fraction"),
        coverage=stack("served").sum(1).to(torch.float32) / (c.n_sn * steps),
        rate_bs=stack("rate_bs"),
        speed=stack("speed"),
        collisions=stack("collision").sum(1),
        out_of_bounds=stack("out_of_bounds").sum(1),
        trajectories=torch.stack(trajectory, 1),
    )


def assert_same_episodes(old, new) -> None:
    for field in dataclasses.fields(old):
        if getattr(old, field.name) is None:
            continue
        torch.testing.assert_close(
            getattr(new, field.name), getattr(old, field.name), rtol=0, atol=0, msg=field.name
        )


@pytest.mark.parametrize("name", ["greedy", "random", "sac_tla"])
def test_the_env_path_repeats_the_raw_simulator_loop(name):
    settings = validate_config(
        compose_config([f"algorithm={name}", "scenario=small", "device=cpu", "seed=1"])
    )
    algo = build_algorithm(settings)
    cfg = settings.scenario
    old = old_run_episodes(algo.evaluation_policy(), Simulator(cfg, 3, seed=7))
    policy = evaluation_policy(algo, cfg)
    assert policy.window == model_window(settings.model)
    new = run_episodes(policy, make_evaluation_env(policy, cfg, 3, seed=7))
    assert_same_episodes(old, new)
    assert new.sn_pos.shape == (3, cfg.n_sn, 2)


def test_a_learner_is_scored_with_its_training_module_on_its_training_env():
    settings = validate_config(
        compose_config(["algorithm=sac_tla", "scenario=small", "device=cpu", "model.window=4"])
    )
    algo = build_algorithm(settings)
    policy = evaluation_policy(algo, settings.scenario)
    # no second implementation of its inputs: the training module's own steps (the window
    # encoder the same object, every parameter shared), its actor acting by its mode
    assert policy.module.module[0] is algo.policy.module[0]
    assert {id(p) for p in policy.module.parameters()} == {id(p) for p in algo.policy.parameters()}
    train_env = make_train_env(settings, num_envs=2)
    eval_env = make_evaluation_env(policy, settings.scenario, 2, seed=0)
    assert set(train_env.observation_spec.keys(True)) == set(eval_env.observation_spec.keys(True))
    assert WINDOW in eval_env.observation_spec.keys(True)


def test_a_seeded_env_starts_like_a_seeded_simulator():
    cfg = make_scenario("small")
    env = make_environment(cfg, 4, seed=11)
    td = env.reset()
    sim = Simulator(cfg, 4, seed=11)
    sim.reset()
    torch.testing.assert_close(td.get(OBSERVATION), sim.observations(), rtol=0, atol=0)


def test_an_observation_policy_resets_the_environments_at_step_zero():
    calls = []

    class Memory:
        def reset(self, mask):
            calls.append(mask.tolist())

        def __call__(self, obs):
            return torch.zeros(*obs.shape[:-1], 2)

    module = ObservationPolicy(Memory())
    td = TensorDict(
        {OBSERVATION: torch.rand(3, 2, 8), STEP_COUNT: torch.tensor([[0], [5], [0]])},
        batch_size=[3],
    )
    out = module(td)
    assert calls == [[True, False, True]]
    assert out.get(ACTION).shape == (3, 2, 2)
    td.set(STEP_COUNT, torch.tensor([[1], [6], [1]]))
    module(td)
    assert len(calls) == 1  # no episode starts: no reset


def test_run_episodes_refuses_more_slots_than_an_episode():
    cfg = make_scenario("small")
    with pytest.raises(ValueError, match="max_steps"):
        run_episodes("greedy", Simulator(cfg, 1, seed=0), max_steps=cfg.episode_length + 1)
