"""The evaluate app (checkpoints, heuristics), its errors and the quickstart, on tiny budgets."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from hydra.errors import ConfigCompositionException
from PIL import Image

from marl_uav.core import make_scenario
from marl_uav.experiments.evaluate import EVALUATION, GIF, checkpoint_scenario, run_evaluation
from marl_uav.training.checkpoint import load_checkpoint
from marl_uav.training.config import compose_config
from marl_uav.training.episodes import evaluate
from marl_uav.training.trainer import train

# A few seconds of SAC-TLA: 20-slot episodes, a 2-frame window, one update batch.
TINY_TRAIN = [
    "scenario=small",
    "trainer=tiny",
    "scenario.episode_length=20",
    "env.num_envs=4",
    "trainer.total_frames=160",
    "trainer.frames_per_batch=80",
    "trainer.init_random_frames=80",
    "trainer.eval_every_frames=160",
    "trainer.checkpoint_every_frames=160",
    "trainer.eval_episodes=2",
    "algorithm.batch_size=32",
    "model.window=2",
    "device=cpu",
]
METRICS = ("time_avg_aoi", "energy_kj", "q_fraction", "coverage", "return_mean")


def _evaluate_app(overrides: list[str], run_dir: Path) -> dict:
    """What ``python -m marl_uav.evaluate <overrides> hydra.run.dir=<run_dir>`` runs."""
    return run_evaluation(compose_config(overrides, "evaluate"), run_dir, overrides)


def _gif_frames(path: Path) -> int:
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        return gif.n_frames


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("tiny_run")
    train(compose_config(TINY_TRAIN), run_dir)
    return run_dir


def test_checkpoint_evaluation_writes_json_and_gif(tiny_run: Path, tmp_path: Path) -> None:
    checkpoint = load_checkpoint(tiny_run)
    out = tmp_path / "eval"
    overrides = [f"checkpoint={tiny_run}", "episodes=2", "gif_steps=3", "gif_dpi=30"]
    result = _evaluate_app(overrides + ["device=cpu", "scenario.resample_sns=true"], out)

    written = json.loads((out / EVALUATION).read_text())
    assert written == result
    n_uav = make_scenario("small").n_uav
    for key in (*METRICS, *(f"return_uav_{j}" for j in range(n_uav))):
        assert math.isfinite(written[key]), key
    assert f"return_uav_{n_uav}" not in written
    assert written["return_mean"] == pytest.approx(
        sum(written[f"return_uav_{j}"] for j in range(n_uav)) / n_uav
    )
    assert written["algorithm"] == "sac_tla"
    assert written["frames"] == checkpoint["frames"] > 0
    assert written["checkpoint"] == str(tiny_run / "checkpoints" / "last.pt")
    assert written["scenario"] == "small" and written["episodes"] == 2
    # the override is on record; the rest is the run's own scenario
    saved = checkpoint["config"]["scenario"]
    assert written["scenario_config"]["resample_sns"] is True and not saved["resample_sns"]
    assert written["scenario_config"]["n_sn"] == saved["n_sn"]
    assert Path(written["gif"]) == out / GIF
    assert _gif_frames(out / GIF) == 4  # the start and 3 slots


def test_checkpoint_policy_is_the_trained_one(tiny_run: Path, tmp_path: Path) -> None:
    """The rebuilt policy reproduces the trainer's last evaluation (same seed and episodes)."""
    checkpoint = load_checkpoint(tiny_run / "checkpoints" / "last.pt")
    trainer_eval, eval_seed = checkpoint["last_eval"], checkpoint["config"]["trainer"]["eval_seed"]
    overrides = [
        f"checkpoint={tiny_run / 'checkpoints' / 'last.pt'}",
        "gif=false",
        "device=cpu",
        f"episodes={trainer_eval['episodes']}",
        f"seed={eval_seed}",
    ]
    result = _evaluate_app(overrides, tmp_path)
    assert result["gif"] is None and not (tmp_path / GIF).exists()
    for key in (*METRICS, "return_uav_0"):
        assert result[key] == pytest.approx(trainer_eval[key], rel=1e-5, abs=1e-6), key


def test_checkpoint_scenario_size_cannot_change(tiny_run: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"scenario\.n_sn=30 \(trained with 12\)"):
        _evaluate_app([f"checkpoint={tiny_run}", "scenario.n_sn=30"], tmp_path)
    # A whole preset brings its own sizes.
    with pytest.raises(ValueError, match="n_sn=60.*n_uav=4"):
        _evaluate_app([f"checkpoint={tiny_run}", "scenario=paper"], tmp_path)
    with pytest.raises(ValueError, match="trained with algorithm=sac_tla"):
        _evaluate_app([f"checkpoint={tiny_run}", "algorithm=greedy"], tmp_path)


