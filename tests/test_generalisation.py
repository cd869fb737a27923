"""The generalisation bench: unseen layouts, the same starts for every method, size checks."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re

import pytest
import torch
import yaml
from conftest import CONF

from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.experiments.research.generalisation import (
    UNSEEN_LAYOUT_SEEDS,
    layout_positions,
    main,
    parse_overrides,
    score_layouts,
)
from marl_uav.policies.heuristics import GreedyPolicy, parse_observation
from marl_uav.results.runs import load_policy, load_run
from marl_uav.training.config import compose_config as compose
from marl_uav.training.episodes import evaluate
from marl_uav.training.trainer import train

TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4"]
METHODS = ("checkpoint", "greedy", "static", "mppi")
MPPI_TINY = ["--mppi-samples", "4", "--mppi-horizon", "3", "--mppi-iterations", "1"]
SEED = 999  # the tiny trainer's final_eval_seed


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A sac_tla checkpoint (flat observations) trained for a few seconds."""
    path = tmp_path_factory.mktemp("run")
    train(compose([*TINY, "trainer.total_frames=400", "trainer.eval_every_frames=400"]), path)
    return path


@pytest.fixture(scope="module")
def bench(run_dir, tmp_path_factory):
    """The bench on the tiny checkpoint: 2 unseen layouts, 2 episodes; JSON and stdout."""
    out = tmp_path_factory.mktemp("bench") / "generalisation.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        main(
            [
                "--checkpoint",
                str(run_dir),
                "--episodes",
                "2",
                "--layouts",
                "2",
                "--json",
                str(out),
                "--no-progress",
                *MPPI_TINY,
            ]
        )
    return json.loads(out.read_text()), printed.getvalue()


def _layout_seeds_in(node) -> set[int]:
    """Integers a yaml tree gives ``layout_seed`` (keys, sweep values, override strings)."""
    found: set[int] = set()

    def numbers(text: str) -> set[int]:
        values = set()
        for match in re.finditer(r"range\((\d+)\s*,\s*(\d+)(?:\s*,\s*(\d+))?\)", text):
            start, stop, step = (int(g) if g else 1 for g in match.groups())
            values |= set(range(start, stop, step))
        return values | {int(n) for n in re.findall(r"\d+", text)}

    if isinstance(node, dict):
        for key, value in node.items():
            if str(key).split(".")[-1].lstrip("+~") == "layout_seed":
                found |= numbers(str(value))
            found |= _layout_seeds_in(value)
    elif isinstance(node, list):
        for value in node:
            found |= _layout_seeds_in(value)
    elif isinstance(node, str):
        for match in re.finditer(r"layout_seed\s*[=:]\s*([^\s;]+)", node):
            found |= numbers(match.group(1))
    return found


def test_unseen_layout_seeds_are_used_by_no_config():
    used = {ScenarioConfig().layout_seed}
    files = sorted(CONF.rglob("*.yaml"))
    assert files
    for path in files:
        used |= _layout_seeds_in(yaml.safe_load(path.read_text()))
    assert len(set(UNSEEN_LAYOUT_SEEDS)) == 16
    assert not used & set(UNSEEN_LAYOUT_SEEDS), sorted(used & set(UNSEEN_LAYOUT_SEEDS))
    # The walk does find a layout seed where one is set.
    assert _layout_seeds_in({"scenario": {"layout_seed": 1003}}) == {1003}
    assert 1005 in _layout_seeds_in({"params": {"scenario.layout_seed": "range(1000,1010)"}})


def test_bench_writes_four_methods_on_both_layout_sets(bench):
    results, printed = bench
    assert list(results) == list(METHODS)
    for name, result in results.items():
        assert {"training_layout", "unseen_layouts"} <= set(result)
        assert list(result["per_layout"]) == [str(s) for s in UNSEEN_LAYOUT_SEEDS[:2]]
        assert result["unseen_layouts"]["layouts"] == 2
        assert result["training_layout"]["episodes"] == 2
        for part in ("training_layout", "unseen_layouts"):
            for key, value in result[part].items():
                assert math.isfinite(value), (name, part, key)
        assert "time_avg_aoi_layout_std" in result["unseen_layouts"]
        assert name in printed
    assert "unseen (2)" in printed and "energy kJ" in printed


def test_training_layout_matches_a_direct_evaluate(bench, run_dir):
    results, _ = bench
    policy, settings = load_policy(load_run(run_dir))
    direct = evaluate(policy, settings.scenario, episodes=2, seed=SEED)
    assert results["checkpoint"]["training_layout"] == direct
    greedy = evaluate("greedy", settings.scenario, episodes=2, seed=SEED)
    assert results["greedy"]["training_layout"] == greedy
    # The unseen mean is the mean of the per-layout metrics.
    per_layout = [m["time_avg_aoi"] for m in results["checkpoint"]["per_layout"].values()]
    assert results["checkpoint"]["unseen_layouts"]["time_avg_aoi"] == pytest.approx(
        sum(per_layout) / len(per_layout)
    )


