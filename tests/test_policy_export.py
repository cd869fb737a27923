"""Policy exports: what the committed results keep of a trained run.

An export holds the policy's weights, the run's config and its final evaluation, loads with
``weights_only=True``, and scores what the run scored: a fresh tiny run's export acts as its
checkpoint does, and a committed export evaluates (``python -m marl_uav.evaluate
policy=NAME``) to the check stored in it when it was exported, and (slow) to its run's
``evaluation.json``, the row ``summary.csv`` averages.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from conftest import REPO

from marl_uav.experiments.evaluate import run_evaluation
from marl_uav.training.checkpoint import (
    EXPORT_DIR,
    EXPORT_FORMAT,
    exported_policies,
    load_policy_export,
)
from marl_uav.training.config import compose_config
from marl_uav.training.export import export_policy
from marl_uav.training.factory import load_trained
from marl_uav.training.trainer import evaluate_policy, train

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
    "trainer.final_eval_episodes=2",
    "algorithm.batch_size=32",
    "model.window=2",
    "device=cpu",
]
# The export the test of the committed results scores (SAC-TLA, paper_figs seed 0).
HEADLINE = "sac_tla_paper"
KEYS = ("time_avg_aoi", "energy_kj")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("export_run")
    train(compose_config(TINY_TRAIN), run_dir)
    return run_dir


def test_export_of_a_fresh_run_acts_as_its_checkpoint(tiny_run, tmp_path):
    path = tmp_path / "tiny.pt"
    written = export_policy(tiny_run, path, check_episodes=2)
    state = torch.load(path, map_location="cpu", weights_only=True)
    assert state["format"] == EXPORT_FORMAT and state["name"] == "tiny"
    assert not {"algorithm", "optimizer", "rng"} & set(state)  # no training state
    assert state["evaluation"] == json.loads((tiny_run / "evaluation.json").read_text())
    assert written["check"]["episodes"] == 2
    # The sizes it trained on; the flat encoder takes no other (tests/test_any_size.py).
    assert state["sizes"] == {
        "size_free": False,
        "n_uav": 2,
        "n_sn": 12,
        "trained_sizes": [[2, 12]],
    }
    assert path.stat().st_size < (tiny_run / "checkpoints" / "last.pt").stat().st_size / 2

    full, settings = load_trained(tiny_run)
    alone, _ = load_trained(path)
    assert alone.frames == full.frames == state["frames"]
    episodes = evaluate_policy(alone, settings, 3, 7)
    assert episodes == evaluate_policy(full, settings, 3, 7)
    # The critics are not in the export: they stay at a fresh build's weights.
    critic = next(iter(full.loss.qvalue_network_params.values(True, True)))
    assert not torch.equal(critic, next(iter(alone.loss.qvalue_network_params.values(True, True))))


def test_evaluate_scores_an_export_by_path(tiny_run, tmp_path):
    path = tmp_path / "tiny.pt"
    export_policy(tiny_run, path, check_episodes=2)
    overrides = [f"policy={path}", "episodes=2", "seed=5", "gif=false", "device=cpu"]
    result = run_evaluation(compose_config(overrides, "evaluate"), tmp_path / "eval", overrides)
    full, settings = load_trained(tiny_run)
    expected = evaluate_policy(full, settings, 2, 5)
    assert {k: result[k] for k in KEYS} == {k: expected[k] for k in KEYS}
    assert result["checkpoint"] == str(path) and result["frames"] == full.frames


def test_unknown_export_and_a_checkpoint_as_export_are_refused(tiny_run):
    with pytest.raises(FileNotFoundError, match="no policy export .*nope.pt.*committed ones"):
        load_policy_export("nope")
    with pytest.raises(ValueError, match="not a policy export"):
        load_policy_export(tiny_run / "checkpoints" / "last.pt")
    overrides = [f"checkpoint={tiny_run}", f"policy={HEADLINE}"]
    with pytest.raises(ValueError, match="not both"):
        run_evaluation(compose_config(overrides, "evaluate"), tiny_run / "eval", overrides)


def test_committed_exports_are_named_and_carry_their_runs_evaluation():
    names = exported_policies()
    assert HEADLINE in names
    for name in names:
        export = load_policy_export(name)
        run = REPO / export["source"]["run"]
        assert export["name"] == name
        # The run's final evaluation is the row summary.csv averages over seeds.
        assert export["evaluation"] == json.loads((run / "evaluation.json").read_text()), name
        assert export["check"]["seed"] == export["evaluation"]["seed"], name


def test_headline_export_evaluates_to_its_stored_check(tmp_path):
    """``python -m marl_uav.evaluate policy=sac_tla_paper`` on the check's episodes."""
    check = load_policy_export(HEADLINE)["check"]
    overrides = [
        f"policy={HEADLINE}",
        f"episodes={check['episodes']}",
        f"seed={check['seed']}",
        "gif=false",
        "device=cpu",
    ]
    result = run_evaluation(compose_config(overrides, "evaluate"), tmp_path, overrides)
    for key in KEYS:  # rel 1e-5: thread counts reorder sums; a wrong policy is far off
        assert result[key] == pytest.approx(check[key], rel=1e-5), key


@pytest.mark.slow
@pytest.mark.parametrize("name", exported_policies() or [HEADLINE])
def test_export_evaluates_to_its_runs_final_evaluation(name, tmp_path):
    """All 64 held-out episodes: the export reproduces its run's ``evaluation.json``."""
    export = load_policy_export(name)
    evaluation = export["evaluation"]
    algo, settings = load_trained(export)
    result = evaluate_policy(algo, settings, evaluation["episodes"], evaluation["seed"])
    for key in KEYS:
        # Within three standard errors of the run's 64-episode mean, or rel 1e-4 (runs of
        # older commits differ in the last digits). A CPU with other kernels (AVX-512 against
        # AVX2) rounds differently, and a closed loop can grow that: the DAgger set
        # student's 2.6154 / 61.731 is 2.6289 / 61.791 on AVX2 (0.2 / 1.1 standard errors).
        # A wrong or partly loaded policy, or changed physics, is many standard errors off.
        error = evaluation[f"{key}_std"] / evaluation["episodes"] ** 0.5
        tolerance = max(3 * error, 1e-4 * abs(evaluation[key]))
        assert result[key] == pytest.approx(evaluation[key], abs=tolerance), key


def test_export_dir_is_in_the_repository():
    assert EXPORT_DIR == REPO / "docs" / "results" / "policies"
