"""Ranking a tuning sweep: settings from the configs, scores from the periodic evaluations."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml

from marl_uav.results.runs import find_runs
from marl_uav.results.tuning import main, rank_settings, varied_keys
from marl_uav.training.rundir import write_run_record


def _run(root: Path, lr: float, seed: int, aoi: list[float], held_out: float) -> None:
    path = root / f"lr{lr}_seed{seed}"
    path.mkdir(parents=True)
    config = {"seed": seed, "algorithm": {"name": "ppo", "lr": lr, "gamma": 0.95}}
    (path / "config.yaml").write_text(yaml.safe_dump(config))
    write_run_record(path, "ppo", "ppo", seed)
    frames = [10_000 * (i + 1) for i in range(len(aoi))]
    pd.DataFrame({"frames": frames, "time_avg_aoi": aoi}).to_csv(path / "metrics.csv", index=False)
    (path / "evaluation.json").write_text(json.dumps({"time_avg_aoi": held_out}))


@pytest.fixture
def sweep(tmp_path):
    # lr 1e-3 ends better on the periodic evaluations; lr 3e-4 on the held-out episodes.
    _run(tmp_path, 3e-4, 0, [20, 9, 8, 7], held_out=5.0)
    _run(tmp_path, 3e-4, 1, [20, 11, 10, 9], held_out=5.0)
    _run(tmp_path, 1e-3, 0, [20, 5, 6, 7], held_out=9.0)
    return tmp_path


def test_settings_rank_on_the_periodic_evaluations_not_the_held_out_ones(sweep, capsys):
    runs = find_runs(sweep)
    assert varied_keys(runs) == ["algorithm.lr"]  # seeds and equal keys are not settings
    table = rank_settings(runs, last=3)
    assert list(table["algorithm.lr"]) == [1e-3, 3e-4]
    assert table.loc[0, "score"] == pytest.approx(6.0)  # mean of 5, 6, 7
    assert table.loc[1, "score"] == pytest.approx(9.0)  # seeds (8) and (10) averaged
    assert table.loc[1, "seeds"] == 2 and table.loc[1, "score_std"] == pytest.approx(2**0.5)
    assert table.loc[1, "held_out"] == 5.0  # shown, never ranked on
    assert list(rank_settings(runs, last=1)["algorithm.lr"]) == [1e-3, 3e-4]  # 7 vs 8
    main([str(sweep), "--last", "3"])
    out = capsys.readouterr().out
    assert "| 0.001 | 1 | 40,000 | 6.00 | 9.00 |" in out
    assert "| 0.0003 | 2 | 40,000 | 9.00 +- 1.41 | 5.00 |" in out


def test_higher_is_better_metrics_rank_the_other_way(sweep):
    for path in sweep.iterdir():
        metrics = pd.read_csv(path / "metrics.csv")
        metrics["return_mean"] = -metrics["time_avg_aoi"]
        metrics.to_csv(path / "metrics.csv", index=False)
    table = rank_settings(find_runs(sweep), metric="return_mean")
    assert list(table["algorithm.lr"]) == [1e-3, 3e-4]
    with pytest.raises(ValueError, match="last must be >= 1"):
        rank_settings(find_runs(sweep), last=0)
