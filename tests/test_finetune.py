"""Planner-guided fine-tuning (``algorithm=sac_tla_finetune`` / ``sac_critic_ln_finetune``):
the distilled actor as the start, the planner's transitions in every batch, the critic
warm-up, and a tiny run through the trainer from a tiny DAgger run."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest
import torch
from conftest import evaluate_run
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.collectors import Collector

from marl_uav.algorithms.demonstrations import collect_demonstrations, shard_paths
from marl_uav.algorithms.finetune import DEMO, FinetuneAlgorithm
from marl_uav.checks import ConfigError
from marl_uav.core import make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.envs.keys import ACTION
from marl_uav.training.checkpoint import load_checkpoint
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.factory import load_trained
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


def _finetune(name: str, *overrides: str, run_dir: Path | None = None) -> FinetuneAlgorithm:
    """The algorithm as the trainer builds it (on the training env of ``env.num_envs``)."""
    settings = validate_config(compose_config([f"algorithm={name}", *COMMON, *DEMOS, *overrides]))
    return build_algorithm(settings, make_train_env(settings), run_dir=run_dir)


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
        "sac_critic_ln_finetune",
        "algorithm.demo_ratio=0.25",
        "algorithm.critic_warmup_updates=0",
        run_dir=tmp_path,
    )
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
    algo = _finetune("sac_tla_finetune", "algorithm.critic_warmup_updates=3", run_dir=tmp_path)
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
    evaluate_run(run, tmp_path / "eval")  # the run's numbers again, in range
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
        ("algorithm.bc_coef=-0.1", "algorithm.bc_coef"),
        ("algorithm.bc_coef=nan", "algorithm.bc_coef"),
        ("algorithm.bc_coef=inf", "algorithm.bc_coef"),
        ("algorithm.bc_schedule=cosine", "algorithm.bc_schedule"),
        ("algorithm.bc_frames=0", "algorithm.bc_frames"),
        ("algorithm.teacher_proposal=true", "algorithm.teacher_proposal"),  # no init_actor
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


def test_behaviour_cloning_needs_demonstration_rows() -> None:
    overrides = [
        "algorithm.bc_coef=1",
        "algorithm.demo_ratio=0",
        "algorithm.critic_warmup_updates=0",
    ]
    with pytest.raises(ConfigError, match=r"algorithm\.bc_coef.*algorithm\.demo_ratio"):
        validate_config(compose_config(["algorithm=sac_tla_finetune", *COMMON, *overrides]))


def test_a_bad_bc_coef_is_refused_before_any_file_is_written(tmp_path: Path) -> None:
    overrides = ["algorithm=sac_critic_ln_finetune", *COMMON, "algorithm.bc_coef=-1"]
    with pytest.raises(ConfigError, match=r"algorithm\.bc_coef"):
        train(compose_config(overrides), tmp_path / "run")
    # Only the lock the trainer holds while it checks: no config, metrics or demonstrations.
    assert [p.name for p in (tmp_path / "run").iterdir()] == [".train.lock"]


def test_the_behaviour_cloning_term_fades_and_is_logged(tmp_path: Path) -> None:
    """linear over 80 frames from 2: weight 1 after the first 40-frame batch, 0 after the
    second; the term is the weight times the NLL of the demonstration rows' actions, and a
    constant weight pulls the actor to the planner's actions."""
    torch.manual_seed(0)
    algo = _finetune(
        "sac_critic_ln_finetune",
        "algorithm.bc_coef=2",
        "algorithm.bc_frames=80",
        "algorithm.critic_warmup_updates=0",
        "algorithm.utd_ratio=0.05",  # 2 gradient steps a batch
        run_dir=tmp_path,
    )
    batch = _collected_batch(algo)
    first = [algo.gradient_step(s) for s in algo.samples(batch)]
    assert [m["bc_coef"] for m in first] == [1.0, 1.0]
    assert first[0]["loss_bc"] == pytest.approx(first[0]["bc_nll"])
    second = [algo.gradient_step(s) for s in algo.samples(batch)]
    assert [m["bc_coef"] for m in second] == [0.0, 0.0] and second[0]["loss_bc"] == 0.0
    assert algo.state_dict()["online_frames"] == 80

    torch.manual_seed(0)
    cloning = _finetune(
        "sac_critic_ln_finetune",
        "algorithm.bc_coef=10",
        "algorithm.bc_schedule=constant",
        "algorithm.critic_warmup_updates=0",
        run_dir=tmp_path,
    )
    sample = next(iter(cloning.samples(batch)))
    nll = [cloning.gradient_step(sample.clone())["bc_nll"] for _ in range(40)]
    assert nll[-1] < nll[0] - 0.5


