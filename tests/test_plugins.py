"""Algorithms from outside the package (``marl_uav.console.plugins``), and what a run says.

The example package ``examples/marl_uav_ensemble_sac`` (REDQ on TorchRL's ``REDQLoss``)
comes in through ``plugins=[...]`` and through an entry point, made visible without pip by a
``*.dist-info`` folder on a subprocess's path; it trains, resumes, evaluates and exports with
the plain commands. Bad plugins fail in one line; a run's record names its plugin, which is
never imported by itself. Every command-line run ends with one line, also in ``train.log``,
and a budget or warm-up that whole batches round is said as it will run.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import torch
from conftest import REPO

from marl_uav.checks import ConfigError
from marl_uav.console.plugins import ENTRY_POINT_GROUP, load_plugins, take_plugins
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.trainer import train

EXAMPLE = REPO / "examples" / "marl_uav_ensemble_sac"
PLUGIN = "marl_uav_ensemble_sac.redq"
TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4"]
# A small ensemble and few updates: these tests check wiring, not learning.
SMALL_REDQ = ["algorithm.num_qvalue_nets=3", "algorithm.batch_size=128", "algorithm.utd_ratio=0.05"]


@pytest.fixture
def example_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    load_plugins([PLUGIN])


def dist_info(site: Path, name: str, entry_points: dict[str, str]) -> None:
    """An installed distribution as importlib.metadata sees it, without pip."""
    folder = site / f"{name}-0.1.dist-info"
    folder.mkdir(parents=True)
    (folder / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    lines = [f"[{ENTRY_POINT_GROUP}]", *(f"{k} = {v}" for k, v in entry_points.items())]
    (folder / "entry_points.txt").write_text("\n".join(lines) + "\n")


def run_module(module: str, *args: str, path: list[Path] = (), timeout: int = 600):
    """``python -m module args`` with ``path`` on PYTHONPATH, stderr not a terminal."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *map(str, path)])
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


# --------------------------------------------------------------------------- bad input
def test_a_module_that_does_not_import_is_one_line_naming_it():
    with pytest.raises(ConfigError) as err:
        load_plugins(["no.such.module"])
    message = str(err.value)
    assert "plugins=[no.such.module]" in message and "ModuleNotFoundError" in message
    assert "\n" not in message