def test_checkpoint_scenario_keeps_the_run_and_applies_other_keys() -> None:
    saved = {**vars(make_scenario("small", episode_length=20))}
    composed = {**vars(make_scenario("paper"))}  # the evaluate app's default group
    assert checkpoint_scenario(saved, composed, []) == make_scenario(saved)
    radius = {**composed, "comm_radius": 50.0}
    moved = checkpoint_scenario(saved, radius, ["scenario.comm_radius=50", "episodes=3"])
    assert moved == make_scenario(saved, comm_radius=50.0)


def test_heuristic_evaluation_matches_marl_uav_evaluation(tmp_path: Path) -> None:
    overrides = ["algorithm=static", "scenario=small", "scenario.n_sn=20", "episodes=3"]
    result = _evaluate_app(overrides + ["gif_steps=2", "gif_dpi=30"], tmp_path)
    expected = evaluate("static", make_scenario("small", n_sn=20), episodes=3, seed=0)
    assert {k: result[k] for k in expected} == expected
    assert result["algorithm"] == "static" and result["frames"] == 0
    assert result["checkpoint"] is None
    assert json.loads((tmp_path / EVALUATION).read_text()) == result
    assert _gif_frames(tmp_path / GIF) == 3


def test_random_heuristic_uses_the_seed(tmp_path: Path) -> None:
    overrides = ["algorithm=random", "scenario=small", "episodes=2", "seed=3", "gif=false"]
    result = _evaluate_app(overrides, tmp_path)
    assert result["time_avg_aoi"] == evaluate("random", "small", episodes=2, seed=3)["time_avg_aoi"]
    assert not (tmp_path / GIF).exists()


def test_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="algorithm=sac_tla is trainable.*checkpoint=PATH"):
        _evaluate_app(["algorithm=sac_tla"], tmp_path)
    with pytest.raises(ValueError, match="checkpoint=PATH.*greedy"):
        _evaluate_app([], tmp_path)
    with pytest.raises(ConfigCompositionException, match="episodez"):
        compose_config(["algorithm=static", "episodez=3"], "evaluate")
    with pytest.raises(ConfigCompositionException, match="n_snn"):
        compose_config(["algorithm=static", "scenario.n_snn=3"], "evaluate")
    with pytest.raises(ValueError, match="episodes must be"):
        _evaluate_app(["algorithm=static", "episodes=0"], tmp_path)
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        _evaluate_app([f"checkpoint={tmp_path}"], tmp_path)


def test_command_line_app(tmp_path: Path) -> None:
    """``python -m marl_uav.evaluate``: the Hydra wiring and its run directory."""
    out = tmp_path / "cli"
    env = {**os.environ, "HYDRA_FULL_ERROR": "1"}
    command = [sys.executable, "-m", "marl_uav.evaluate", "algorithm=greedy", "scenario=small"]
    command += ["episodes=1", "gif_steps=1", "gif_dpi=20", f"hydra.run.dir={out}"]
    done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((out / EVALUATION).read_text())["algorithm"] == "greedy"
    assert _gif_frames(out / GIF) == 2
    assert (out / ".hydra" / "config.yaml").exists()


