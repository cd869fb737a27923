"""Planner-guided fine-tuning (``algorithm=sac_tla_finetune`` / ``sac_critic_ln_finetune``):
the distilled actor as the start, the planner's transitions in every batch, the critic
warm-up, and a tiny run through the trainer from a tiny DAgger run."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector

from marl_uav.algorithms.demonstrations import collect_demonstrations, shard_paths
from marl_uav.algorithms.finetune import DEMO, FinetuneAlgorithm
from marl_uav.checks import ConfigError
from marl_uav.core import make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.envs.keys import ACTION
from marl_uav.experiments.evaluate import run_evaluation
from marl_uav.training.checkpoint import load_checkpoint, load_trained
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.trainer import build_algorithm, make_train_env, train

COMMON = [
    "scenario=small",
    "trainer=tiny",
    "scenario.episode_length=20",
    "env.num_envs=4",
    "trainer.num_threads=1",
    "device=cpu",
]
# A tiny DAgger student: 2 rounds of 40 states, a tiny planner.
DAGGER = [
    "algorithm=dagger",
    *COMMON,
    "trainer.total_frames=80",
    "trainer.frames_per_batch=40",
    "trainer.eval_every_frames=80",
    "trainer.checkpoint_every_frames=80",
    "algorithm.samples=8",
    "algorithm.horizon=4",
    "algorithm.elites=4",
    "algorithm.chunk=16",
    "algorithm.bc_updates=20",
    "algorithm.updates_per_round=10",
    "algorithm.batch_size=32",
]
# Tiny demonstrations: 2 shards of 4 episodes of 20 slots, a tiny teacher.
DEMOS = [
    "algorithm.demo_frames=160",
    "algorithm.demo_envs=4",
    "algorithm.teacher_samples=8",
    "algorithm.teacher_horizon=4",
    "algorithm.batch_size=32",
]


def _finetune(name: str, *overrides: str) -> FinetuneAlgorithm:
    """The algorithm as the trainer builds it (on the training env of ``env.num_envs``)."""
    settings = validate_config(compose_config([f"algorithm={name}", *COMMON, *DEMOS, *overrides]))
    return build_algorithm(settings, make_train_env(settings))


@pytest.fixture(scope="module")
def student(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny DAgger run (model=mlp) to start from."""
    run_dir = tmp_path_factory.mktemp("dagger")
    train(compose_config(DAGGER), run_dir)
    return run_dir


def _collected_batch(algo: FinetuneAlgorithm) -> TensorDict:
    """One ``(4, 10)`` collector batch of the algorithm's own policy, as the trainer's."""
    settings = validate_config(compose_config([f"algorithm={algo.name}", *COMMON, *DEMOS]))
    env = make_train_env(settings)
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=40,
        total_frames=40,
        auto_register_policy_transforms=False,
    )
    batch = next(iter(collector))
    collector.shutdown()
    return batch


def _observations() -> torch.Tensor:
    sim = Simulator(make_scenario("small", episode_length=20), 8, seed=1)
    sim.reset()
    return sim.observations()


