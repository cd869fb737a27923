"""Size-free policies: one set of weights at any ``n_uav`` and ``n_sn``, said so by the
export and by ``marl_uav.evaluate``.

The committed ``dagger_set_layouts`` export (the set encoder, trained at 4 UAVs and 60 SNs)
acts at its own size and at 6 UAVs / 100 SNs with the same weights, and what it does there
means something: a fleet whose extra UAVs and SNs are copies of the ones a UAV already sees
leaves that UAV's action as it was (attention and mean/max pooling see the same set), and
shuffling the SNs changes no action. A flat export at another size is refused in one line.
"""

from __future__ import annotations

import json
import re

import pytest
import torch
from conftest import REPO
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from marl_uav.core import make_scenario
from marl_uav.core.observation import ObservationLayout, ObservationParts
from marl_uav.envs.keys import ACTION, OBSERVATION
from marl_uav.experiments.evaluate import run_evaluation, size_record
from marl_uav.training.checkpoint import load_policy_export, policy_sizes
from marl_uav.training.config import compose_config
from marl_uav.training.episodes import evaluation_policy, make_evaluation_env
from marl_uav.training.factory import load_trained

SIZE_FREE = "dagger_set_layouts"
FIXED = "sac_tla_paper"


def _acting(n_uav: int, n_sn: int):
    """The size-free export's deterministic TorchRL module, built for ``n_uav`` / ``n_sn``."""
    scenario = make_scenario("paper", n_uav=n_uav, n_sn=n_sn)
    algo, settings = load_trained(SIZE_FREE, scenario=scenario)
    return algo, evaluation_policy(algo, settings.scenario), settings.scenario


def _act(module, obs: torch.Tensor) -> torch.Tensor:
    """``(B, U, obs_dim)`` observations to the module's ``(B, U, 2)`` deterministic actions."""
    td = TensorDict({OBSERVATION: obs}, batch_size=obs.shape[:1])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return module(td)[ACTION]


def test_one_set_policy_acts_at_two_sizes():
    small, small_policy, small_scenario = _acting(4, 60)
    large, large_policy, large_scenario = _acting(6, 100)
    # The same weights: nothing in the policy depends on the size it is built for.
    small_state, large_state = small.policy.state_dict(), large.policy.state_dict()
    assert small_state.keys() == large_state.keys()
    assert all(torch.equal(small_state[k], large_state[k]) for k in small_state)
    for policy, scenario in ((small_policy, small_scenario), (large_policy, large_scenario)):
        env = make_evaluation_env(policy, scenario, episodes=3, seed=4242)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            action = policy.module(env.reset())[ACTION]
        assert action.shape == (3, scenario.n_uav, 2)
        assert torch.isfinite(action).all() and action.abs().max() <= 1


def test_copies_of_seen_uavs_and_sns_leave_a_uavs_action_unchanged():
    """UAV 0 sees UAVs 1, 2 and 20 SNs; in a 5-UAV / 40-SN fleet whose UAVs 3, 4 stand where
    1, 2 do and whose SNs are the 20 twice over, it sees the same sets. A weight tied to a
    count, a sum pooling or a position-dependent read would change its action."""
    _, small, _ = _acting(3, 20)
    _, large, _ = _acting(5, 40)
    generator = torch.Generator().manual_seed(7)
    uavs = torch.rand(8, 3, 2, generator=generator)
    sns = torch.rand(8, 20, 2, generator=generator)
    aoi = torch.rand(8, 20, generator=generator)
    seen = ObservationParts(uavs[:, 0], uavs[:, 1:], sns, aoi)
    doubled = ObservationParts(
        uavs[:, 0], uavs[:, [1, 2, 1, 2]], sns.repeat(1, 2, 1), aoi.repeat(1, 2)
    )
    obs_small = ObservationLayout(3, 20).join(seen).unsqueeze(1)  # (8, 1, 62): UAV 0 only
    obs_large = ObservationLayout(5, 40).join(doubled).unsqueeze(1)
    action_small, action_large = _act(small.module, obs_small), _act(large.module, obs_large)
    assert action_small.shape == action_large.shape == (8, 1, 2)
    assert action_small.abs().max() > 1e-3  # not a constant output
    torch.testing.assert_close(action_large, action_small, rtol=1e-5, atol=1e-5)
    # Shuffling the SNs at the larger size changes nothing either.
    order = torch.randperm(40, generator=generator)
    shuffled = ObservationParts(
        doubled.own, doubled.uavs, sns.repeat(1, 2, 1)[:, order], aoi.repeat(1, 2)[:, order]
    )
    obs_shuffled = ObservationLayout(5, 40).join(shuffled).unsqueeze(1)
    torch.testing.assert_close(_act(large.module, obs_shuffled), action_large, rtol=1e-5, atol=1e-5)
    # And an SN moved is seen: the check is not blind.
    moved = ObservationParts(doubled.own, doubled.uavs, 1 - doubled.sn_positions, doubled.sn_aoi)
    obs_moved = ObservationLayout(5, 40).join(moved).unsqueeze(1)
    assert not torch.allclose(_act(large.module, obs_moved), action_large, atol=1e-3)


