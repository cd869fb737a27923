"""The command line before Hydra runs (``marl_uav.console.cli``): the curated ``--help``, a mistyped
group option with its suggestion, and input errors as one line without a traceback."""

from __future__ import annotations

import os
import re
import string
import subprocess
import sys

import pytest
import yaml
from conftest import REPO
from omegaconf import OmegaConf

from marl_uav.checks import ConfigError
from marl_uav.console.cli import (
    check_group_overrides,
    handle_command_line,
    one_line_errors,
    render_help,
    user_options,
)

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
ENV.pop("HYDRA_FULL_ERROR", None)


def run_module(module: str, *args: str, env: dict[str, str] | None = None):
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=REPO,
        env=env or ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_help_is_the_curated_page_without_importing_torch():
    code = (
        "import sys; sys.argv = ['marl_uav.train', '--help']; import marl_uav.train as t; "
        "t.main(); assert 'torch' not in sys.modules, 'torch imported'"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    page = proc.stdout
    for group in ("algorithm", "scenario", "model", "budget", "experiment", "logger"):
        assert re.search(rf"^  {group} +\w", page, re.M), group
    assert "sac_tla" in page and "trainer.total_frames=" in page and "docs/guide.md" in page
    assert "_schema" not in page and "base_" not in page


APPS = [("train", "config"), ("evaluate", "evaluate")]


@pytest.mark.parametrize(("app", "config_name"), APPS)
def test_hydra_renders_the_same_page(app, config_name):
    """The template is what Hydra's own --help renders (the app's config picks it)."""
    import marl_uav.evaluate  # noqa: F401  registers the evaluate schema
    from marl_uav.training.config import compose_config

    cfg = compose_config(config_name=config_name, return_hydra_config=True)
    hydras = string.Template(cfg.hydra.help.template).substitute()
    assert hydras == render_help(app)
    assert "docs/guide.md" in hydras and "_schema" not in hydras


@pytest.mark.parametrize(("app", "config_name"), APPS)
def test_help_shows_the_configs_defaults(app, config_name):
    import marl_uav.evaluate  # noqa: F401
    from marl_uav.training.config import compose_config

    cfg = compose_config(config_name=config_name)
    section = render_help(app).split("Common keys")[1].split("Examples")[0]
    shown = re.findall(r"^  ([a-z_.]+)=(\S+)", section, re.M)
    assert len(shown) >= 6
    for key, value in shown:
        expected = OmegaConf.select(cfg, key, throw_on_missing=True)
        if OmegaConf.is_config(expected):  # plugins=[]
            expected = OmegaConf.to_container(expected)
        assert value == yaml.safe_dump(expected).removesuffix("\n...\n").strip(), key


def test_options_hide_the_schemas():
    from marl_uav.training.config import register_configs

    register_configs()  # the ConfigStore now holds sac_tla_schema, base_model, ...
    assert "sac_tla" in user_options("algorithm")
    assert not [o for o in user_options("algorithm") if o.endswith("_schema")]
    assert {"mlp", "mlp_ln", "tla"} <= set(user_options("model"))
    assert "base_model" not in user_options("model")
    assert "none" in user_options("experiment/ablation")


@pytest.mark.parametrize(
    ("overrides", "suggestion"),
    [
        (["algorithm=sac_tl"], "algorithm=sac_tla"),
        (["seed=1", "scenario=papr"], "scenario=paper"),
        (["algorithm=sac,tqcc"], "algorithm=tqc"),  # a sweep, option by option
        (["+model=tlaa"], "model=tla"),
    ],
)
def test_an_unknown_option_suggests_the_closest(overrides, suggestion):
    with pytest.raises(ConfigError, match=f"did you mean {suggestion}") as err:
        check_group_overrides(overrides)
    assert "_schema" not in str(err.value) and "\n" not in str(err.value)


def test_known_options_and_plain_keys_pass():
    check_group_overrides(["algorithm=sac,sac_tla", "scenario=small", "trainer.total_frames=9"])
    check_group_overrides(["experiment/ablation=no_window", "budget=null", "~logger"])
    # Options from another config folder are Hydra's to check.
    check_group_overrides(["hydra.searchpath=[file:///x]", "algorithm=ddpg_mlp"])


def test_unknown_option_on_the_command_line_is_one_line(capsys):
    proc = run_module("marl_uav.train", "algorithm=sac_tl")
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "did you mean algorithm=sac_tla?" in lines[0] and "Traceback" not in proc.stderr
    assert "sac_tla_schema" not in lines[0]
    with pytest.raises(SystemExit):
        handle_command_line("evaluate", ["algorithm=gredy"])
    assert "did you mean algorithm=greedy?" in capsys.readouterr().err


def test_a_bad_value_is_one_line_without_a_traceback(tmp_path):
    proc = run_module("marl_uav.train", "scenario.n_uav=0", f"hydra.run.dir={tmp_path}")
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error" in line.lower()]
    assert errors == ["marl_uav.train: error: scenario.n_uav must be an integer >= 1, got 0"]
    assert not (tmp_path / "metrics.csv").exists()


def test_a_bad_evaluate_option_is_one_line(tmp_path):
    proc = run_module(
        "marl_uav.evaluate", "algorithm=greedy", "episodes=0", f"hydra.run.dir={tmp_path}"
    )
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error" in line.lower()]
    assert errors == ["marl_uav.evaluate: error: episodes must be an integer >= 1, got 0"]


def test_one_line_errors_and_hydra_full_error(capsys, monkeypatch):
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    with pytest.raises(SystemExit) as exit_, one_line_errors("evaluate"):
        raise ConfigError("episodes must be an integer >= 1,\n got 0")
    assert exit_.value.code == 1
    assert capsys.readouterr().err == (
        "marl_uav.evaluate: error: episodes must be an integer >= 1, got 0\n"
    )
    with pytest.raises(SystemExit), one_line_errors("train"):
        raise FileNotFoundError("resume=true but RUN/checkpoints/last.pt does not exist")
    with pytest.raises(RuntimeError), one_line_errors("train"):  # a bug keeps its traceback
        raise RuntimeError("not an input error")
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    with pytest.raises(ConfigError), one_line_errors("train"):
        raise ConfigError("shown with its traceback")
