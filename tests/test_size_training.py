"""Training across sizes: ``scenario.n_uav_choices`` / ``scenario.n_sn_choices``.

Each collected batch has one ``(n_uav, n_sn)`` drawn from the choices (nothing is padded);
MAPPO and DAgger declare ``Capabilities.any_size`` and train on it, DAgger keeping one
label storage per size. Bad choices, flat networks and algorithms that cannot are refused
at start-up naming the key; a resumed run draws the sizes the uninterrupted one drew.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from test_dagger import TINY as DAGGER_TINY

from marl_uav.algorithms.capabilities import Capabilities, check_capabilities
from marl_uav.algorithms.config import AlgorithmConfig
from marl_uav.checks import ConfigError
from marl_uav.core import make_scenario
from marl_uav.envs.keys import OBSERVATION, STATE
from marl_uav.policies.labeller import load_labels
from marl_uav.training.checkpoint import load_policy_export, load_source, policy_sizes
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.export import export_policy
from marl_uav.training.factory import build_algorithm, make_train_env
from marl_uav.training.sizes import size_index
from marl_uav.training.trainer import train

SIZES = ["scenario.n_uav_choices=[2,3]", "scenario.n_sn_choices=[10,20]"]
SET = ["model.obs_encoder=set", "scenario=small", "device=cpu"]
# tests/test_dagger.py's tiny planner and budget (4 rounds of 40 states), an evaluation a round.
DAGGER = [
    *(
        o
        for o in DAGGER_TINY
        if o.partition("=")[0] not in ("scenario", "device", "trainer.eval_every_frames")
    ),
    "trainer.eval_every_frames=40",
    "model=mlp",
    *SET,
    *SIZES,
]


def _rows(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


# ----------------------------------------------------------------- start-up refusals
@pytest.mark.parametrize("key", ["n_uav_choices", "n_sn_choices"])
@pytest.mark.parametrize("bad", [[], [0], [-1], [2.5], ["a"], [True], 3])
def test_bad_choices_are_refused_naming_the_key(key, bad):
    with pytest.raises(ValueError, match=rf"scenario\.{key} must be null or a non-empty list"):
        make_scenario("small", **{key: bad})
    config = {"algorithm": {"name": "mappo"}, "scenario": {"name": "small", key: bad}}
    with pytest.raises(ConfigError, match=rf"scenario\.{key}"):
        validate_config(config)


@pytest.mark.parametrize("bad", ["[]", "[0]", "[-1]", "[2.5]", "[a]"])
def test_bad_choices_on_the_command_line_are_refused_naming_the_key(bad):
    with pytest.raises(Exception, match=r"scenario\.n_uav_choices"):  # noqa: B017
        validate_config(compose_config(["algorithm=mappo", f"scenario.n_uav_choices={bad}"]))


def test_a_bad_area_rule_is_refused():
    with pytest.raises(ValueError, match=r"scenario\.area_rule must be one of"):
        make_scenario("small", area_rule="square")


@pytest.mark.parametrize(
    "model", [["model.obs_encoder=flat"], ["model.obs_encoder=set", "model.agent_id=true"]]
)
def test_sized_networks_are_refused(model):
    with pytest.raises(ConfigError, match=r"scenario\.n_sn_choices needs size-free networks"):
        validate_config(compose_config(["algorithm=mappo", "scenario=small", *model, SIZES[1]]))


@pytest.mark.parametrize("algorithm", ["sac", "td3", "greedy"])
def test_an_algorithm_without_the_capability_is_refused(algorithm):
    overrides = [f"algorithm={algorithm}", *SET, *SIZES]
    with pytest.raises(ConfigError, match=rf"algorithm '{algorithm}' cannot train across sizes"):
        validate_config(compose_config(overrides))


def test_the_capability_needs_its_hook():
    class Sizeless:
        capabilities = Capabilities(any_size=True)

        def __init__(self, *args, context=None):
            pass

    with pytest.raises(ConfigError, match=r"any_size=True needs a method sized_modules"):
        check_capabilities("sizeless", Sizeless, AlgorithmConfig)


# ----------------------------------------------------------------- sizes and fields
def test_sizes_and_the_area_rule():
    paper = make_scenario("paper", n_uav_choices=[2, 4, 2], n_sn_choices=[15, 240])
    assert paper.draws_sizes and not make_scenario("paper").draws_sizes
    assert paper.size_choices() == [(2, 15), (2, 240), (4, 15), (4, 240)]
    assert make_scenario("paper").size_choices() == [(4, 60)]
    dense = paper.at_size(4, 240)
    # density: 4x the SNs on 4x the area (400 m * sqrt(240 / 60))
    assert (dense.n_uav, dense.n_sn, dense.area_size) == (4, 240, 800.0)
    assert dense.resample_sns and not dense.draws_sizes
    assert paper.at_size(2, 15).area_size == 200.0
    fixed = make_scenario("paper", n_sn_choices=[240], area_rule="fixed")
    assert fixed.at_size(4, 240).area_size == 400.0
    assert make_scenario("paper", n_uav_choices=[3]).size_choices() == [(3, 60)]


def test_a_resized_network_is_the_network_built_at_that_size():
    """MAPPO's set actor and set value, built at 2 UAVs / 12 SNs and switched to 3 / 20 by
    ``set_scenario``, give what the same weights built at 3 / 20 give."""
    settings = validate_config(compose_config(["algorithm=mappo", *SET, *SIZES]))
    algo = build_algorithm(settings)
    target = settings.scenario.at_size(3, 20)
    settings.scenario = target
    built = build_algorithm(settings)
    built.load_state_dict(algo.state_dict())
    algo.set_scenario(target)
    obs = torch.rand(5, 3, target.obs_dim)
    td = TensorDict({OBSERVATION: obs, STATE: torch.rand(5, target.state_dim)}, [5])
    with torch.no_grad():
        for resized, fresh in zip(algo.sized_modules(), built.sized_modules(), strict=True):
            torch.manual_seed(0)
            a = resized(td.clone())
            torch.manual_seed(0)
            b = fresh(td.clone())
            for key in b.keys(True, True):
                assert torch.equal(a[key], b[key]), key


def test_a_fixed_size_algorithm_refuses_another_size():
    settings = validate_config(compose_config(["algorithm=sac", "scenario=small", "device=cpu"]))
    algo = build_algorithm(settings, make_train_env(settings, num_envs=1))
    with pytest.raises(ConfigError, match=r"algorithm 'sac' trains at one size"):
        algo.set_scenario(settings.scenario.at_size(3, 12))
    algo.set_scenario(settings.scenario)  # its own size: nothing changes


def test_the_draws_are_the_seeds_and_batches():
    draws = [size_index(7, i, 4) for i in range(40)]
    assert draws == [size_index(7, i, 4) for i in range(40)]
    assert set(draws) == {0, 1, 2, 3}
    assert draws != [size_index(8, i, 4) for i in range(40)]
    # Balanced: each block of 4 batches has every size once (independent draws left some out).
    for start in range(0, 40, 4):
        assert sorted(draws[start : start + 4]) == [0, 1, 2, 3]
    assert [size_index(3, i, 12) for i in range(12)] != list(range(12))  # shuffled, not cycled


# ----------------------------------------------------------------- runs
def test_a_tiny_mappo_run_trains_across_sizes(tmp_path):
    cfg = compose_config(
        ["algorithm=mappo", "trainer=tiny", "trainer.eval_every_frames=200", *SET, *SIZES]
    )
    result = train(cfg, tmp_path)
    assert math.isfinite(result["time_avg_aoi"]) and result["episodes"] == 2
    rows = _rows(tmp_path)
    sizes = {(float(r["train_n_uav"]), float(r["train_n_sn"])) for r in rows}
    assert len(sizes) > 1 and sizes <= {(2, 10), (2, 20), (3, 10), (3, 20)}
    assert all(math.isfinite(float(r["loss_critic"])) for r in rows)
    # The final evaluation ran at the scenario's own size (scenario=small: 2 UAVs, 12 SNs).
    evaluation = json.loads((tmp_path / "evaluation.json").read_text())
    assert "return_uav_1" in evaluation and "return_uav_2" not in evaluation


def _round_sizes(run_dir: Path) -> list[tuple[int, int]]:
    sizes = []
    for rdir in sorted((run_dir / "labels").glob("round_*")):
        size = json.loads((rdir / "size.json").read_text())
        sizes.append((size["n_uav"], size["n_sn"]))
    return sizes


def test_a_tiny_dagger_run_keeps_each_labels_size(tmp_path):
    train(compose_config(DAGGER), tmp_path)
    rows = _rows(tmp_path)
    sizes = _round_sizes(tmp_path)
    assert len(set(sizes)) > 1
    assert [(int(float(r["train_n_uav"])), int(float(r["train_n_sn"]))) for r in rows] == sizes
    rounds = sorted((tmp_path / "labels").glob("round_*"))
    for rdir, (n_uav, n_sn) in zip(rounds, sizes, strict=True):
        # The planner's own actions (beta) and the shards' labels: the round's size.
        parts = [load_labels(rdir / "labels")]
        if (rdir / "online").exists():
            parts.append(TensorDict.load_memmap(rdir / "online"))
        for part in (p for p in parts if p.shape[0]):
            assert part.get(OBSERVATION).shape[1:] == (n_uav, 2 * n_uav + 3 * n_sn)
    stores = {p.name for p in (tmp_path / "labels").glob("dataset*")}
    assert stores == {f"dataset_{u}uav_{n}sn" for u, n in set(sizes)}
    assert float(rows[-1]["labels"]) == 160.0  # every label, over the sizes' storages


def test_a_resumed_dagger_run_draws_the_same_sizes(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    train(compose_config(DAGGER), whole)
    train(compose_config([*DAGGER, "trainer.total_frames=80"]), cut)
    assert len(_round_sizes(cut)) == 2
    # 2 batches of 4 sizes: the checkpoint claims the 2 sizes it drew, not every choice.
    assert _trained_sizes(cut) == sorted(map(list, set(_round_sizes(cut))))
    resumed = compose_config([*DAGGER, "resume=true"])
    train(resumed, cut, overrides=["trainer.total_frames=160"])
    assert _round_sizes(cut) == _round_sizes(whole)
    assert [float(r["frames"]) for r in _rows(cut)] == [40.0, 80.0, 120.0, 160.0]
    assert _trained_sizes(cut) == _trained_sizes(whole) == [[2, 10], [2, 20], [3, 10], [3, 20]]
    # An export keeps them (evaluate and the sizing study mark the rest zero-shot).
    export_policy(cut, tmp_path / "cut.pt", check_episodes=1)
    sizes = load_policy_export(tmp_path / "cut.pt")["sizes"]
    assert sizes["trained_sizes"] == _trained_sizes(cut) and sizes["size_free"] is True


def _trained_sizes(run_dir: Path) -> list[list[int]]:
    return policy_sizes(load_source(run_dir)[0])["trained_sizes"]
