"""Expert iteration as one command (``marl_uav.experiments.chain``): the stopping rule, the
chain's checks, and a tiny DAgger -> fine-tune -> DAgger chain that resumes after a kill."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from marl_uav.checks import ConfigError
from marl_uav.experiments import chain as chain_app
from marl_uav.experiments.chain import (
    ChainConfig,
    StageConfig,
    UntilFlat,
    flat_decision,
    load_chain,
    run_chain,
)

REPO = Path(__file__).resolve().parents[1]


def test_the_curve_is_flat_when_no_recent_evaluation_beats_the_best_before() -> None:
    rule = UntilFlat(step_frames=1, max_frames=1, patience=2, min_delta=0.05)
    falling = [(0, 5.0), (1, 4.0), (2, 3.0), (3, 2.9)]
    assert not flat_decision(falling, rule)[0]  # 2.9 beats 4.0 by more than 0.05
    assert flat_decision([*falling, (4, 2.95), (5, 2.88)], rule)[0]  # 2.88 vs 2.9: flat
    assert not flat_decision([(0, 5.0), (1, 4.0)], rule)[0]  # nothing before the last 2
    # Under a teacher schedule only the last teacher's evaluations count (from frames > 3).
    assert not flat_decision([*falling, (4, 2.95)], rule, count_from=3)[0]
    assert flat_decision([*falling, (4, 2.95), (5, 3.0)], rule, count_from=3)[0]


@pytest.mark.parametrize(
    ("stages", "match"),
    [
        ([], "chain.stages"),
        ([StageConfig(name="a"), StageConfig(name="a")], r"chain\.stages\[1\]\.name"),
        ([StageConfig(name="a", init_actor_from="b")], r"chain\.stages\[0\]\.init_actor_from"),
        ([StageConfig(name="a", overrides=["hydra.run.dir=x"])], "hydra.run.dir"),
        (
            [StageConfig(name="a", overrides=["trainer.total_frames=8"], until_flat=UntilFlat())],
            "trainer.total_frames",
        ),
        ([StageConfig(name="a", until_flat=UntilFlat(patience=0))], r"until_flat\.patience"),
        (
            [StageConfig(name="a", until_flat=UntilFlat(step_frames=8, max_frames=4))],
            r"until_flat\.max_frames",
        ),
    ],
)
def test_a_bad_chain_names_its_key(stages: list[StageConfig], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ChainConfig(stages=stages)


def test_the_shipped_chain_loads_and_an_unknown_key_is_named(tmp_path: Path) -> None:
    chain = load_chain(REPO / "conf" / "experiment" / "chain" / "set_expert_iteration.yaml")
    assert [s.name for s in chain.stages] == ["dagger", "finetune", "dagger2"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("stages:\n  - name: a\n    overide: []\n")
    with pytest.raises(ConfigError, match="overide"):
        load_chain(bad)


SMALL = [
    "scenario=small",
    "trainer=tiny",
    "scenario.episode_length=20",
    "env.num_envs=4",
    "trainer.num_threads=1",
    "trainer.eval_episodes=2",
    "device=cpu",
]
TINY_DAGGER = [
    "algorithm=dagger",
    "trainer.frames_per_batch=40",
    "trainer.eval_every_frames=40",
    "trainer.checkpoint_every_frames=40",
    "algorithm.samples=8",
    "algorithm.horizon=4",
    "algorithm.elites=4",
    "algorithm.chunk=16",
    "algorithm.bc_updates=20",
    "algorithm.updates_per_round=10",
    "algorithm.batch_size=32",
    "algorithm.student_proposal=true",
]
TINY_FINETUNE = [
    "algorithm=sac_critic_ln_finetune",
    "trainer.total_frames=400",
    "algorithm.demo_frames=80",
    "algorithm.demo_envs=4",
    "algorithm.teacher_samples=8",
    "algorithm.teacher_horizon=4",
    "algorithm.batch_size=32",
    "algorithm.critic_warmup_updates=10",
    "algorithm.teacher_proposal=true",
    "algorithm.bc_coef=1",
    "algorithm.bc_frames=200",
]


def _tiny_chain() -> ChainConfig:
    # min_delta=100: flat as soon as there are patience evaluations (a fixed stop).
    flat = UntilFlat(step_frames=40, max_frames=160, patience=1, min_delta=100.0)
    return ChainConfig(
        common=SMALL,
        stages=[
            StageConfig(name="dagger", overrides=TINY_DAGGER, until_flat=flat),
            StageConfig(name="finetune", overrides=TINY_FINETUNE, init_actor_from="dagger"),
            StageConfig(
                name="dagger2",
                overrides=[*TINY_DAGGER, "algorithm.beta=0.5"],
                init_actor_from="finetune",
                until_flat=UntilFlat(step_frames=40, max_frames=80, patience=5),
            ),
        ],
    )


def _files(out: Path) -> dict[str, int]:
    """Every file of the chain's runs with its mtime (the lock files aside)."""
    return {
        str(p.relative_to(out)): p.stat().st_mtime_ns
        for p in sorted(out.rglob("*"))
        if p.is_file() and p.name not in (".train.lock", "chain.json")
    }