def test_a_taken_name_is_refused_naming_both_modules(tmp_path, monkeypatch):
    (tmp_path / "takes_sac.py").write_text(
        "from marl_uav.algorithms import register_algorithm\n"
        "from marl_uav.algorithms.sac import SACAlgorithm, SACConfig\n"
        "@register_algorithm('sac', SACConfig)\n"
        "class Other(SACAlgorithm): ...\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match="already registered by marl_uav.algorithms.sac") as err:
        load_plugins(["takes_sac"])
    assert "takes_sac" in str(err.value) and "\n" not in str(err.value)
    from marl_uav.algorithms import get_algorithm

    assert get_algorithm("sac").module == "marl_uav.algorithms.sac"  # the built-in one stays


def test_a_recorded_plugin_is_named_and_never_imported():
    config = {**compose_config(TINY), "algorithm": {"name": "nope"}}
    config["algorithm_plugin"] = "never_imported_pkg.nope"
    with pytest.raises(ConfigError, match=r"pass plugins=\[never_imported_pkg.nope\]"):
        validate_config(config)
    assert "never_imported_pkg" not in sys.modules


def test_argparse_tools_take_plugins_anywhere():
    assert take_plugins(["export", "plugins=[a.b,c]", "RUN", "--plugins", "d", "OUT"]) == (
        ["a.b", "c", "d"],
        ["export", "RUN", "OUT"],
    )


def test_a_failing_entry_point_is_one_line_and_the_others_still_work(tmp_path):
    site = tmp_path / "site"
    dist_info(site, "marl_uav_ensemble_sac", {"redq": PLUGIN})
    dist_info(site, "broken_plugin", {"broken": "no_such_plugin_module"})
    proc = run_module("marl_uav.train", "--help", path=[site, EXAMPLE])
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "broken = no_such_plugin_module" in lines[0], proc.stderr
    assert "ModuleNotFoundError" in lines[0]
    options = next(line for line in proc.stdout.splitlines() if line.startswith("  algorithm "))
    assert "redq" in options.replace(",", " ").split(), options  # in the option list


# --------------------------------------------------------------------------- in-process
def test_an_outside_algorithm_trains_resumes_evaluates_and_exports(example_on_path, tmp_path):
    """plugins= in-process; REDQLoss's lazily made target_entropy_buffer loads back."""
    from marl_uav.experiments.evaluate import run_evaluation
    from marl_uav.training.export import export_policy
    from marl_uav.training.factory import load_trained

    run = tmp_path / "run"
    cfg = compose_config([f"plugins=[{PLUGIN}]", "algorithm=redq", *TINY, *SMALL_REDQ])
    assert cfg.model.encoder == "mlp"  # the plugin's own yaml picks its model
    assert cfg.algorithm.gamma == 0.95 and cfg.algorithm.target_entropy is None  # SAC's
    train(cfg, run)
    assert f"algorithm_plugin: {PLUGIN}" in (run / "config.yaml").read_text()
    state = torch.load(run / "checkpoints" / "last.pt", weights_only=True)
    assert float(state["algorithm"]["loss"]["target_entropy_buffer"]) == -2.0  # -action_dim

    resumed = compose_config([*TINY, "resume=true", "trainer.total_frames=1000"])
    train(resumed, run, overrides=["resume=true", "trainer.total_frames=1000"])
    assert torch.load(run / "checkpoints" / "last.pt", weights_only=True)["frames"] == 1000

    algo, _ = load_trained(run)
    assert float(algo.loss.target_entropy) == -2.0
    options = ["episodes=2", "gif=false", "device=cpu", f"checkpoint={run}"]
    result = run_evaluation(compose_config(options, config_name="evaluate"), tmp_path / "eval")
    assert result["algorithm"] == "redq" and result["frames"] == 1000
    export = export_policy(run, tmp_path / "redq.pt", check_episodes=2)
    assert export["config"]["algorithm_plugin"] == PLUGIN


def test_the_budget_and_warm_up_are_said_as_they_run_and_the_run_ends_with_a_line(tmp_path, caplog):
    overrides = [*TINY, "algorithm=sac", "+model=mlp", "algorithm.utd_ratio=0.05"]
    overrides += ["trainer.total_frames=300", "trainer.init_random_frames=1000"]
    with warnings.catch_warnings(record=True) as caught, caplog.at_level(logging.INFO):
        warnings.simplefilter("always")
        train(compose_config(overrides), tmp_path)
    said = [r.getMessage() for r in caplog.records if r.name == "marl_uav.training.trainer"]
    assert any("trainer.total_frames=300" in s and "will reach 400 frames" in s for s in said)
    warm_up = [s for s in said if s.startswith("warm-up")]
    assert warm_up and "the first 400 frames are random" in warm_up[0], said
    assert "whole run" in warm_up[0]
    assert said[-1].startswith("done: 400 frames in ") and str(tmp_path) in said[-1]
    assert "AoI" in said[-1] and "kJ" in said[-1] and "return" in said[-1]
    assert not [w for w in caught if "frames" in str(w.message) and "divisible" in str(w.message)]
    assert not [w for w in caught if "init_random_frames" in str(w.message)]


# --------------------------------------------------------------------------- command lines
def test_every_command_line_run_ends_with_one_line_also_in_its_log(tmp_path):
    run = tmp_path / "run"
    proc = run_module("marl_uav.train", "algorithm=greedy", *TINY, f"hydra.run.dir={run}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    last = proc.stdout.strip().splitlines()[-1]
    assert "done: 0 frames in" in last and f"run directory {run}" in last and "AoI" in last
    assert last.split("] - ", 1)[1] in (run / "train.log").read_text()
    evaluation = tmp_path / "eval"
    args = ["algorithm=greedy", "scenario=small", "episodes=2", "gif=false", "device=cpu"]
    proc = run_module("marl_uav.evaluate", *args, f"hydra.run.dir={evaluation}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    last = proc.stdout.strip().splitlines()[-1]
    assert "done: greedy (0 frames), 2 episodes at n_uav=2, n_sn=12 in" in last, last
    assert f"run directory {evaluation}" in last
    assert "AoI" in last and "kJ" in last and "return" in last
    assert last.split("] - ", 1)[1] in (evaluation / "evaluate.log").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("mechanism", ["plugins", "entry_point"])
def test_the_example_package_runs_with_the_plain_commands(tmp_path, mechanism):
    """2,000 frames, a resume, an evaluation and an export: the guide's commands as typed."""
    path, plugins = [EXAMPLE], [f"plugins=[{PLUGIN}]"]
    if mechanism == "entry_point":
        dist_info(tmp_path / "site", "marl_uav_ensemble_sac", {"redq": PLUGIN})
        path, plugins = [tmp_path / "site", EXAMPLE], []
    run = tmp_path / "run"
    args = [*plugins, "algorithm=redq", *TINY, *SMALL_REDQ, "trainer.total_frames=2000"]
    proc = run_module("marl_uav.train", *args, f"hydra.run.dir={run}", path=path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "done: 2,000 frames" in proc.stdout.strip().splitlines()[-1]
    again = ["resume=true", f"hydra.run.dir={run}", "trainer.total_frames=2400", *plugins]
    proc = run_module("marl_uav.train", *again, path=path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "done: 2,400 frames" in proc.stdout.strip().splitlines()[-1]
    evaluation = tmp_path / "eval"
    args = [f"checkpoint={run}", "episodes=2", "gif=false", f"hydra.run.dir={evaluation}"]
    proc = run_module("marl_uav.evaluate", *args, *plugins, path=path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert json.loads((evaluation / "evaluation.json").read_text())["frames"] == 2400
    export = ["export", str(run), str(tmp_path / "redq.pt"), *plugins]
    proc = run_module("marl_uav.training.checkpoint", *export, path=path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    if mechanism == "plugins":  # without it: one line naming the module to pass
        proc = run_module("marl_uav.evaluate", *args, path=path)
        assert proc.returncode == 1
        assert proc.stderr.strip().splitlines() == [
            line for line in proc.stderr.splitlines() if f"plugins=[{PLUGIN}]" in line
        ]
