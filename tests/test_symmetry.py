"""The diagonal mirror (marl_uav.core.symmetry) is a symmetry of the simulator."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from marl_uav.core import make_scenario
from marl_uav.core.observation import ObservationLayout
from marl_uav.core.simulator import Simulator
from marl_uav.core.symmetry import is_mirror_symmetric, mirror_action, mirror_observation


@pytest.mark.parametrize("name", ["paper_resample", "small"])
def test_a_mirrored_state_with_mirrored_actions_is_the_mirrored_episode(name: str) -> None:
    scenario = make_scenario(name)
    assert is_mirror_symmetric(scenario)
    layout = ObservationLayout.from_scenario(scenario)
    sim = Simulator(scenario, num_envs=8, seed=3)
    sim.reset()
    state = sim.snapshot()
    mirror = Simulator(scenario, num_envs=8, seed=3)
    mirror.restore(
        dataclasses.replace(state, uav_pos=state.uav_pos.flip(-1), sn_pos=state.sn_pos.flip(-1))
    )
    torch.testing.assert_close(
        mirror.observations(), mirror_observation(sim.observations(), layout)
    )
    generator = torch.Generator().manual_seed(0)
    borders = 0
    for _ in range(20):  # borders, collisions and AoI resets on the way
        actions = torch.rand(8, scenario.n_uav, 2, generator=generator) * 2.4 - 1.2
        result, mirrored = sim.step(actions), mirror.step(mirror_action(actions))
        for field in ("reward", "aoi_mean", "q_fraction", "rate_bs", "energy", "sn_served"):
            torch.testing.assert_close(
                getattr(mirrored, field), getattr(result, field), atol=1e-5, rtol=1e-5
            )
        for field in ("out_of_bounds", "collision"):
            assert torch.equal(getattr(mirrored, field), getattr(result, field))
        borders += int(result.out_of_bounds.sum())
        torch.testing.assert_close(
            mirror.observations(), mirror_observation(sim.observations(), layout)
        )
    assert borders > 0  # the clipping was on the way
    assert not torch.equal(sim.uav_pos, mirror.uav_pos)  # not a symmetric state by chance


def test_the_mirror_is_an_involution_that_keeps_the_aoi() -> None:
    layout = ObservationLayout(n_uav=3, n_sn=5)
    obs = torch.rand(4, 3, layout.obs_dim)
    once = mirror_observation(obs, layout)
    torch.testing.assert_close(mirror_observation(once, layout), obs)
    torch.testing.assert_close(layout.split(once).sn_aoi, layout.split(obs).sn_aoi)
    torch.testing.assert_close(layout.split(once).own, layout.split(obs).own.flip(-1))
    assert torch.equal(mirror_action(torch.tensor([0.2, -0.7])), torch.tensor([-0.7, 0.2]))


def test_a_base_station_off_the_diagonal_breaks_the_mirror() -> None:
    scenario = dataclasses.replace(make_scenario("paper"), bs_position=[1000.0, 0.0, 0.0])
    assert not is_mirror_symmetric(scenario)


# DAgger's mirrored labels (algorithm.mirror_labels).
def _dagger(*overrides: str):
    from test_dagger import TINY

    from marl_uav.training.config import compose_config, validate_config
    from marl_uav.training.trainer import build_algorithm

    return build_algorithm(validate_config(compose_config([*TINY, *overrides])))


@pytest.mark.parametrize("model", [[], ["model=tla", "model.window=2"]])
def test_dagger_mirrors_half_a_minibatch_row_by_row(model: list[str]) -> None:
    from tensordict import TensorDict

    from marl_uav.envs.keys import WINDOW_MASK
    from marl_uav.policies.labeller import LABEL_ACTION

    algo = _dagger("algorithm.mirror_labels=true", *model)
    layout = ObservationLayout.from_scenario(algo.scenario)
    n, u = 400, algo.scenario.n_uav
    frames = 1 if not model else 2
    rows = TensorDict(
        {LABEL_ACTION: torch.rand(n, u, 2) * 2 - 1},
        [n],
    )
    for key in algo.input_keys:
        if key == WINDOW_MASK:
            rows.set(key, torch.rand(n, u, frames) < 0.5)
        else:
            rows.set(key, torch.rand(n, u, frames * layout.obs_dim))
    before = rows.clone()
    torch.manual_seed(0)
    after = algo._mirror_half(rows.clone())
    action = before.get(LABEL_ACTION)
    flipped = ~torch.isclose(after.get(LABEL_ACTION), action).all(-1).all(-1)
    assert 150 < int(flipped.sum()) < 250  # about half
    torch.testing.assert_close(after.get(LABEL_ACTION)[flipped], action[flipped].flip(-1))
    for key in algo.input_keys:
        x, y = before.get(key), after.get(key)
        if key == WINDOW_MASK:
            assert torch.equal(x, y)
            continue
        assert torch.equal(y[~flipped], x[~flipped])
        expected = mirror_observation(x[flipped].unflatten(-1, (frames, -1)), layout).flatten(-2)
        assert torch.equal(y[flipped], expected)


def test_dagger_with_mirrored_labels_trains_and_a_field_without_the_mirror_is_refused(
    tmp_path,
) -> None:
    import csv

    from test_dagger import TINY

    from marl_uav.checks import ConfigError
    from marl_uav.training.config import compose_config
    from marl_uav.training.trainer import train

    train(compose_config([*TINY, "algorithm.mirror_labels=true"]), tmp_path)
    with open(tmp_path / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["frames"]) for r in rows] == [80.0, 160.0]
    with pytest.raises(ConfigError, match=r"algorithm.mirror_labels.*bs_position"):
        _dagger("algorithm.mirror_labels=true", "scenario.bs_position=[1000.0,0.0,0.0]")