def test_quickstart_tiny(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from marl_uav.experiments.quickstart import main

    out = tmp_path / "quickstart"
    argv = ["--frames", "96", "--scenario", "small", "--num-envs", "4", "--out", str(out)]
    argv += ["--episodes", "2", "--gif-steps", "2", "--device", "cpu"]
    argv += ["scenario.episode_length=20", "trainer.progress=false", "algorithm.batch_size=16"]
    argv += ["model.window=2"]
    results = main(argv)

    assert set(results) == {"sac_tla", "greedy"}
    trained, greedy = results["sac_tla"], results["greedy"]
    assert trained["frames"] == 96 and greedy["frames"] == 0
    assert (out / "train" / "checkpoints" / "last.pt").exists()
    assert _gif_frames(Path(trained["gif"])) == 3
    assert greedy["gif"] is None
    # Both on the same 20-slot small scenario.
    assert load_checkpoint(out / "train")["config"]["scenario"]["episode_length"] == 20
    assert (
        greedy["time_avg_aoi"]
        == evaluate("greedy", make_scenario("small", episode_length=20), episodes=2, seed=0)[
            "time_avg_aoi"
        ]
    )
    assert json.loads((out / "quickstart.json").read_text()) == results
    printed = capsys.readouterr().out
    assert "sac_tla" in printed and "greedy" in printed and "time_avg_aoi" in printed
    assert str(out / "eval_sac_tla" / EVALUATION) in printed


def test_quickstart_scores_the_leaderboards_best_export_on_its_layout() -> None:
    from marl_uav.experiments.quickstart import _layout, best_export
    from marl_uav.experiments.records import EXPORTS
    from marl_uav.results.leaderboard import LEADERBOARD

    board = pd.read_csv(Path("docs/results") / LEADERBOARD)
    name, row = best_export()
    # the highest row of the leaderboard that has an export
    shipped = [
        rec
        for name, (rec, _) in EXPORTS.items()
        if (Path("docs/results/policies") / f"{name}.pt").exists()
    ]  # an export whose run has not finished yet (the chain's) is not there
    ranks = [board.index[board["name"] == rec][0] for rec in shipped]
    assert row["rank"] == min(ranks) + 1 and EXPORTS[name][0] == row["name"]
    # today the chain's student (issue 37), trained across layouts: scored on the paper one
    assert name == "dagger_set_chain"
    assert _layout(name, "paper") == ["scenario.resample_sns=false"]
    assert _layout("dagger_set_layouts", "paper") == ["scenario.resample_sns=false"]
    assert _layout(name, "small") is None and _layout("sac_tla_paper", "paper") == []


def test_quickstart_budget_overrides() -> None:
    from marl_uav.experiments.quickstart import budget_overrides

    overrides = dict(o.split("=") for o in budget_overrides(3000, 8, 240.0))
    assert int(overrides["trainer.frames_per_batch"]) % 8 == 0
    assert int(overrides["trainer.init_random_frames"]) >= 256  # one SAC batch before updates
    assert overrides["trainer.max_wall_seconds"] == "240.0"
    # The defaults compose and validate.
    from marl_uav.training.config import validate_config

    settings = validate_config(compose_config([*budget_overrides(3000, 8, None), "device=cpu"]))
    assert settings.trainer.total_frames == 3000 and settings.env.num_envs == 8


@pytest.mark.parametrize(
    ("frames", "num_envs"), [(2000, 8), (3000, 8), (3000, 16), (96, 4), (7, 3)]
)
def test_quickstart_budget_divides_evenly(frames: int, num_envs: int) -> None:
    import warnings

    from torchrl.collectors import Collector

    from marl_uav.envs import make_torchrl_env
    from marl_uav.experiments.quickstart import budget_overrides

    given = dict(o.split("=") for o in budget_overrides(frames, num_envs, None))
    total, per_batch, warm_up = (
        int(given[f"trainer.{key}"])
        for key in ("total_frames", "frames_per_batch", "init_random_frames")
    )
    assert 0 <= total - frames < num_envs  # whole slots per environment
    assert per_batch % num_envs == 0 and total % per_batch == 0 and warm_up % per_batch == 0
    assert warm_up <= min(1000, total // 4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Collector(
            make_torchrl_env("small", num_envs=num_envs),
            None,
            frames_per_batch=per_batch,
            total_frames=total,
            init_random_frames=warm_up,
        ).shutdown()
    said = [str(w.message) for w in caught]
    assert not [m for m in said if "divisible" in m or "multiple" in m], said


@pytest.mark.parametrize(
    "overrides",
    [["algorithm=sac"], ["algorithm=sac_tla"], ["algorithm=mappo", "model.obs_encoder=set"]],
)
def test_the_deterministic_actor_acts_as_the_probabilistic_one(overrides):
    """Evaluation acts through ``ModeActor`` (the distribution's deterministic sample, no
    log-probability): the same actions, so the same episodes, as the full actor."""
    import dataclasses

    from marl_uav.algorithms.policy_callable import ModeActor
    from marl_uav.training.config import validate_config
    from marl_uav.training.episodes import evaluation_policy
    from marl_uav.training.trainer import build_algorithm, make_train_env

    settings = validate_config(compose_config(["scenario=small", "device=cpu", *overrides]))
    algo = build_algorithm(settings, make_train_env(settings, num_envs=2))
    fast = evaluation_policy(algo, settings.scenario)
    assert any(isinstance(m, ModeActor) for m in fast.module.modules())
    full = dataclasses.replace(fast, module=algo.evaluation_policy(deterministic=True).policy)
    one = evaluate(fast, settings.scenario, episodes=3, seed=7)
    other = evaluate(full, settings.scenario, episodes=3, seed=7)
    assert {k: one[k] for k in METRICS} == {k: other[k] for k in METRICS}