@pytest.mark.slow
def test_a_tiny_chain_runs_and_resumes_without_repeating_a_stage(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "chain"
    # Killed when the fine-tune starts: DAgger is finished, nothing of the fine-tune written.
    real = chain_app._train_stage

    def killed_at_finetune(overrides, run_dir, total_frames):
        if run_dir.name == "finetune":
            raise KeyboardInterrupt
        return real(overrides, run_dir, total_frames)

    monkeypatch.setattr(chain_app, "_train_stage", killed_at_finetune)
    with pytest.raises(KeyboardInterrupt):
        run_chain(_tiny_chain(), out)
    dagger_files = _files(out / "dagger")
    monkeypatch.setattr(chain_app, "_train_stage", real)

    record = run_chain(_tiny_chain(), out)
    assert _files(out / "dagger") == dagger_files  # the finished stage was not repeated
    # DAgger: flat after its second evaluation (patience 1 needs one before it): 80 frames.
    assert record["dagger"]["frames"] == 80.0 and record["dagger"]["stopped_by"].startswith("flat")
    assert record["finetune"]["frames"] == 400.0
    # Never flat at min_delta 0.05 with patience 5: the label budget stops it.
    assert record["dagger2"]["frames"] == 80.0 and "max_frames" in record["dagger2"]["stopped_by"]
    assert json.loads((out / "chain.json").read_text()) == record
    assert f"init_actor: {out / 'dagger'}" in (out / "finetune" / "config.yaml").read_text()
    assert f"init_actor: {out / 'finetune'}" in (out / "dagger2" / "config.yaml").read_text()

    # The whole chain again: every stage is finished, nothing is written.
    before = _files(out)
    assert run_chain(_tiny_chain(), out) == record
    assert _files(out) == before


def test_a_bad_stage_value_stops_the_chain_before_any_file_is_written(tmp_path: Path) -> None:
    chain = _tiny_chain()
    chain.stages[1].overrides = [*TINY_FINETUNE, "algorithm.bc_coef=-1"]
    with pytest.raises(ConfigError, match=r"chain stage 'finetune'.*algorithm\.bc_coef"):
        run_chain(chain, tmp_path / "chain")
    assert not (tmp_path / "chain").exists()


@pytest.mark.slow
def test_the_runner_runs_a_chain_row_up_to_its_stage(tmp_path: Path) -> None:
    """A chain row of the reproduce runner (issue 37's records): the chain runs up to the
    row's stage, the stage is committed with chain.json beside it, and the next row's run
    continues the same chain without touching the finished stage."""
    import yaml

    from marl_uav.results.reproduce import main

    flat = {"step_frames": 40, "max_frames": 80, "patience": 1, "min_delta": 100.0}
    chain = tmp_path / "chain.yaml"
    stages = [
        {"name": "dagger", "overrides": TINY_DAGGER, "until_flat": flat},
        {"name": "finetune", "overrides": TINY_FINETUNE, "init_actor_from": "dagger"},
    ]
    chain.write_text(yaml.safe_dump({"common": SMALL, "stages": stages}))
    rows = [
        {
            "name": f"tiny_{stage}",
            "label": stage,
            "kind": "distillation",
            "overrides": [],
            "seeds": [0],
            "sweep": "tiny_chain",
            "subdir": f"c_seed{{seed}}/{stage}",
            "paper": "",
            "chain": str(chain),
            "depends": ["tiny_dagger"] if stage == "finetune" else [],
        }
        for stage in ("dagger", "finetune")
    ]
    records = tmp_path / "records.yaml"
    records.write_text(yaml.safe_dump(rows))
    results, runs = tmp_path / "results", tmp_path / "runs"
    args = ["--records", str(records), "--results", str(results), "--runs", str(runs)]
    args.append("--no-figures")

    assert main(["tiny_dagger", *args]) == 0
    out, committed = runs / "tiny_chain" / "c_seed0", results / "tiny_chain" / "c_seed0"
    assert list(json.loads((out / "chain.json").read_text())) == ["dagger"]
    assert not (out / "finetune").exists()  # the chain stopped after the row's stage
    assert list(json.loads((committed / "chain.json").read_text())) == ["dagger"]
    assert str(runs) not in (committed / "chain.json").read_text()  # no machine path
    dagger_metrics = (committed / "dagger" / "metrics.csv").stat().st_mtime_ns

    assert main(["tiny_finetune", *args]) == 0
    assert list(json.loads((committed / "chain.json").read_text())) == ["dagger", "finetune"]
    assert (committed / "finetune" / "evaluation.json").exists()
    assert (committed / "dagger" / "metrics.csv").stat().st_mtime_ns == dagger_metrics
