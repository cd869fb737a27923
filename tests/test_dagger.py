"""algorithm=dagger: behaviour cloning and DAgger rounds on MPPI labels, through the trainer."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import pytest
import torch
from conftest import evaluate_run
from tensordict import TensorDict

from marl_uav.algorithms.dagger import DAgger
from marl_uav.checks import ConfigError
from marl_uav.core import make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.envs.keys import OBSERVATION
from marl_uav.policies.heuristics import GreedyPolicy
from marl_uav.policies.labeller import (
    LABEL_ACTION,
    LABEL_VALUE,
    PROPOSAL_VALUE,
    load_labels,
    shard_paths,
)
from marl_uav.policies.mppi import MPPIPlanner
from marl_uav.training.checkpoint import load_checkpoint
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.episodes import evaluate
from marl_uav.training.trainer import build_algorithm, make_train_env, train

# A tiny planner and budget: 4 rounds of 40 states, 20-slot episodes.
TINY = [
    "algorithm=dagger",
    "scenario=small",
    "trainer=tiny",
    "scenario.episode_length=20",
    "env.num_envs=4",
    "trainer.total_frames=160",
    "trainer.frames_per_batch=40",
    "trainer.eval_every_frames=80",
    "trainer.checkpoint_every_frames=80",
    "trainer.eval_episodes=2",
    "trainer.num_threads=1",
    "algorithm.samples=8",
    "algorithm.horizon=4",
    "algorithm.iterations=1",
    "algorithm.elites=4",
    "algorithm.chunk=16",
    "algorithm.bc_updates=20",
    "algorithm.updates_per_round=10",
    "algorithm.batch_size=32",
    "device=cpu",
]


def _algorithm(*overrides: str) -> DAgger:
    return build_algorithm(validate_config(compose_config([*TINY, *overrides])))


def _greedy_dataset(n_envs: int = 32) -> TensorDict:
    """Observations of a small scenario and greedy's actions there (a fixed target)."""
    sim = Simulator(make_scenario("small", episode_length=20), n_envs, seed=0)
    sim.reset()
    obs = sim.observations()
    return TensorDict({OBSERVATION: obs, LABEL_ACTION: GreedyPolicy(sim.config)(obs)}, [n_envs])


@pytest.mark.parametrize("loss", ["nll", "mse"])
def test_loss_falls_on_a_tiny_dataset(loss: str) -> None:
    torch.manual_seed(0)
    algo = _algorithm(f"algorithm.loss={loss}")
    data = _greedy_dataset()
    first = [algo.gradient_step(data) for _ in range(5)]
    for _ in range(150):
        last = algo.gradient_step(data)
    assert last["loss_bc"] < first[0]["loss_bc"] - 0.5
    assert last["action_error"] < 0.5 * first[0]["action_error"]


def test_checkpoint_round_trips(tmp_path: Path) -> None:
    torch.manual_seed(0)
    algo = _algorithm()
    data = _greedy_dataset()
    for _ in range(10):
        algo.gradient_step(data)
    algo.beta, algo.rounds = 0.25, 3
    path = tmp_path / "state.pt"
    torch.save(algo.state_dict(), path)
    other = _algorithm()
    other.load_state_dict(torch.load(path, weights_only=True))
    obs = data.get(OBSERVATION)
    assert torch.equal(algo.evaluation_policy()(obs), other.evaluation_policy()(obs))
    assert (other.beta, other.rounds, other.updates) == (0.25, 3, 10)


def test_the_first_round_is_the_planners_rollout() -> None:
    """With beta=1 the collection's actions and labels are the planner's (the same planner
    as a label, seeded by its call)."""
    algo = _algorithm()
    sim = Simulator(algo.scenario, 3, seed=0)
    sim.reset()
    td = TensorDict(
        {OBSERVATION: sim.observations(), "step_count": torch.zeros(3, 1, dtype=torch.long)}, [3]
    )
    out = algo.policy(td)
    assert out["labelled"].all()
    planner = MPPIPlanner(
        algo.scenario, samples=8, horizon=4, iterations=1, elites=4, seed=1_000_000_007
    )
    assert torch.allclose(out["uav", "action"], planner.act(sim), atol=1e-5)
    assert torch.equal(out["uav", "action"], out[LABEL_ACTION])


