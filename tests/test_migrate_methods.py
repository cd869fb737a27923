"""A run records its method when it starts; the committed run folders got theirs from the
one-time migration (``marl_uav.results.migrate_methods``), which gives today's names."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from marl_uav.algorithms.methods import method_of
from marl_uav.results import reproduce
from marl_uav.results.committed_figures import RESULT_SWEEPS
from marl_uav.results.migrate_methods import legacy_method_name, migrate, run_folders
from marl_uav.results.runs import (
    MissingMethodError,
    find_runs,
    load_config,
    load_run,
    summarize_runs,
)
from marl_uav.training.rundir import RUN_RECORD, read_run_record

RESULTS = reproduce.REPO / "docs" / "results"
FOLDERS = run_folders(RESULTS)


def test_every_committed_run_folder_records_the_name_the_old_derivation_gives():
    assert len(FOLDERS) >= 90
    for folder in FOLDERS:
        config = load_config(folder / "config.yaml")
        record = read_run_record(folder)
        assert record.get("method") == legacy_method_name(config), folder
        # the derivation the trainer runs now names them the same
        assert method_of(config) == record["method"], folder
        assert record["algorithm"] == config["algorithm"]["name"]
        assert record["seed"] == config.get("seed", 0)
    assert migrate(RESULTS) == []  # nothing left to migrate


def test_the_comparisons_summary_table_is_unchanged():
    notes: list[str] = []
    runs = [r for sweep in RESULT_SWEEPS for r in find_runs(RESULTS / sweep, notes)]
    assert not any("no method" in n for n in notes)
    text = summarize_runs(runs).to_csv(index=False)
    assert text == (RESULTS / "standard" / "summary.csv").read_text()


def _copy_without_record(tmp_path: Path) -> Path:
    source = RESULTS / "standard" / "runs" / "ablations" / "no_window_seed0"
    folder = tmp_path / "old_run"
    shutil.copytree(source, folder)
    (folder / RUN_RECORD).unlink()
    return folder


def test_a_run_folder_without_a_method_is_named_not_guessed(tmp_path):
    folder = _copy_without_record(tmp_path)
    with pytest.raises(MissingMethodError, match=str(folder)):
        _ = load_run(folder).method
    notes: list[str] = []
    assert find_runs(tmp_path, notes) == []
    assert any(str(folder) in n and "migrate_methods" in n for n in notes)
    assert migrate(tmp_path) == [folder]
    assert load_run(folder).method == "sac_tla_no_window"


def test_a_snapshot_of_a_run_from_an_old_commit_gets_its_method(tmp_path):
    running = _copy_without_record(tmp_path)
    dest = tmp_path / "results" / "no_window_seed0"
    dest.parent.mkdir()
    reproduce.snapshot(running, dest, tmp_path / "runs")
    assert read_run_record(dest)["method"] == "sac_tla_no_window"
    # a run that recorded its own method keeps it
    (running / RUN_RECORD).write_text('{"method": "kept", "algorithm": "sac_tla", "seed": 0}')
    reproduce.snapshot(running, dest, tmp_path / "runs")
    assert read_run_record(dest)["method"] == "kept"
