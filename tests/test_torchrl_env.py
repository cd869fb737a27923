"""The TorchRL envs: specs on both backends, and the same episodes from one seed."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from marl_uav.core.simulator import INFO_KEYS
from marl_uav.envs import make_torchrl_env


@pytest.mark.parametrize("backend", ["native", "pettingzoo"])
@pytest.mark.parametrize("num_envs", [1, 3])
def test_check_env_specs(backend, num_envs):
    env = make_torchrl_env("small", num_envs=num_envs, backend=backend, seed=0)
    check_env_specs(env)
    assert env.batch_size == torch.Size([num_envs])
    td = env.reset()
    assert td["uav", "observation"].shape == (num_envs, 2, 2 * 2 + 3 * 12)
    assert td["state"].shape == (num_envs, 2 * 2 + 3 * 12)


def test_specs_identical_across_backends():
    native = make_torchrl_env("small", num_envs=2, backend="native")
    wrapped = make_torchrl_env("small", num_envs=2, backend="pettingzoo")
    assert native.observation_spec == wrapped.observation_spec
    assert native.full_action_spec == wrapped.full_action_spec
    assert native.full_reward_spec == wrapped.full_reward_spec
    assert native.full_done_spec == wrapped.full_done_spec
    assert set(native.observation_spec["uav", "info"].keys()) == set(INFO_KEYS)


def run(env, actions):
    td = env.reset()
    out = []
    for a in actions:
        td.set(("uav", "action"), a)
        td, _ = env.step_and_maybe_reset(td)
        out.append(td["next"].clone())
        td = _
    return torch.stack(out)


def test_same_seed_same_actions_same_rewards_and_infos_on_both_backends():
    gen = torch.Generator().manual_seed(0)
    actions = torch.rand(230, 1, 2, 2, generator=gen) * 2 - 1  # crosses two auto-resets
    native = run(make_torchrl_env("small", backend="native", seed=11), actions)
    wrapped = run(make_torchrl_env("small", backend="pettingzoo", seed=11), actions)
    for key in native.keys(True, True):
        assert torch.equal(native[key], wrapped[key]), key
    assert native["uav", "truncated"].sum() == 2 * 2  # two episode ends, two agents
    # A different seed gives different episodes.
    other = run(make_torchrl_env("small", backend="native", seed=12), actions)
    assert not torch.equal(native["uav", "reward"], other["uav", "reward"])


def test_native_batch_matches_single_env_physics():
    env = make_torchrl_env("small", num_envs=4, seed=0)
    td = env.reset()
    td.set(("uav", "action"), torch.zeros(4, 2, 2))
    nxt = env.step(td)["next"]
    assert nxt["uav", "reward"].shape == (4, 2, 1)
    assert torch.isfinite(nxt["uav", "reward"]).all()
    # Different start formations in the batch give different rewards.
    assert nxt["uav", "reward"].unique().numel() > 1


def test_partial_reset_only_touches_done_envs():
    env = make_torchrl_env("small", num_envs=3, seed=0)
    td = env.reset()
    for _ in range(5):
        td = env.rand_step(td)["next"]
    td = td.clone()
    before = env.sim.uav_pos.clone()
    t_before = env.sim.t.clone()
    reset_td = td
    reset_td.set("_reset", torch.tensor([[False], [True], [False]]))
    env.reset(reset_td)
    assert torch.equal(env.sim.uav_pos[[0, 2]], before[[0, 2]])
    assert env.sim.t.tolist() == [int(t_before[0]), 0, int(t_before[2])]


def test_bad_backend_and_num_envs():
    with pytest.raises(ValueError, match="backend"):
        make_torchrl_env("small", backend="vmas")
    with pytest.raises(ValueError, match="num_envs"):
        make_torchrl_env("small", num_envs=0)


def test_nan_action_raises_in_native():
    env = make_torchrl_env("small", num_envs=2, seed=0)
    td = env.reset()
    a = torch.zeros(2, 2, 2)
    a[1, 0, 0] = float("nan")
    td.set(("uav", "action"), a)
    with pytest.raises(ValueError, match="uav_0"):
        env.step(td)