@pytest.mark.parametrize(
    "model",
    [["model.obs_encoder=flat"], ["model.obs_encoder=set"], ["model=tla", "model.window=2"]],
)
def test_tiny_train_writes_metrics_and_a_checkpoint_that_evaluates(
    tmp_path: Path, model: list[str]
) -> None:
    train(compose_config([*TINY, *model]), tmp_path)
    with open(tmp_path / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["frames"]) for r in rows] == [80.0, 160.0]
    assert float(rows[-1]["labels"]) == 140.0  # mean of rounds 2 and 3: 120 and 160 labels
    assert float(rows[0]["beta"]) == 0.75  # mean of rounds 0 and 1: beta 1, then 0.5
    rounds = sorted(p.name for p in (tmp_path / "labels").glob("round_*"))
    assert rounds == [f"round_{r:05d}" for r in range(4)]
    checkpoint = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert checkpoint["algorithm"]["rounds"] == 4
    evaluate_run(tmp_path, tmp_path / "eval")  # the run's numbers again, in range
    # The student as the planner's proposal (algorithm=mppi algorithm.proposal=RUN_DIR).
    planner = build_algorithm(
        validate_config(
            compose_config(
                [
                    "algorithm=mppi",
                    "scenario=small",
                    "scenario.episode_length=20",
                    f"algorithm.proposal={tmp_path}",
                    "algorithm.samples=4",
                    "algorithm.horizon=3",
                    "algorithm.iterations=1",
                    "algorithm.elites=2",
                    "device=cpu",
                ]
            )
        )
    ).evaluation_policy()
    assert planner.proposal is not None
    assert math.isfinite(evaluate(planner, planner.config, episodes=1, seed=0)["return_mean"])


def _collected(algo: DAgger, overrides: list[str], seed: int) -> TensorDict:
    """A batch as the collector gathers it: (2 envs, 5 slots) of the algorithm's policy."""
    env = make_train_env(validate_config(compose_config([*TINY, *overrides])), num_envs=2)
    env.set_seed(seed)
    return env.rollout(5, algo.policy, break_when_any_done=False)


def test_a_killed_round_labels_the_states_it_saved(tmp_path: Path) -> None:
    overrides = ["algorithm.beta=0", "algorithm.chunk=4", f"algorithm.label_dir={tmp_path}"]
    algo = _algorithm(*overrides)
    list(algo.samples(_collected(algo, overrides, seed=0)))
    shards = tmp_path / "round_00000" / "labels"
    whole = load_labels(shards)
    assert whole.shape == (10,) and len(shard_paths(shards)) == 3
    # Killed after the first shard: the next process (from the same checkpoint) collects
    # another batch, but labels the states the killed one saved, from shard 1 on.
    for path in shard_paths(shards)[1:]:
        shutil.rmtree(path)
    other = _algorithm(*overrides)
    list(other.samples(_collected(other, overrides, seed=1)))
    resumed = load_labels(shards)
    assert torch.equal(resumed["uav_pos"], whole["uav_pos"])
    assert torch.equal(resumed[LABEL_ACTION], whole[LABEL_ACTION])
    assert other.label_count() == 10 and other.rounds == 1