def test_exports_say_whether_they_are_size_free():
    # The committed exports are version 1 (no ``sizes``): inferred from their config.
    one = {"n_uav": 4, "n_sn": 60, "trained_sizes": [[4, 60]]}
    assert load_policy_export(SIZE_FREE)["sizes"] == {"size_free": True, **one}
    assert load_policy_export(FIXED)["sizes"] == {"size_free": False, **one}
    # MAPPO's policy is size-free with the set encoder: its centralised critic is not kept.
    state = {
        "format": "marl_uav.policy_export",
        "config": {
            "scenario": {"n_uav": 3, "n_sn": 12},
            "model": {"obs_encoder": "set", "centralised_critic": True},
        },
    }
    assert policy_sizes(state) == {
        "size_free": True,
        "n_uav": 3,
        "n_sn": 12,
        "trained_sizes": [[3, 12]],
    }
    checkpoint = {"algorithm": {}, "config": state["config"]}  # its critic loads too
    assert policy_sizes(checkpoint)["size_free"] is False
    agent_id = {
        **state,
        "config": {**state["config"], "model": {"obs_encoder": "set", "agent_id": True}},
    }
    assert policy_sizes(agent_id)["size_free"] is False
    recorded = {**state, "sizes": {"size_free": False, "n_uav": 3, "n_sn": 12}}
    assert policy_sizes(recorded) == {**recorded["sizes"], "trained_sizes": [[3, 12]]}


def test_size_record_says_zero_shot():
    trained = {"size_free": True, "n_uav": 4, "n_sn": 60}
    assert size_record(trained, make_scenario("paper"))["zero_shot"] is False
    record = size_record(trained, make_scenario("paper", n_uav=6, n_sn=100))
    assert record == {
        "n_uav": 6,
        "n_sn": 100,
        "trained_n_uav": 4,
        "trained_n_sn": 60,
        "size_free": True,
        "trained_sizes": [[4, 60]],
        "zero_shot": True,
    }
    assert size_record(None, make_scenario("small"))["zero_shot"] is False  # a heuristic


def _evaluate(overrides: list[str], tmp_path) -> dict:
    overrides = [*overrides, "gif=false", "device=cpu", "progress=false"]
    return run_evaluation(compose_config(overrides, "evaluate"), tmp_path, overrides)


def test_evaluate_runs_a_size_free_export_zero_shot(tmp_path, caplog):
    overrides = [f"policy={SIZE_FREE}", "scenario.n_uav=6", "scenario.n_sn=100", "episodes=1"]
    overrides += ["scenario.episode_length=10"]
    with caplog.at_level("INFO", logger="marl_uav.experiments.evaluate"):
        result = _evaluate(overrides, tmp_path)
    assert result["size"]["zero_shot"] and result["size"]["trained_n_uav"] == 4
    assert {k for k in result if k.startswith("return_uav_")} == {
        f"return_uav_{j}" for j in range(6)
    }
    assert "zero-shot size: n_uav=6, n_sn=100, not a trained size" in caplog.text


def test_a_fixed_size_export_at_another_size_is_refused_in_one_line(tmp_path):
    overrides = [f"policy={FIXED}", "scenario.n_uav=6", "scenario.n_sn=100"]
    with pytest.raises(ValueError) as refused:
        _evaluate(overrides, tmp_path)
    message = str(refused.value)
    assert "\n" not in message
    for part in (f"{FIXED}.pt", "is not size-free", "trained at n_uav=4, n_sn=60"):
        assert part in message, part


def test_generalisation_page_fleet_table_is_the_committed_evaluations():
    """docs/generalisation.md's fleet-size table: each cell from its ``evaluation.json``."""
    results = REPO / "docs" / "results" / "generalisation" / "fleet_sizes"
    markdown = (REPO / "docs" / "generalisation.md").read_text(encoding="utf-8")
    lines = markdown[markdown.index("| UAVs, SNs | layout |") :].splitlines()
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    rows = rows[: next(i for i, line in enumerate(lines[2:]) if not line.startswith("|"))]
    assert len(rows) == 6
    for sizes, layout, *cells in rows:
        n_uav, n_sn = (int(n) for n in re.findall(r"\d+", sizes.split("(")[0]))
        scenario = "paper" if layout == "paper layout" else "paper_resample"
        for cell, method in zip(cells, ("dagger", "greedy"), strict=True):
            path = results / f"{scenario}_{method}_{n_uav}uav_{n_sn}sn.json"
            result = json.loads(path.read_text())
            assert (result["seed"], result["episodes"], result["scenario"]) == (4242, 16, scenario)
            assert result["size"]["zero_shot"] == (method == "dagger" and "zero-shot" in sizes)
            assert (result["size"]["n_uav"], result["size"]["n_sn"]) == (n_uav, n_sn)
            assert cell == f"{result['time_avg_aoi']:.2f} / {result['energy_kj']:.1f}", path.name


def test_a_run_across_sizes_is_not_zero_shot_at_a_size_it_drew():
    from marl_uav.core.config import make_scenario
    from marl_uav.experiments.evaluate import size_record
    from marl_uav.training.checkpoint import policy_sizes

    scenario = {"n_uav": 4, "n_sn": 60, "n_uav_choices": [2, 4], "n_sn_choices": [30, 60]}
    state = {"config": {"scenario": scenario, "model": {"obs_encoder": "set"}}}
    sizes = policy_sizes(state)
    assert sizes["trained_sizes"] == [[2, 30], [2, 60], [4, 30], [4, 60]]
    drawn = size_record(sizes, make_scenario("paper", n_uav=2, n_sn=30))
    assert drawn["zero_shot"] is False and drawn["trained_sizes"] == sizes["trained_sizes"]
    assert size_record(sizes, make_scenario("paper", n_uav=6, n_sn=100))["zero_shot"] is True
