"""Start-up: what the command line and a training run import (``marl_uav.bench.startup``)."""

from __future__ import annotations

import pytest

import marl_uav.envs
from marl_uav.bench.startup import heavy_imports, main


def test_help_and_the_package_import_nothing_heavy(capsys):
    names = "import marl_uav,python -m marl_uav.train --help"
    results = main(["--repeats", "1", "--only", names])
    assert list(results) == names.split(",")
    for row in results.values():
        assert row["imports"] == [] and row["best_s"] > 0
    assert "python -m marl_uav.train --help" in capsys.readouterr().out
    with pytest.raises(ValueError, match="unknown --only"):
        main(["--only", "import nothing"])


def test_training_imports_neither_pettingzoo_nor_matplotlib():
    imported = heavy_imports("import marl_uav.training.trainer")
    assert {"torch", "torchrl"} <= set(imported)
    assert not {"pettingzoo", "gymnasium", "matplotlib"} & set(imported), imported
    # The PettingZoo env still comes with its package when asked for.
    assert "pettingzoo" in heavy_imports("from marl_uav.envs import parallel_env")


def test_the_envs_package_names_resolve_on_first_use():
    for name in marl_uav.envs.__all__:
        assert getattr(marl_uav.envs, name) is not None
    assert set(marl_uav.envs.__all__) <= set(dir(marl_uav.envs))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        marl_uav.envs.nope  # noqa: B018
