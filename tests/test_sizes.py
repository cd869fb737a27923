"""The sizing study (``python -m marl_uav.bench.sizes``): its CSV, zero-shot marks, resume,
the fitted cost order and the refusal of bad options."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from marl_uav.experiments.research import sizes
from marl_uav.experiments.research.size_cost import fit_order, fit_orders

TINY = ["--episodes", "1", "--override", "scenario.episode_length=5", "--no-plot"]


def _rows(path):
    with (path / "sizes.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_csv_columns_and_zero_shot(tmp_path):
    argv = ["--methods", "greedy", "dagger_set_layouts", "--n-uav", "2", "4"]
    argv += ["--n-sn", "30", "60", "--out", str(tmp_path), *TINY]
    assert sizes.main(argv) == 0
    rows = _rows(tmp_path)
    assert tuple(rows[0]) == sizes.COLUMNS
    for name in ("method", "n_uav", "n_sn", "zero_shot", "time_avg_aoi", "energy_kj"):
        assert name in rows[0]
    for metric in sizes.METRICS:
        assert {f"{metric}_std", f"{metric}_ci95"} <= set(rows[0])
    marks = {(r["method"], r["n_uav"], r["n_sn"]): r["zero_shot"] for r in rows}
    assert len(marks) == 8
    # trained at 4 UAVs / 60 SNs: that size is not zero-shot, the others are
    assert marks[("dagger_set_layouts", "4", "60")] == "False"
    assert marks[("dagger_set_layouts", "2", "30")] == "True"
    assert marks[("greedy", "2", "30")] == "False"  # a heuristic trained on no size
    # the density rule: 30 SNs get 400 m * sqrt(30 / 60)
    area = {r["n_sn"]: float(r["area_size"]) for r in rows}
    assert area["60"] == pytest.approx(400.0)
    assert area["30"] == pytest.approx(400.0 * np.sqrt(0.5), rel=1e-5)


def test_resume_skips_done_cells(tmp_path, capsys):
    argv = ["--methods", "static", "--n-sn", "30", "--out", str(tmp_path), *TINY]
    sizes.main([*argv, "--n-uav", "2"])
    first = _rows(tmp_path)
    capsys.readouterr()
    sizes.main([*argv, "--n-uav", "2", "3"])  # one more fleet size
    out = capsys.readouterr().out
    assert "1 of 2 cells already in" in out
    rows = _rows(tmp_path)
    assert len(rows) == 2
    assert rows[0] == first[0]  # the done cell is kept as it was, not rerun


def test_same_seed_same_cell(tmp_path):
    argv = ["--methods", "greedy", "--n-uav", "3", "--n-sn", "30", *TINY]
    sizes.main([*argv, "--out", str(tmp_path / "a")])
    sizes.main([*argv, "--out", str(tmp_path / "b")])
    a, b = _rows(tmp_path / "a")[0], _rows(tmp_path / "b")[0]
    assert a.pop("seconds") and b.pop("seconds")
    assert a == b


def test_fitted_order_on_synthetic_data():
    x = np.array([2, 3, 4, 6, 8])
    assert fit_order(x, 5.0 * x**1.5) == pytest.approx(1.5)
    u, s = np.meshgrid([2, 3, 4, 6, 8], [30, 60, 100, 200])
    b, c = fit_orders(u.ravel(), s.ravel(), 0.1 * u.ravel() ** 2 * s.ravel() ** 0.5)
    assert (b, c) == (pytest.approx(2.0), pytest.approx(0.5))
    b, c = fit_orders([2, 4, 8], [60, 60, 60], [1.0, 2.0, 4.0])  # one field: no n_sn order
    assert b == pytest.approx(1.0) and np.isnan(c)
    with pytest.raises(ValueError):
        fit_order([4, 4], [1.0, 2.0])


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--n-uav", "0"], "--n-uav"),
        (["--n-uav", "a"], "--n-uav"),
        (["--n-uav"], "--n-uav"),
        (["--n-uav", ""], "--n-uav"),
        (["--n-sn", "-3"], "--n-sn"),
        (["--episodes", "0"], "--episodes"),
        (["--planner", "16x30"], "--planner"),
        (["--methods"], "--methods"),
        (["--methods", "no_such_policy"], "--methods"),
        (["--override", "scenario.n_uav=3"], "--override"),
        (["--override", "episode_length=5"], "--override"),
        (["--override", "scenario.episode_length=0"], "--override"),
    ],
)
def test_bad_input_is_refused_naming_the_option(argv, option, capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        sizes.main([*argv, "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert option in capsys.readouterr().err
    assert not (tmp_path / "sizes.csv").exists()


def test_a_records_seeds_share_one_legend_entry():
    from marl_uav.experiments.research.size_figures import plot_sizes, seed_of

    assert seed_of("dagger_set_sizes_144k_seed2") == ("dagger_set_sizes_144k", 2)
    assert seed_of("greedy") == ("greedy", 0) and seed_of("x_seedling") == ("x_seedling", 0)
    cell = {"n_sn": 30, "area_size": 283.0, "beamforming": "coherent", "zero_shot": "False"}
    metrics = {"time_avg_aoi": 1.0, "time_avg_aoi_ci95": 0.1, "energy_kj": 30.0}
    rows = [
        {**cell, **metrics, "energy_kj_ci95": 0.1, "method": m, "n_uav": u}
        for m in ("a", "a_seed1", "b")
        for u in (2, 3)
    ]
    fig = plot_sizes(rows)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["a", "b"]
    lines = fig.axes[0].get_lines()
    colours = {line.get_color() for line in lines if line.get_alpha() in (None, 1.0)}
    faint = {line.get_color() for line in lines if line.get_alpha() == 0.45}
    assert faint and faint <= colours  # a_seed1 in a's colour
