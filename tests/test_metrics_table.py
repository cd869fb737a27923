"""One metric table (``marl_uav.training.metrics``): the evaluation, ``metrics.csv``, the
logger and the results' summaries all read it, so a new metric is its row and its
computation, and nothing else."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from marl_uav.results.runs import find_runs, summarize_runs
from marl_uav.training import metrics
from marl_uav.training.config import compose_config
from marl_uav.training.episodes import EpisodeStats, evaluate
from marl_uav.training.trainer import train

TINY = ["scenario=small", "trainer=tiny", "device=cpu", "trainer.num_threads=1"]


def test_every_key_of_an_evaluation_is_a_row_of_the_table():
    result = evaluate("greedy", "small", episodes=2, seed=3)
    n_uav = sum(k.startswith("return_uav_") for k in result)
    columns = metrics.evaluation_columns(result, n_uav)
    assert sorted([*columns, "episodes"]) == sorted(result)
    assert columns[:5] == list(metrics.headline())
    for name in ("time_avg_aoi", "energy_kj", "q_fraction", "coverage", "return_mean"):
        assert metrics.metric(name).summary and metrics.metric(name).short


def test_directions_and_labels():
    assert metrics.lower_is_better("time_avg_aoi") and not metrics.lower_is_better("coverage")
    assert metrics.axis_label("energy_kj") == "UAV energy per episode (kJ)"
    assert metrics.axis_label("not_a_metric") == "not_a_metric"
    with pytest.raises(KeyError, match="no metric named 'nope'"):
        metrics.metric("nope")


def test_a_new_metric_is_a_row_and_a_computation(tmp_path, monkeypatch):
    """Add a row and its EpisodeStats property: it reaches evaluation.json, metrics.csv
    (the logger writes the same row) and the results' summary.csv."""
    row = metrics.Metric(
        "mean_speed", "flying speed", "m/s", False, "mean_speed", spread=True, summary=True
    )
    monkeypatch.setattr(metrics, "METRICS", (*metrics.METRICS, row))
    monkeypatch.setattr(
        EpisodeStats, "mean_speed", property(lambda s: s.speed.mean((1, 2))), raising=False
    )
    cfg = compose_config(["algorithm=greedy", *TINY])
    train(cfg, tmp_path / "run")
    evaluation = json.loads((tmp_path / "run" / "evaluation.json").read_text())
    assert evaluation["mean_speed"] > 0 and "mean_speed_std" in evaluation
    csv = pd.read_csv(tmp_path / "run" / "metrics.csv")
    assert {"mean_speed", "mean_speed_std"} <= set(csv.columns)
    summary = summarize_runs(find_runs(tmp_path))
    assert summary.loc[0, "mean_speed"] == pytest.approx(evaluation["mean_speed"])
    assert {"mean_speed_std", "mean_speed_ci_low", "mean_speed_ci_high"} <= set(summary.columns)
