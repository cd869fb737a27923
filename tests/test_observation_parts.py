"""The observation's named parts: one layout, the env's composite, what heuristics read."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from marl_uav.core.config import make_scenario
from marl_uav.core.observation import PART_NAMES, ObservationLayout, ObservationParts
from marl_uav.core.simulator import Simulator
from marl_uav.envs import make_torchrl_env
from marl_uav.envs.keys import ACTION, OBSERVATION, OBSERVATION_PARTS, STEP_COUNT
from marl_uav.policies.heuristics import GreedyPolicy, ObservationView, RandomPolicy, StaticPolicy
from marl_uav.policies.modules import ObservationPolicy
from marl_uav.policies.mppi import MPPIPlanner


def played(name: str = "small", steps: int = 7, **overrides) -> Simulator:
    sim = Simulator(make_scenario(name, **overrides), num_envs=3, seed=1)
    sim.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(steps):
        sim.step(torch.rand(3, sim.config.n_uav, 2, generator=gen) * 2 - 1)
    return sim


@pytest.mark.parametrize("name", ["small", "paper"])
def test_split_and_join_are_inverse_views(name):
    sim = played(name)
    layout = sim.obs_layout
    obs, state = sim.observations(), sim.state()
    parts = layout.split(obs)
    assert tuple(parts._fields) == PART_NAMES
    # views of the flat vector: writing a part writes the observation
    assert parts.own.untyped_storage().data_ptr() == obs.untyped_storage().data_ptr()
    assert torch.equal(layout.join(parts), obs)
    state_parts = layout.split_state(state)
    assert torch.equal(layout.join_state(state_parts), state)
    c = sim.config
    torch.testing.assert_close(state_parts.uav_positions, sim.uav_pos / c.area_size)
    torch.testing.assert_close(state_parts.sn_positions, sim.sn_pos / c.area_size)
    # every UAV's observation holds the state's SNs, and its own position first
    torch.testing.assert_close(parts.sn_positions[:, 0], state_parts.sn_positions)
    torch.testing.assert_close(parts.uav_positions[:, :, 0], state_parts.uav_positions)
    with pytest.raises(ValueError, match="expected states"):
        layout.split_state(state[..., :-1])
    with pytest.raises(ValueError, match="a state of 5 values fits no layout"):
        ObservationLayout.infer(4, 5, what="a state")


@pytest.mark.parametrize("n_uav", [1, 3])
def test_both_backends_write_the_same_parts_with_a_valid_spec(n_uav):
    tds = []
    for backend in ("native", "pettingzoo"):
        # one env: a seed gives the same episode on both backends (SerialEnv seeds each one)
        env = make_torchrl_env("small", num_envs=1, backend=backend, seed=4, n_uav=n_uav)
        check_env_specs(env)
        spec = env.observation_spec[OBSERVATION_PARTS]
        assert list(spec.keys()) == list(PART_NAMES)
        assert spec["uavs"].shape[-2:] == (n_uav - 1, 2)
        actions = torch.linspace(-1, 1, 6 * n_uav * 2).reshape(1, 6, n_uav, 2)
        td = env.reset()
        rows = []
        for t in range(6):
            td.set(("uav", "action"), actions[:, t])
            td = env.step(td)
            rows.append(td["next"].clone())
            td = td["next"]
        tds.append(torch.stack(rows, 1))
    for td in tds:  # the parts are the flat observation's, by name
        parts = ObservationLayout.from_scenario(make_scenario("small", n_uav=n_uav)).split(
            td[OBSERVATION]
        )
        for name in PART_NAMES:
            torch.testing.assert_close(td[(*OBSERVATION_PARTS, name)], getattr(parts, name))
    torch.testing.assert_close(tds[0][OBSERVATION_PARTS], tds[1][OBSERVATION_PARTS])


@pytest.mark.parametrize("policy_type", [GreedyPolicy, StaticPolicy])
def test_heuristics_act_on_the_envs_named_parts(policy_type):
    env = make_torchrl_env("paper", num_envs=3, seed=2)
    td = env.rollout(5, break_when_any_done=False)[:, -1]["next"]
    policy = policy_type(env.config)
    parts = ObservationParts(*(td[(*OBSERVATION_PARTS, name)] for name in PART_NAMES))
    from_parts = policy.act(ObservationView.from_parts(parts, env.config))
    assert from_parts.shape == (3, env.config.n_uav, 2)
    assert from_parts.abs().max() > 0
    torch.testing.assert_close(from_parts, policy(td[OBSERVATION]))


def test_the_torchrl_heuristic_reads_parts_and_acts_as_on_the_flat_vector():
    env = make_torchrl_env("paper", num_envs=2, seed=5)
    td = env.rollout(4, break_when_any_done=False)[:, -1]["next"]
    greedy = GreedyPolicy(env.config)
    module = ObservationPolicy(greedy)
    assert OBSERVATION not in module.in_keys
    assert (*OBSERVATION_PARTS, "sn_aoi") in module.in_keys
    # without the flat vector: the module reads only the parts
    acted = module(td.exclude(OBSERVATION).set(STEP_COUNT, torch.ones(2, 1, dtype=torch.long)))
    torch.testing.assert_close(acted[ACTION], greedy(td[OBSERVATION]))


def test_the_planner_and_random_read_the_flat_vector():
    # The planner has an ``act`` too (from a simulator): only the heuristics marked
    # ``acts_on_parts`` get the parts.
    cfg = make_scenario("small")
    for policy in (MPPIPlanner(cfg), RandomPolicy(cfg)):
        module = ObservationPolicy(policy)
        assert OBSERVATION in module.in_keys, type(policy).__name__
        assert not module.reads_parts
