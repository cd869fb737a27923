"""Issue 37's chain as results: the figure's curves laid end to end by wall time, and the
docs table of each seed's stages with their scores."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pandas as pd

from marl_uav.results.chain_plot import _metrics, chain_curves, plot_chain, plot_finetunes
from marl_uav.results.pages import distillation

STAGES = {"dagger": (2, 3600.0, "flat: ..."), "finetune": (3, 1800.0, "its trainer.total_frames")}


def _chain(root: Path, seed: int) -> Path:
    """A committed chain folder: chain.json and each stage's metrics.csv."""
    folder = root / "dagger" / "chain" / "runs" / f"set_seed{seed}"
    record = {}
    for stage, (rows, wall, why) in STAGES.items():
        (folder / stage).mkdir(parents=True)
        with open(folder / stage / "metrics.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["frames", "time_avg_aoi", "return_mean", "wall_seconds"])
            for i in range(rows):
                writer.writerow([i * 100, 3.0 - i * 0.1 - seed, -60 + i, wall * i / (rows - 1)])
        record[stage] = {"frames": (rows - 1) * 100.0, "wall_seconds": wall, "stopped_by": why}
    (folder / "chain.json").write_text(json.dumps(record))
    return folder


def test_the_stages_follow_each_other_in_wall_time(tmp_path: Path) -> None:
    curves = chain_curves(_chain(tmp_path, 0))
    assert list(curves) == ["dagger", "finetune"]
    assert [r["wall_hours"] for r in curves["dagger"]] == [0.0, 1.0]
    # the fine-tune starts where DAgger ended (1 h) and runs its own 0.5 h
    assert [r["wall_hours"] for r in curves["finetune"]] == [1.0, 1.25, 1.5]
    assert curves["finetune"][-1]["time_avg_aoi"] == 2.8


def test_the_figure_and_the_table_come_from_the_chain_folders(tmp_path: Path) -> None:
    for seed in (0, 1):
        _chain(tmp_path, seed)
    pd.DataFrame(
        [
            {"name": "chain_dagger", "seed": 1, "paper_aoi": 1.234, "paper_return": -50.55},
            {"name": "mppi", "seed": 0, "paper_aoi": 2.0},
        ]
    ).to_csv(tmp_path / "leaderboard_seeds.csv", index=False)
    board = tmp_path / "leaderboard.csv"
    pd.DataFrame([{"name": "mppi", "paper_aoi": 2.07, "paper_return": -47.5}]).to_csv(board)
    out = plot_chain(tmp_path / "dagger" / "chain" / "runs", tmp_path / "c.png", board)
    assert out is not None and out.stat().st_size > 10_000
    assert plot_chain(tmp_path / "nothing", tmp_path / "none.png", board) is None

    table = distillation.chain(tmp_path).splitlines()
    assert len(table) == 2 + 2 * 3  # header, then two stages and the chain's total per seed
    assert table[2].startswith("| 0 | dagger | 100 | 1.00 | flat |")
    assert table[5] == "| 1 | dagger | 100 | 1.00 | flat | 1.23 |  | -50.5 |  |  |"
    assert table[6].startswith("| 1 | finetune | 200 | 0.50 | budget |")
    assert table[7] == "| 1 | whole chain so far |  | 1.50 |"


def test_the_finetunes_figure_reads_each_runs_curve_and_coefficient(tmp_path: Path) -> None:
    run = tmp_path / "fading"
    run.mkdir()
    with open(run / "metrics.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frames", "time_avg_aoi", "return_mean", "bc_coef"])
        writer.writerows([[0, 2.5, -58, ""], [100, 2.4, -57, 0.5], [200, 9.0, -120, 0.0]])
    rows = _metrics(run)
    # the frame-0 score has no coefficient yet (no actor step), not a coefficient of 0
    assert [r["bc_coef"] for r in rows][1:] == [0.5, 0.0] and rows[0]["bc_coef"] != 0
    out = plot_finetunes({"fading": run, "missing": tmp_path / "none"}, tmp_path / "f.png")
    assert out is not None and out.stat().st_size > 10_000
    assert plot_finetunes({"missing": tmp_path / "none"}, tmp_path / "g.png") is None
