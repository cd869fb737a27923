"""The teacher comparison bench: the same states labelled again by another planner setting,
one fresh student per teacher, resumable label shards."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from marl_uav.experiments.research import teacher_labels
from marl_uav.policies.labeller import LABEL_ACTION, load_labels
from marl_uav.training.config import compose_config
from marl_uav.training.trainer import train
from tests.test_dagger import TINY


@pytest.fixture(scope="module")
def dagger_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("dagger_run")
    train(compose_config(TINY), run)
    return run


def test_each_teacher_labels_the_same_states_and_trains_a_student(
    dagger_run: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    argv = [str(dagger_run), "--out", str(out), "--states", "24", "--steps", "5"]
    argv += ["--episodes", "2", "--student-seeds", "0", "1", "--teachers", "run", "16x4x1"]
    teacher_labels.main(argv)
    first = json.loads((out / "teacher_labels.json").read_text())
    rows = {r["teacher"]: r for r in first["rows"]}
    assert set(rows) == {"run", "16x4x1"}
    assert rows["run"]["label_distance"] == 0.0 and rows["run"]["labels_per_second"] == 0.0
    assert rows["16x4x1"]["label_distance"] > 0 and rows["16x4x1"]["labels_per_second"] > 0
    assert all(r["time_avg_aoi"] > 0 for r in rows.values())
    assert [s["student_seed"] for s in rows["run"]["students"]] == [0, 1]
    labels = load_labels(out / "labels_16x4x1")
    assert labels.shape == (24,) and labels[LABEL_ACTION].shape[-1] == 2
    assert first["settings"]["run_dir"] == dagger_run.name  # no machine path in the JSON
    # A second call finds the shards on disk: the same labels (and the rate measured when
    # they were written), the same students.
    shard = next((out / "labels_16x4x1").glob("shard_*"))
    written = shard.stat().st_mtime_ns
    student = out / "students" / "16x4x1_student1.json"
    trained = student.stat().st_mtime_ns
    teacher_labels.main(argv)
    again = {r["teacher"]: r for r in json.loads((out / "teacher_labels.json").read_text())["rows"]}
    assert shard.stat().st_mtime_ns == written and student.stat().st_mtime_ns == trained
    assert len(list((out / "students").glob("*.json"))) == 4  # 2 teachers x 2 seeds, kept
    distances = json.loads((out / "teacher_labels.json").read_text())["label_distances"]
    assert distances["run"]["run"] == 0.0 and distances["run"]["16x4x1"] > 0
    assert again["16x4x1"] == rows["16x4x1"]


def test_a_teacher_that_is_not_a_setting_is_refused(dagger_run: Path, tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        teacher_labels.main([str(dagger_run), "--out", str(tmp_path), "--teachers", "64x30"])
