"""The PettingZoo ParallelEnv: API conformance, determinism, spaces, options and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test
from pettingzoo.utils.conversions import parallel_to_aec

from marl_uav.core.simulator import INFO_KEYS
from marl_uav.envs import parallel_env


def random_actions(env, rng):
    return {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}


def test_parallel_api():
    parallel_api_test(parallel_env("small"), num_cycles=200)


def test_aec_api():
    api_test(parallel_to_aec(parallel_env("small")), num_cycles=50)


def test_agents_spaces_and_sizes():
    env = parallel_env("paper")
    obs, infos = env.reset(seed=0)
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    assert env.observation_space("uav_0").shape == (188,)
    assert env.observation_space("uav_1") is env.observation_space("uav_1")
    assert env.action_space("uav_2").dtype == np.float32
    assert env.state().shape == (188,)
    assert env.state_space.contains(env.state())
    assert set(infos["uav_0"]) == set(INFO_KEYS)


def test_observations_in_space_and_float32_over_an_episode():
    env = parallel_env("paper")
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        for agent, o in obs.items():
            assert o.dtype == np.float32
            assert env.observation_space(agent).contains(o), agent
        obs, rewards, terms, truncs, infos = env.step(random_actions(env, rng))
        steps += 1
    assert steps == 100
    assert all(truncs.values()) and not any(terms.values())


def test_observation_layout():
    env = parallel_env("small")
    uav = np.array([[10.0, 20.0], [150.0, 100.0]], dtype=np.float32)
    obs, _ = env.reset(seed=0, options={"uav_positions": uav, "aoi": np.full(12, 50.0)})
    size = env.config.area_size
    np.testing.assert_allclose(obs["uav_0"][:4], np.concatenate([uav[0], uav[1]]) / size)
    # uav_1 sees itself first, then the others in index order starting after it.
    np.testing.assert_allclose(obs["uav_1"][:4], np.concatenate([uav[1], uav[0]]) / size)
    np.testing.assert_allclose(obs["uav_0"][4:28], env.sim.sn_pos[0].numpy().ravel() / size)
    np.testing.assert_allclose(obs["uav_0"][28:], 0.5)


def test_determinism_over_many_steps():
    """Two envs with one seed agree over 300 steps and three resets (PettingZoo's own test
    checks one step only)."""

    def trace(seed):
        env = parallel_env("paper")
        rng = np.random.default_rng(7)
        env.reset(seed=seed)
        out = []
        for _ in range(300):
            obs, rew, _, _, infos = env.step(random_actions(env, rng))
            out.append((np.stack(list(obs.values())), list(rew.values()), infos["uav_1"]))
            if not env.agents:
                env.reset()
        return out

    a, b, c = trace(5), trace(5), trace(6)
    for (oa, ra, ia), (ob, rb, ib) in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and ia == ib
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(a, c, strict=True))


def test_layout_fixed_unless_resampled():
    env = parallel_env("small")
    env.reset(seed=0)
    first = env.sim.sn_pos.clone()
    env.reset(seed=1)
    assert np.array_equal(first, env.sim.sn_pos)
    env = parallel_env("small", resample_sns=True)
    env.reset(seed=0)
    first = env.sim.sn_pos.clone()
    env.reset()
    assert not np.array_equal(first, env.sim.sn_pos)


def test_start_positions_respect_d_min():
    env = parallel_env("paper", n_uav=8, d_min=60.0)
    for seed in range(20):
        env.reset(seed=seed)
        pos = env.sim.uav_pos[0].numpy()
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(8) * 1e9
        assert d.min() >= 60.0


def test_infos_types_and_per_agent_values():
    env = parallel_env("small")
    env.reset(seed=0, options={"uav_positions": np.array([[50.0, 50.0], [150.0, 150.0]])})
    _, _, _, _, infos = env.step({"uav_0": np.array([1.0, 0.0]), "uav_1": np.zeros(2)})
    i0, i1 = infos["uav_0"], infos["uav_1"]
    assert isinstance(i0["served"], int) and isinstance(i0["collision"], bool)
    assert i0["aoi_mean"] == i1["aoi_mean"] and i0["q_fraction"] == i1["q_fraction"]
    assert i0["speed"] == pytest.approx(20.0) and i1["speed"] == 0.0
    assert i0["energy"] != i1["energy"]


def test_render_rgb_array():
    env = parallel_env("small", render_mode="rgb_array")
    env.reset(seed=0)
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert parallel_env("small").render() is None
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("small", render_mode="ansi")


# ---------------------------------------------------------------- bad input
def test_nan_action_names_the_agent():
    env = parallel_env("small")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="uav_1"):
        env.step({"uav_0": np.zeros(2), "uav_1": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="uav_0"):
        env.step({"uav_0": np.array([np.inf, 0.0]), "uav_1": np.zeros(2)})


def test_out_of_box_actions_are_clipped():
    env = parallel_env("small")
    env.reset(seed=0, options={"uav_positions": np.array([[100.0, 100.0], [20.0, 20.0]])})
    _, _, _, _, infos = env.step({"uav_0": np.array([50.0, 0.0]), "uav_1": np.zeros(2)})
    assert infos["uav_0"]["speed"] == pytest.approx(20.0)


@pytest.mark.parametrize("big", [1e39, -1e39, np.finfo(np.float64).max])
def test_finite_action_beyond_float32_is_clipped_not_rejected(big):
    # 1e39 is finite as float64 but inf as float32: clipping must come before the cast.
    starts = {"uav_positions": np.array([[100.0, 100.0], [20.0, 20.0]])}
    env, reference = parallel_env("small"), parallel_env("small")
    env.reset(seed=0, options=starts)
    reference.reset(seed=0, options=starts)
    action = np.array([big, 0.0], dtype=np.float64)
    obs, _, _, _, infos = env.step({"uav_0": action, "uav_1": np.zeros(2)})
    clipped = np.array([np.sign(big), 0.0], dtype=np.float32)
    ref_obs, _, _, _, _ = reference.step({"uav_0": clipped, "uav_1": np.zeros(2)})
    assert infos["uav_0"]["speed"] == pytest.approx(20.0)
    np.testing.assert_array_equal(obs["uav_0"], ref_obs["uav_0"])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_float64_action_is_still_rejected(bad):
    env = parallel_env("small")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"NaN or inf.*uav_1"):
        env.step({"uav_0": np.zeros(2), "uav_1": np.array([0.5, bad], dtype=np.float64)})


def test_missing_or_unknown_agent_key():
    env = parallel_env("small")
    env.reset(seed=0)
    with pytest.raises(KeyError, match="uav_1"):
        env.step({"uav_0": np.zeros(2)})
    with pytest.raises(KeyError, match="uav_9"):
        env.step({"uav_0": np.zeros(2), "uav_1": np.zeros(2), "uav_9": np.zeros(2)})
    with pytest.raises(ValueError, match="shape"):
        env.step({"uav_0": np.zeros(3), "uav_1": np.zeros(3)})


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"uav_positions": np.zeros((3, 2))}, "uav_positions"),
        ({"sn_positions": np.zeros((12, 3))}, "sn_positions"),
        ({"aoi": np.zeros(11)}, "aoi"),
        ({"aoi": np.full(12, -1.0)}, "aoi"),
        ({"uav_positions": np.array([[10.0, 10.0], [250.0, 10.0]])}, "outside"),
        ({"sn_positions": np.full((12, 2), -5.0)}, "outside"),
        ({"uav_positions": np.array([[10.0, np.nan], [20.0, 10.0]])}, "outside"),
    ],
)
def test_bad_reset_options(options, match):
    env = parallel_env("small")
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_unknown_reset_option():
    with pytest.warns(UserWarning, match="allowed"):
        parallel_env("small").reset(options={"uav_pos": np.zeros((2, 2))})


def test_step_after_episode_end():
    env = parallel_env("small", episode_length=2)
    env.reset(seed=0)
    for _ in range(2):
        env.step({a: np.zeros(2) for a in env.agents})
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_overrides_and_unknown_keys():
    assert parallel_env("paper", n_sn=30).observation_space("uav_0").shape == (2 * 4 + 90,)
    with pytest.raises(KeyError, match="n_sns"):
        parallel_env("paper", n_sns=30)
    with pytest.raises(KeyError, match="allowed"):
        parallel_env("papers")
    with pytest.raises(ValueError, match="n_uav"):
        parallel_env("paper", n_uav=0)


def test_impossible_start_spacing_is_a_clear_error():
    env = parallel_env("small", n_uav=8, d_min=190.0)
    with pytest.raises(ValueError, match="d_min"):
        env.reset(seed=0)


def test_observation_saturates_with_a_large_start_aoi():
    env = parallel_env("small", episode_length=10)
    obs, _ = env.reset(seed=0, options={"aoi": np.full(12, 10.0)})
    for _ in range(5):
        obs, *_ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())
