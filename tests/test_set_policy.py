"""``model.obs_encoder=set`` end to end: training across layouts, every learner, and one
checkpoint evaluated at other SN and UAV counts (evaluate app and generalisation bench)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType

from marl_uav.algorithms.actor_critic import make_encoder
from marl_uav.core import make_scenario
from marl_uav.experiments.evaluate import EVALUATION, run_evaluation
from marl_uav.experiments.research.generalisation import main as bench_main
from marl_uav.models import SetEncoder, SetTLAEncoder, WindowEncoder
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.factory import load_trained
from marl_uav.training.trainer import build_algorithm, make_train_env, train

TINY = [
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
    "model.window=2",
    "device=cpu",
]
SET = ["model.obs_encoder=set", "model.set_embed_dim=8"]


@pytest.fixture(scope="module")
def set_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """SAC-TLA with the set encoder, trained across layouts for a few updates."""
    run_dir = tmp_path_factory.mktemp("set_run")
    train(
        compose_config([*TINY, *SET, "scenario.resample_sns=true", "algorithm.batch_size=32"]),
        run_dir,
    )
    return run_dir


def _evaluate_app(overrides: list[str], run_dir: Path) -> dict:
    return run_evaluation(compose_config(overrides, "evaluate"), run_dir, overrides)


def test_the_set_model_config_builds_set_encoders():
    scenario = make_scenario("small")
    tla = validate_config(compose_config([*TINY, *SET])).model
    encoder = make_encoder(tla, scenario)
    assert isinstance(encoder, WindowEncoder) and isinstance(encoder.encoder, SetTLAEncoder)
    assert encoder.out_dim == tla.hidden_size and tla.any_size
    mlp = validate_config(compose_config([*TINY, "algorithm=sac", *SET, "model.window=1"])).model
    encoder = make_encoder(mlp, scenario)
    assert isinstance(encoder, SetEncoder) and encoder.out_dim == mlp.mlp_hidden[-1]
    # The same weights on two SN counts: no parameter depends on n_sn.
    obs = {n: torch.rand(3, 2, 2 * scenario.n_uav + 3 * n) for n in (5, 40)}
    assert {n: encoder(o).shape for n, o in obs.items()} == {n: (3, 2, 256) for n in (5, 40)}


@pytest.mark.parametrize(
    "overrides",
    [
        ["algorithm=sac_tla"],
        ["algorithm=sac", "model.window=1"],
        ["algorithm=td3", "model.window=1"],
        ["algorithm=tqc", "model=tla"],
        ["algorithm=masac", "model=tla", "model.shared_encoder=false"],
        ["algorithm=ppo", "model=tla"],
    ],
    ids=lambda o: "-".join(x.split("=")[1] for x in o),
)
def test_every_learner_updates_with_the_set_encoder(overrides):
    settings = validate_config(
        compose_config([*TINY, *overrides, *SET, "algorithm.batch_size=32"])
        if overrides[0] != "algorithm=ppo"
        else compose_config([*TINY, *overrides, *SET, "algorithm.minibatch_size=40"])
    )
    algo = build_algorithm(settings, make_train_env(settings))
    params = [p for group in algo.optimizer.param_groups for p in group["params"]]
    before = [p.detach().clone() for p in params]
    env = make_train_env(settings)
    env.set_seed(0)
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=160,
        total_frames=160,
        exploration_type=ExplorationType.RANDOM,
        auto_register_policy_transforms=False,
    )
    batch = next(iter(collector))
    collector.shutdown()
    if not algo.capabilities.on_policy:
        algo.store(batch)
    metrics = algo.update(batch)
    assert metrics and all(math.isfinite(v) for v in metrics.values())
    assert any(not torch.equal(b, p) for b, p in zip(before, params, strict=True))


def test_the_checkpoint_evaluates_at_other_sizes(set_run: Path, tmp_path: Path):
    trained = make_scenario("small")
    for key, value in (("n_sn", 30), ("n_uav", trained.n_uav + 1)):
        out = tmp_path / key
        result = _evaluate_app(
            [
                f"checkpoint={set_run}",
                f"scenario.{key}={value}",
                "episodes=2",
                "gif=false",
                "device=cpu",
            ],
            out,
        )
        assert json.loads((out / EVALUATION).read_text()) == result
        assert result["frames"] == 160 and 0 < result["time_avg_aoi"] < 1e3
        n_uav = value if key == "n_uav" else trained.n_uav
        assert {k for k in result if k.startswith("return_uav_")} == {
            f"return_uav_{j}" for j in range(n_uav)
        }
    # The same weights: loaded at 30 SNs, every parameter equals the checkpoint's.
    algo, _ = load_trained(set_run)
    other, _ = load_trained(set_run, scenario=make_scenario("small", n_sn=30))
    for (name, a), (_, b) in zip(
        algo.nets.policy.named_parameters(), other.nets.policy.named_parameters(), strict=True
    ):
        assert torch.equal(a, b), name


def test_the_generalisation_bench_runs_the_checkpoint_at_another_n_sn(set_run, tmp_path):
    out = tmp_path / "generalisation.json"
    results = bench_main(
        [
            "--checkpoint",
            str(set_run),
            "--episodes",
            "2",
            "--layouts",
            "2",
            "--methods",
            "checkpoint,greedy",
            "--override",
            "scenario.n_sn=30",
            "--json",
            str(out),
            "--no-progress",
        ]
    )
    assert json.loads(out.read_text()) == json.loads(json.dumps(results))
    for method in ("checkpoint", "greedy"):
        assert set(results[method]) >= {"training_layout", "unseen_layouts"}
        assert math.isfinite(results[method]["unseen_layouts"]["time_avg_aoi"])


def test_sized_heads_refuse_other_sizes_and_name_the_key(tmp_path: Path):
    run_dir = tmp_path / "agent_id"
    train(compose_config([*TINY, *SET, "model.agent_id=true", "algorithm.batch_size=32"]), run_dir)
    with pytest.raises(ValueError, match=r"n_uav=3 \(trained with 2\).*model\.agent_id"):
        _evaluate_app([f"checkpoint={run_dir}", "scenario.n_uav=3", "gif=false"], tmp_path / "e")
    with pytest.raises(ValueError, match=r"model\.obs_encoder.*'flat', 'set'"):
        validate_config(compose_config([*TINY, "model.obs_encoder=sets"]))
    with pytest.raises(ValueError, match=r"model\.set_pooling"):
        validate_config(compose_config([*TINY, *SET, "model.set_pooling=max"]))
