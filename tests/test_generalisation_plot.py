"""The generalisation figure: seeds of a label are averaged, the table and the PNG follow."""

from __future__ import annotations

import json

import pytest
from PIL import Image

from marl_uav.results.generalisation_plot import collect, main, parse_entry, plot_generalisation


def _result(aoi_train: float, aoi_unseen: float, energy: float = 60.0) -> dict:
    metrics = lambda aoi: {"time_avg_aoi": aoi, "energy_kj": energy}  # noqa: E731
    return {"training_layout": metrics(aoi_train), "unseen_layouts": metrics(aoi_unseen)}


@pytest.fixture
def files(tmp_path):
    seeds = []
    for seed, (train, unseen) in enumerate([(3.0, 5.0), (4.0, 9.0)]):
        path = tmp_path / f"seed{seed}.json"
        path.write_text(json.dumps({"checkpoint": _result(train, unseen), "greedy": _result(4, 5)}))
        seeds.append(path)
    return seeds


def test_seeds_of_a_label_are_averaged_with_their_spread(files, tmp_path, capsys):
    out = tmp_path / "fig.png"
    entries = [f"SAC-TLA={files[0]}", f"SAC-TLA={files[1]}", f"greedy={files[0]}:greedy"]
    results = main([str(out), *entries, "--dpi", "40"])
    assert list(results) == ["SAC-TLA", "greedy"] and len(results["SAC-TLA"]) == 2
    table = capsys.readouterr().out
    # mean (3 + 4) / 2 on the training layout, (5 + 9) / 2 unseen; std over the two seeds
    assert "| SAC-TLA | 2 | 3.50 +- 0.71 | 7.00 +- 2.83 |" in table
    assert "| greedy | 1 | 4.00 | 5.00 |" in table
    with Image.open(out) as image:
        assert image.format == "PNG"
    fig = plot_generalisation(results)
    heights = sorted(round(p.get_height(), 6) for p in fig.axes[0].patches)
    assert heights == [3.5, 4.0, 5.0, 7.0]


def test_bad_entries_are_named(files):
    with pytest.raises(ValueError, match="LABEL=FILE"):
        parse_entry("no-label")
    with pytest.raises(KeyError, match="no method 'mppi'.*'checkpoint', 'greedy'"):
        collect([f"planner={files[0]}:mppi"])