def test_dagger_figure_keeps_the_students_apart(tmp_path):
    # flat, tla and set students are rows of their own (method suffixes), beside the
    # standard runs' SAC-TLA and greedy; other methods of those folders are left out.
    from test_plots import write_run

    from marl_uav.results.plots import make_dagger_results

    runs, standard = tmp_path / "dagger", tmp_path / "standard"
    for seed in (0, 1):
        write_run(runs, "dagger", seed, [(4_000, 6.0, -70.0), (48_000, 2.7 + seed, -55.0)])
        write_run(standard, "sac_tla", seed, [(10_000, 12.0, -80.0), (200_000, 5.0, -40.0)])
    write_run(runs, "dagger", 0, [(48_000, 2.5, -50.0)], model={"obs_encoder": "set"})
    tla = {"encoder": "tla", "window": 8, "layer_norm": True, "attention": True}
    write_run(runs, "dagger", 0, [(48_000, 3.1, -60.0)], model=tla)
    write_run(standard, "greedy", 0, [(0, 4.0, -30.0)])
    write_run(standard, "td3", 0, [(200_000, 20.0, -90.0)])
    files = make_dagger_results(runs, standard, tmp_path / "out")
    assert files["curves"].stat().st_size > 10_000
    assert files["drawn"] == {
        "dagger": 2,
        "dagger_tla": 1,
        "dagger_set": 1,
        "sac_tla": 2,
        "greedy": 1,
    }


def test_the_teacher_budget_grows_by_round(tmp_path: Path) -> None:
    """Rounds 0-1 labelled by 8 x 1, rounds 2-3 by 16 x 2 (the schedule's second stage)."""
    schedule = [
        "algorithm.teacher_rounds=[0,2]",
        "algorithm.teacher_samples=[8,16]",
        "algorithm.teacher_iterations=[1,2]",
    ]
    train(compose_config([*TINY, *schedule]), tmp_path)
    with open(tmp_path / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["teacher_samples"]) for r in rows] == [8.0, 16.0]
    assert [float(r["teacher_iterations"]) for r in rows] == [1.0, 2.0]
    for r, (samples, iterations) in enumerate([(8, 1), (8, 1), (16, 2), (16, 2)]):
        job = json.loads(
            (tmp_path / "labels" / f"round_{r:05d}" / "labels" / "job.json").read_text()
        )
        assert (job["settings"]["samples"], job["settings"]["iterations"]) == (samples, iterations)


@pytest.mark.parametrize(
    "schedule",
    [
        ["algorithm.teacher_rounds=[0,2]", "algorithm.teacher_samples=[8]"],
        ["algorithm.teacher_rounds=[1]", "algorithm.teacher_samples=[8]"],
        ["algorithm.teacher_rounds=[0,0]", "algorithm.teacher_samples=[8,8]"],
        ["algorithm.teacher_rounds=[0]", "algorithm.teacher_samples=[1]"],
    ],
)
def test_a_bad_teacher_schedule_names_its_keys(schedule: list[str]) -> None:
    n = len(schedule[0].split(","))
    iterations = f"algorithm.teacher_iterations=[{','.join(['1'] * n)}]"
    with pytest.raises(ConfigError, match=r"algorithm\.teacher_"):
        validate_config(compose_config([*TINY, *schedule, iterations]))


def test_a_second_round_starts_from_a_trained_actor(tmp_path: Path) -> None:
    """init_actor: the student starts as a fine-tune's actor (here SAC + critic LN's, the
    same flat model), through the trainer from a DAgger run; its frame-0 row is the start."""
    torch.manual_seed(0)
    small = ["scenario=small", "scenario.episode_length=20", "device=cpu"]
    finetune = build_algorithm(
        validate_config(compose_config(["algorithm=sac_critic_ln_finetune", *small]))
    )
    algo = _algorithm()
    obs = _greedy_dataset().get(OBSERVATION)
    assert not torch.equal(algo.evaluation_policy()(obs), finetune.evaluation_policy()(obs))
    algo.load_actor(finetune)
    assert torch.equal(algo.evaluation_policy()(obs), finetune.evaluation_policy()(obs))

    first = tmp_path / "first"
    train(compose_config([*TINY, "trainer.total_frames=80"]), first)
    second = tmp_path / "second"
    overrides = [f"algorithm.init_actor={first}", "algorithm.student_proposal=true"]
    train(compose_config([*TINY, "trainer.total_frames=80", *overrides]), second)
    with open(first / "metrics.csv") as f:
        start = list(csv.DictReader(f))[-1]
    with open(second / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["frames"]) for r in rows] == [0.0, 80.0]
    assert rows[0]["time_avg_aoi"] == start["time_avg_aoi"]
    with pytest.raises(ConfigError, match=r"model\.obs_encoder: student 'flat', this run 'set'"):
        train(
            compose_config([*TINY, f"algorithm.init_actor={first}", "model.obs_encoder=set"]),
            tmp_path / "bad",
        )