def test_bc_coef_zero_adds_nothing(tmp_path: Path) -> None:
    algo = _finetune(
        "sac_critic_ln_finetune", "algorithm.critic_warmup_updates=0", run_dir=tmp_path
    )
    metrics = algo.gradient_step(next(iter(algo.samples(_collected_batch(algo)))))
    assert "loss_actor" in metrics
    assert not {"loss_bc", "bc_coef", "bc_nll"} & set(metrics)


# A tiny set-encoder student across layouts (a new SN layout every episode).
SET = ["model.obs_encoder=set", "scenario.resample_sns=true"]


def test_a_set_student_finetunes_across_layouts(tmp_path: Path) -> None:
    """A model.obs_encoder=set DAgger student on resampled layouts, then SAC + critic LN
    from it with the set encoder, the student as the demonstrations' proposal and the
    fading behaviour-cloning term."""
    student = tmp_path / "student"
    train(compose_config([*DAGGER, *SET]), student)
    trained, _ = load_trained(student)
    algo = _finetune("sac_critic_ln_finetune", *SET, f"algorithm.init_actor={student}")
    algo.load_actor(trained)
    obs = _observations()
    assert torch.equal(algo.evaluation_policy()(obs), trained.evaluation_policy()(obs))

    run = tmp_path / "run"
    overrides = [
        "algorithm=sac_critic_ln_finetune",
        *COMMON,
        *DEMOS,
        *SET,
        f"algorithm.init_actor={student}",
        "algorithm.critic_warmup_updates=10",
        "algorithm.teacher_proposal=true",
        "algorithm.bc_coef=1",
        "algorithm.bc_frames=700",
    ]
    train(compose_config(overrides), run)
    with open(run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    with open(student / "metrics.csv") as f:
        student_rows = list(csv.DictReader(f))
    assert rows[0]["time_avg_aoi"] == student_rows[-1]["time_avg_aoi"]
    # Batches end at 200 and 400 frames (weights 5/7, 3/7), then 600 and 800 (1/7, 0).
    assert float(rows[1]["bc_coef"]) == pytest.approx(4 / 7, abs=1e-6)
    assert float(rows[2]["bc_coef"]) == pytest.approx(1 / 14, abs=1e-6)
    assert float(rows[1]["bc_nll"]) > 0
    job = json.loads((run / "demos" / "demos.json").read_text())
    assert job["proposal"] == f"init_actor={student}"


def test_a_student_of_another_shape_is_refused_at_start_up(tmp_path: Path, student: Path) -> None:
    """One line naming each differing key, before any demonstration or metric is written."""
    run = tmp_path / "run"
    overrides = ["algorithm=sac_critic_ln_finetune", *COMMON, *DEMOS, *SET]
    with pytest.raises(ConfigError) as error:
        train(compose_config([*overrides, f"algorithm.init_actor={student}"]), run)
    message = str(error.value)
    assert "\n" not in message and "model.obs_encoder: student 'flat', this run 'set'" in message
    assert not (run / "demos").exists() and not (run / "metrics.csv").exists()
    # A flat student is sized by its layout; a window student by its window.
    algo = _finetune("sac_critic_ln_finetune", "scenario.n_sn=10")
    with pytest.raises(ConfigError, match=r"scenario\.n_sn: student 12, this run 10"):
        algo.check_student(load_checkpoint(student)["config"])
    tla = OmegaConf.to_container(compose_config([*DAGGER, "model=tla", "model.window=2"]))
    with pytest.raises(ConfigError, match=r"model\.window: student 2, this run 8") as error:
        _finetune("sac_tla_finetune").check_student(tla)
    assert "model.encoder" not in str(error.value)
