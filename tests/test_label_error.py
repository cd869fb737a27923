"""research.label_error: a DAgger student scored on its own run's labels and on another's."""

from __future__ import annotations

import csv
import json
import math
import tempfile
from pathlib import Path

import pytest
import torch
from test_dagger import TINY

from marl_uav.experiments.research import label_error
from marl_uav.training.config import compose_config
from marl_uav.training.trainer import train


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("label_error")
    out = {}
    for name, extra in (("a", []), ("b", ["seed=1"]), ("wide", ["scenario.n_sn=7"])):
        out[name] = root / name
        train(compose_config([*TINY, *extra]), out[name])
    return out


def test_the_student_is_scored_on_every_finished_round_and_the_runs_are_only_read(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    files = {p: p.stat().st_mtime_ns for run in runs.values() for p in run.rglob("*")}
    out = tmp_path / "errors.json"
    result = label_error.main(
        ["--student", str(runs["a"]), str(runs["a"]), str(runs["b"]), "--json", str(out)]
    )
    assert json.loads(out.read_text()) == result
    own, other = result["runs"]["label_error0_a"], result["runs"]["label_error0_b"]
    for row in (own, other):
        assert row["labels"] == 160 and len(row["rounds"]) == 4  # 4 rounds of 40 labels
        assert math.isfinite(row["action_error"]) and row["action_error"] > 0
        # over all rounds: the labels-weighted mean of the rounds'
        mean = sum(r["action_error"] * r["labels"] for r in row["rounds"].values()) / 160
        assert row["action_error"] == pytest.approx(mean)
    assert own != other
    # The last rounds only; and the batch does not change a mean.
    last = label_error.main(
        ["--student", str(runs["a"]), str(runs["a"]), "--last-rounds", "1", "--batch-size", "7"]
    )
    row = last["runs"]["label_error0_a"]
    assert list(row["rounds"]) == ["round_00003"]
    assert row["action_error"] == pytest.approx(own["rounds"]["round_00003"]["action_error"])
    assert row["loss_bc"] == pytest.approx(own["rounds"]["round_00003"]["loss_bc"], rel=1e-5)
    assert {p: p.stat().st_mtime_ns for run in runs.values() for p in run.rglob("*")} == files


def test_the_error_is_the_students_distance_to_the_labels(runs: dict[str, Path]) -> None:
    """One round recomputed by hand: the deterministic action against the label action."""
    from marl_uav.policies.labeller import LABEL_ACTION

    with tempfile.TemporaryDirectory() as scratch:
        algo, size_free = label_error.load_student(runs["a"], Path(scratch))
        round_dir = runs["b"] / "labels" / "round_00002"
        row = label_error.round_error(algo, size_free, round_dir, 1024)
        rows = torch.cat([algo._training_rows(p) for p in algo._load_round(round_dir)])
        with torch.no_grad():
            action = algo.actor.get_dist(rows).deterministic_sample
        expected = (action - rows.get(LABEL_ACTION)).square().sum(-1).mean()
    assert not size_free  # the flat encoder of TINY
    assert row["labels"] == rows.shape[0] == 40
    assert row["action_error"] == pytest.approx(float(expected), rel=1e-5)


def test_each_round_logs_the_students_error_on_its_labels_before_training_on_them(
    runs: dict[str, Path],
) -> None:
    """The first round's student is untrained: its error on the planner's labels is larger
    than the minibatches' after its behaviour-cloning updates."""
    with open(runs["a"] / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    fresh = [float(r["fresh_action_error"]) for r in rows]
    trained = [float(r["action_error"]) for r in rows]
    assert all(math.isfinite(x) and x > 0 for x in fresh)
    assert fresh[0] > trained[0]


def test_labels_at_another_size_are_refused_for_a_fixed_size_student(
    runs: dict[str, Path],
) -> None:
    with pytest.raises(ValueError, match="n_sn=7.*not size-free"):
        label_error.main(["--student", str(runs["a"]), str(runs["wide"])])


def test_a_label_run_without_a_checkpoint_is_refused(
    tmp_path: Path,
) -> None:
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        label_error.label_errors(None, False, tmp_path, 1024)