# ----------------------------------------------------------------- regret weighting
REGRET = ["algorithm.student_proposal=true", "algorithm.regret_weight=0.5"]


def test_regret_weighted_rounds_keep_the_students_regret(tmp_path: Path) -> None:
    """Each label keeps the proposal's predicted return beside the plan's (never above it:
    the proposal is a candidate), and each round logs the mean gain."""
    train(compose_config([*TINY, *REGRET]), tmp_path)
    for rdir in sorted((tmp_path / "labels").glob("round_*")):
        labels = load_labels(rdir / "labels")
        if labels.shape[0]:
            gain = labels[LABEL_VALUE] - labels[PROPOSAL_VALUE]
            assert (gain >= -1e-4).all() and gain.max() > 0
    with open(tmp_path / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert all(float(r["label_regret"]) >= 0 for r in rows if r["label_regret"])
    assert math.isfinite(float(rows[-1]["loss_bc"]))


def test_the_regret_weights_the_labels_loss() -> None:
    """With regret_weight=1, a label with no gain counts for nothing: the loss is the NLL of
    the labels that have one; with 0.5 it is halfway to the plain mean."""
    torch.manual_seed(0)
    data = _greedy_dataset(32)
    gain = torch.cat([torch.zeros(16), torch.ones(16)])
    data.set(LABEL_VALUE, gain)
    data.set(PROPOSAL_VALUE, torch.zeros(32))
    full = _algorithm("algorithm.student_proposal=true", "algorithm.regret_weight=1.0")
    plain = _algorithm()
    plain.actor.load_state_dict(full.actor.state_dict())
    weighted, _ = full.losses(data, True)
    gaining, _ = plain.losses(data[16:], True)
    everyone, _ = plain.losses(data, True)
    assert torch.allclose(weighted["loss_bc"], gaining["loss_bc"], atol=1e-5)
    half = _algorithm("algorithm.student_proposal=true", "algorithm.regret_weight=0.5")
    half.actor.load_state_dict(full.actor.state_dict())
    between = 0.5 * (weighted["loss_bc"] + everyone["loss_bc"])
    assert torch.allclose(half.losses(data, True)[0]["loss_bc"], between, atol=1e-5)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (["algorithm.student_proposal=true", "algorithm.regret_weight=-0.1"], "regret_weight"),
        (["algorithm.student_proposal=true", "algorithm.regret_weight=1.5"], "regret_weight"),
        (["algorithm.student_proposal=true", "algorithm.regret_weight=nan"], "regret_weight"),
        (["algorithm.regret_weight=0.5"], "student_proposal"),
        ([*REGRET, "algorithm.samples=2", "algorithm.elites=2"], "at least 3 planner samples"),
    ],
)
def test_a_bad_regret_weight_is_refused(overrides: list[str], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        validate_config(compose_config([*TINY, *overrides]))


def test_polishing_a_finished_student_trains_it_and_leaves_the_run_alone(
    tmp_path: Path,
) -> None:
    from marl_uav.experiments.research import dagger_polish

    run = tmp_path / "run"
    train(compose_config(TINY), run)
    before = {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()}
    out = tmp_path / "polish.json"
    result = dagger_polish.main(
        [str(run), "--updates", "30", "--episodes", "2", "--json", str(out)]
    )
    row = json.loads(out.read_text())["runs"]["run"]
    assert row == result["runs"]["run"]
    assert row["labels"] == 160  # every round's labels: 4 rounds of 40
    assert math.isfinite(row["loss_first"]) and math.isfinite(row["loss_last"])
    assert row["before"] != row["after"]  # 30 updates moved the student
    # The run is only read: no file of it is new or rewritten (no label storage rebuilt).
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()} == before
    assert (
        dagger_polish.cosine_lr(1e-3, 0, 10) == 1e-3 and dagger_polish.cosine_lr(1e-3, 10, 10) == 0
    )
    # The last rounds only: their labels, and the run still untouched.
    last = dagger_polish.main([str(run), "--updates", "5", "--episodes", "1", "--last-rounds", "2"])
    assert last["runs"]["run"]["labels"] == 80 and last["runs"]["run"]["rounds"] == 2
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()} == before