def _params(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def _critic_params(algo: FinetuneAlgorithm) -> list[torch.Tensor]:
    """The Q ensemble's parameters (``SACLoss`` keeps them, stacked, apart from the module)."""
    return [p.detach().clone() for p in algo.loss.qvalue_network_params.values(True, True)]


def _same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_the_loaded_actor_acts_as_the_student(student: Path) -> None:
    trained, _ = load_trained(student)
    algo = _finetune("sac_critic_ln_finetune", f"algorithm.init_actor={student}")
    obs = _observations()
    assert not torch.equal(algo.evaluation_policy()(obs), trained.evaluation_policy()(obs))
    algo.load_actor(trained)
    assert torch.equal(algo.evaluation_policy()(obs), trained.evaluation_policy()(obs))


def test_a_tla_student_fills_the_shared_encoder() -> None:
    """A model=tla student's own encoder becomes SAC-TLA's shared (and target) encoder: the
    same actions over a window of slots."""
    torch.manual_seed(0)
    trained = build_algorithm(validate_config(compose_config([*DAGGER, "model=tla"])))
    algo = _finetune("sac_tla_finetune")
    algo.load_actor(trained)
    ours, theirs = algo.evaluation_policy(), trained.evaluation_policy()
    obs = _observations()
    for step in range(3):
        assert torch.equal(ours(obs + 0.01 * step), theirs(obs + 0.01 * step))
    assert _same(_params(algo.target_encoder), _params(algo.nets.encoder))


def test_an_actor_of_another_model_is_refused_naming_the_keys(student: Path) -> None:
    trained, _ = load_trained(student)
    algo = _finetune("sac_tla_finetune")
    with pytest.raises(ConfigError, match=r"algorithm.init_actor.*model.encoder"):
        algo.load_actor(trained)


def test_a_sampled_batch_holds_the_demo_share(tmp_path: Path) -> None:
    algo = _finetune(
        "sac_critic_ln_finetune", "algorithm.demo_ratio=0.25", "algorithm.critic_warmup_updates=0"
    )
    algo.run_dir = tmp_path
    sample = next(iter(algo.samples(_collected_batch(algo))))
    assert sample.batch_size == (32,)
    assert sample.get(DEMO).tolist() == [True] * 8 + [False] * 24
    # The marked rows are the planner's frames (its actions), the others the collected ones.
    shards = [TensorDict.load_memmap(path) for path in shard_paths(tmp_path / "demos")]
    planned = torch.cat([shard.get(ACTION).reshape(-1, 2, 2) for shard in shards])
    found = (sample.get(ACTION)[:, None] == planned[None]).all(-1).all(-1).any(-1)
    assert found[:8].all() and not found[8:].any()


def test_the_critic_warmup_trains_the_critic_and_not_the_actor(tmp_path: Path) -> None:
    """Checked on SAC-TLA's shared encoder, which the actor reads: it stays frozen too."""
    torch.manual_seed(0)
    algo = _finetune("sac_tla_finetune", "algorithm.critic_warmup_updates=3")
    algo.run_dir = tmp_path
    actor = [*_params(algo.nets.actor), *_params(algo.nets.encoder)]
    critic = _critic_params(algo)
    alpha = algo.loss.log_alpha.detach().clone()
    samples = algo.samples(_collected_batch(algo))
    for _ in range(3):
        metrics = algo.gradient_step(next(samples))
        assert set(metrics) >= {"loss_qvalue_warmup"} and "loss_actor" not in metrics
    assert _same([*_params(algo.nets.actor), *_params(algo.nets.encoder)], actor)
    assert torch.equal(algo.loss.log_alpha, alpha)
    assert not _same(_critic_params(algo), critic)
    assert not algo.warmed_up
    metrics = algo.gradient_step(next(samples))  # released: the actor learns
    assert algo.warmed_up
    assert "loss_actor" in metrics and metrics["demo_share"] == 0.5
    assert not _same(_params(algo.nets.actor), actor[: len(_params(algo.nets.actor))])


def test_a_killed_demonstration_collection_resumes_without_repeats(tmp_path: Path) -> None:
    algo = _finetune("sac_critic_ln_finetune")
    teacher = algo.cfg.teacher()
    keys = algo.stored_keys()
    scenario = algo.scenario

    def collect(directory: Path, on_shard=None) -> list[TensorDict]:
        return collect_demonstrations(
            directory, 160, scenario, teacher, keys, 4, 0, 1, "cpu", on_shard
        )

    whole = collect(tmp_path / "whole")

    def stop(i: int) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        collect(tmp_path / "killed", stop)
    assert [p.name for p in shard_paths(tmp_path / "killed")] == ["shard_00000"]
    resumed = collect(tmp_path / "killed")
    assert len(resumed) == len(whole) == 2
    for a, b in zip(whole, resumed, strict=True):
        assert (a == b).all()
    with pytest.raises(ConfigError, match="algorithm.demos"):
        collect_demonstrations(tmp_path / "whole", 160, scenario, teacher, keys, 2)


def test_tiny_finetune_starts_at_the_student_and_evaluates(tmp_path: Path, student: Path) -> None:
    run = tmp_path / "run"
    overrides = [
        "algorithm=sac_critic_ln_finetune",
        *COMMON,
        *DEMOS,
        f"algorithm.init_actor={student}",
        "algorithm.critic_warmup_updates=10",
    ]
    train(compose_config(overrides), run)
    with open(run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    with open(student / "metrics.csv") as f:
        student_rows = list(csv.DictReader(f))
    assert [float(r["frames"]) for r in rows] == [0.0, 400.0, 800.0]
    # Frame 0 is the student as loaded: its own last evaluation, on the same episodes.
    assert rows[0]["time_avg_aoi"] == student_rows[-1]["time_avg_aoi"]
    assert rows[0]["loss_qvalue"] == "" and float(rows[1]["loss_qvalue_warmup"]) > 0
    assert float(rows[1]["demo_share"]) == 0.5
    assert len(shard_paths(run / "demos")) == 2
    assert load_checkpoint(run)["algorithm"]["warmed_up"] is True
    result = run_evaluation(
        compose_config([f"checkpoint={run}", "episodes=2", "gif=false"], "evaluate"),
        tmp_path / "eval",
    )
    assert result["time_avg_aoi"] > 0
    # The run can be repeated without the student (the checkpoint holds the actor) and
    # resumes from its checkpoint with the demonstrations it collected.
    shutil.move(student, tmp_path / "student_moved")
    try:
        trained, _ = load_trained(run)
        assert trained.warmed_up
    finally:
        shutil.move(tmp_path / "student_moved", student)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("algorithm.demo_ratio=1.0", "algorithm.demo_ratio"),
        ("algorithm.demo_ratio=-0.5", "algorithm.demo_ratio"),
        ("algorithm.demo_ratio=0.005", "algorithm.demo_ratio"),  # no row of a 64 batch
        ("algorithm.critic_warmup_updates=-1", "algorithm.critic_warmup_updates"),
        ("algorithm.demo_frames=0", "algorithm.demo_frames"),
        ("algorithm.demo_envs=0", "algorithm.demo_envs"),
        ("algorithm.teacher_samples=0", "algorithm.teacher_samples"),
        ("algorithm.teacher_num_threads=0", "algorithm.teacher_num_threads"),
    ],
)
def test_bad_values_name_the_key(override: str, key: str) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        validate_config(compose_config(["algorithm=sac_tla_finetune", *COMMON, override]))


def test_a_missing_init_actor_names_the_key(tmp_path: Path) -> None:
    overrides = ["algorithm=sac_critic_ln_finetune", *COMMON, *DEMOS]
    with pytest.raises(ConfigError, match="algorithm.init_actor"):
        train(
            compose_config([*overrides, f"algorithm.init_actor={tmp_path / 'nothing'}"]),
            tmp_path / "run",
        )