def test_unseen_layouts_differ_and_every_layout_starts_the_same(bench):
    scenario = make_scenario("small")
    seen: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}

    def recording_greedy(cfg: ScenarioConfig):
        greedy = GreedyPolicy(cfg)

        def policy(obs: torch.Tensor) -> torch.Tensor:
            if cfg.layout_seed not in seen:
                view = parse_observation(obs, cfg)
                seen[cfg.layout_seed] = (view.sn_pos[:, 0], view.uav_pos[:, 0, 0])
            return greedy(obs)

        return policy

    seeds = (0, *UNSEEN_LAYOUT_SEEDS[:2])
    scores = score_layouts(recording_greedy, scenario, seeds, episodes=2, seed=SEED)
    assert list(scores) == list(seeds)
    for s in seeds:
        sn_pos, starts = seen[s]
        assert torch.allclose(sn_pos, layout_positions(scenario, s).expand_as(sn_pos), atol=1e-4)
        assert torch.equal(starts, seen[0][1])  # same simulator seed: same UAV starts
    for s in UNSEEN_LAYOUT_SEEDS[:2]:
        assert not torch.allclose(seen[s][0], seen[0][0], atol=1.0)
    assert not torch.allclose(seen[seeds[1]][0], seen[seeds[2]][0], atol=1.0)
    # The bench's own layouts differ too: the checkpoint scores differently on each.
    results, _ = bench
    aoi = [m["time_avg_aoi"] for m in results["checkpoint"]["per_layout"].values()]
    aoi.append(results["checkpoint"]["training_layout"]["time_avg_aoi"])
    assert len(set(aoi)) == len(aoi)


def test_flat_checkpoint_refuses_another_n_sn(run_dir):
    with pytest.raises(ValueError, match=r"scenario\.n_sn=13 \(trained with 12\).*flat"):
        main(["--checkpoint", str(run_dir), "--override", "scenario.n_sn=13", "--no-progress"])
    with pytest.raises(ValueError, match=r"scenario\.n_uav=3 \(trained with 2\)"):
        main(["--checkpoint", str(run_dir), "--override", "scenario.n_uav=3", "--no-progress"])


def test_without_a_checkpoint_heuristics_run_on_a_preset_reproducibly(capsys):
    args = [
        "--scenario",
        "small",
        "--methods",
        "greedy,static",
        "--layouts",
        "1",
        "--episodes",
        "2",
        "--override",
        "scenario.n_sn=20",
        "--no-progress",
    ]
    first = main(args)
    assert list(first) == ["greedy", "static"]
    assert "scenario 'small' (20 SNs, 2 UAVs)" in capsys.readouterr().out
    assert main(args) == first


def test_bad_options_are_named():
    assert parse_overrides(["scenario.n_sn=100", "scenario.beamforming=single"]) == {
        "n_sn": 100,
        "beamforming": "single",
    }
    with pytest.raises(ValueError, match="scenario.layout_seed cannot be overridden"):
        parse_overrides(["scenario.layout_seed=3"])
    with pytest.raises(KeyError, match="scenario.nope"):
        parse_overrides(["scenario.nope=1"])
    with pytest.raises(ValueError, match="scenario.KEY=VALUE"):
        parse_overrides(["n_sn=100"])
    with pytest.raises(ValueError, match="no --checkpoint"):
        main(["--methods", "checkpoint,greedy"])
    with pytest.raises(ValueError, match="'sac' is not checkpoint or one of"):
        main(["--scenario", "small", "--methods", "sac"])
    with pytest.raises(ValueError, match="--layouts must be in"):
        main(["--scenario", "small", "--methods", "greedy", "--layouts", "17", "--no-progress"])
    with pytest.raises(ValueError, match="algorithm.samples"):
        main(["--scenario", "small", "--methods", "mppi", "--mppi-samples", "1"])


def test_the_planner_takes_a_students_proposal(run_dir):
    """``--mppi-proposal`` reaches the planner: its scores move with the proposal given."""
    args = ["--checkpoint", str(run_dir), "--methods", "mppi", "--episodes", "2"]
    args += ["--layouts", "1", "--no-progress", *MPPI_TINY]
    plain = main(args)["mppi"]["training_layout"]
    guided = main([*args, "--mppi-proposal", str(run_dir)])["mppi"]["training_layout"]
    assert (
        guided["time_avg_aoi"] != plain["time_avg_aoi"] or guided["energy_kj"] != plain["energy_kj"]
    )
    with pytest.raises(FileNotFoundError, match="no_such_run does not exist"):
        main([*args, "--mppi-proposal", str(run_dir / "no_such_run")])