def test_polishing_refuses_a_budget_of_no_updates(tmp_path: Path) -> None:
    from marl_uav.experiments.research import dagger_polish

    with pytest.raises(SystemExit):
        dagger_polish.main([str(tmp_path), "--updates", "0"])
    with pytest.raises(SystemExit):
        dagger_polish.main([str(tmp_path), "--last-rounds", "0"])


def test_the_proposal_bench_scores_the_labels_teacher(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``research.proposal --fresh --student``: the planner with and without its last plan,
    with and without the student, the fresh one with the student being DAgger's teacher."""
    from marl_uav.experiments.research import proposal

    run = tmp_path / "run"
    train(compose_config(TINY), run)
    out = tmp_path / "proposal.json"
    argv = ["--scenario", "small", "--episodes", "1", "--settings", "16x3x1"]
    proposal.main([*argv, "--student", str(run), "--fresh", "--json", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert list(rows) == [
        "greedy",
        "student",
        "mppi_16x3x1",
        "mppi_16x3x1_fresh",
        "mppi_16x3x1_student",
        "mppi_16x3x1_fresh_student",
    ]
    assert all(math.isfinite(row[key]) for row in rows.values() for key in proposal.KEYS)
    # The fresh planner forgets its plan after each slot; the closed-loop one keeps it.
    scenario = make_scenario("small")
    sim = Simulator(scenario, 1, seed=0)
    sim.reset()
    obs = sim.observations()
    closed = MPPIPlanner(scenario, samples=16, horizon=3, iterations=1)
    fresh = proposal.FreshPlanner(MPPIPlanner(scenario, samples=16, horizon=3, iterations=1))
    closed(obs), fresh(obs)
    assert closed._previous is not None and fresh.planner._previous is None
    with pytest.raises(SystemExit):
        proposal.main([*argv[:-1], "16x3"])
    assert "KxHxI" in capsys.readouterr().err


def test_the_teacher_draws_bench_drives_by_one_draw_or_their_mean(tmp_path: Path) -> None:
    """``research.teacher_draws``: the first draw is the fresh teacher of noise seed 0 (the
    same episodes as one such planner), the mean differs, and both keep the draws' spread."""
    from marl_uav.experiments.research import teacher_draws
    from marl_uav.experiments.research.proposal import FreshPlanner

    run = tmp_path / "run"
    train(compose_config(TINY), run)
    out = tmp_path / "draws.json"
    argv = ["--student", str(run), "--scenario", "small", "--settings", "16x3x1"]
    result = teacher_draws.main([*argv, "--draws", "2", "--episodes", "1", "--json", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert rows == result["rows"] and list(rows) == ["student", "one_draw", "mean_of_2"]
    assert rows["one_draw"]["spread"] > 0 and rows["mean_of_2"]["spread"] > 0  # seeds disagree
    from marl_uav.training.factory import load_trained

    student = load_trained(run)[0]
    scenario = make_scenario("small")
    fresh = FreshPlanner(
        MPPIPlanner(
            scenario,
            samples=16,
            horizon=3,
            iterations=1,
            proposal=student.evaluation_policy(deterministic=True),
            seed=0,
        )
    )
    alone = evaluate(fresh, "small", episodes=1, seed=999)
    assert rows["one_draw"]["return_mean"] == pytest.approx(alone["return_mean"], rel=1e-5)
    with pytest.raises(SystemExit):
        teacher_draws.main([*argv, "--draws", "1"])
