"""Defects found by probing the entry points, each pinned by a test.

Two processes on one run directory, an empty or cut-off checkpoint in every entry point, a
seed numpy cannot take, and an action array of objects.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from marl_uav.checks import ConfigError
from marl_uav.envs import parallel_env
from marl_uav.experiments.evaluate import run_evaluation
from marl_uav.training.checkpoint import CorruptCheckpointError, load_checkpoint
from marl_uav.training.config import compose_config
from marl_uav.training.export import main
from marl_uav.training.factory import load_trained
from marl_uav.training.rundir import LOCK_FILE, RunDirLockedError, lock_run_dir
from marl_uav.training.trainer import train

TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4"]


@pytest.fixture
def broken(tmp_path: Path) -> dict[str, Path]:
    """An empty checkpoint and one cut off half way (a real torch zip, truncated)."""
    import torch

    empty = tmp_path / "empty" / "checkpoints" / "last.pt"
    empty.parent.mkdir(parents=True)
    empty.touch()
    whole = tmp_path / "whole.pt"
    torch.save({"frames": 3, "weights": torch.zeros(1000)}, whole)
    cut = tmp_path / "cut.pt"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    return {"empty": empty, "cut": cut}


def test_empty_and_truncated_checkpoints_name_the_file(broken):
    with pytest.raises(CorruptCheckpointError, match=r"empty\.?.* is empty \(0 bytes\)") as err:
        load_checkpoint(broken["empty"].parent.parent)  # a run directory
    assert str(broken["empty"]) in str(err.value)
    with pytest.raises(CorruptCheckpointError, match="corrupt or truncated") as err:
        load_checkpoint(broken["cut"])
    assert str(broken["cut"]) in str(err.value)
    with pytest.raises(CorruptCheckpointError, match="corrupt or truncated"):
        load_trained(broken["cut"])


@pytest.mark.parametrize("kind", ["empty", "cut"])
def test_train_and_evaluate_report_a_broken_checkpoint_by_name(broken, kind, tmp_path):
    path = broken[kind]
    with pytest.raises(CorruptCheckpointError, match="empty|corrupt") as err:
        train(compose_config([*TINY, f"checkpoint={path}"]), tmp_path / "run")
    assert str(path) in str(err.value)
    overrides = [f"checkpoint={path}", "gif=false", "device=cpu"]
    # (the evaluate app may wrap it in its own ValueError, the message kept)
    with pytest.raises(ValueError, match="empty|corrupt") as err:
        run_evaluation(compose_config(overrides, "evaluate"), tmp_path / "eval", overrides)
    assert str(path) in str(err.value)


def test_convert_prints_one_line_for_a_broken_checkpoint(broken):
    with pytest.raises(SystemExit) as exit_:
        main(["convert", str(broken["empty"])])
    message = str(exit_.value.code)
    assert message.startswith("error: ") and "is empty" in message and "\n" not in message


def test_bench_prints_one_line_for_a_broken_checkpoint(broken):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "marl_uav.experiments.research.generalisation",
            "--checkpoint",
            str(broken["cut"]),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.startswith("error")]
    assert lines and "corrupt or truncated" in lines[0] and str(broken["cut"]) in lines[0]
    assert "Traceback" not in result.stderr


def test_a_second_process_on_a_run_directory_is_refused(tmp_path):
    """Another process holds the run directory: ``resume=true`` stops before writing."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from pathlib import Path; "
            "from marl_uav.training.rundir import lock_run_dir\n"
            f"with lock_run_dir(Path({str(run_dir)!r})):\n"
            "    print('locked', flush=True); sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"  # waits on the holder, no sleep
        cfg = compose_config([*TINY, "resume=true"])
        with pytest.raises(RunDirLockedError, match=f"another process is training in {run_dir}"):
            train(cfg, run_dir, overrides=["resume=true"], start_if_missing=True)
        assert sorted(p.name for p in run_dir.iterdir()) == [LOCK_FILE]  # nothing written
    finally:
        holder.communicate("", timeout=60)
    with lock_run_dir(run_dir):  # released when the holder ended
        pass


def test_the_lock_is_held_while_training_and_released_after(tmp_path, monkeypatch):
    import marl_uav.training.trainer as trainer

    # Held by another holder: train is refused and writes nothing.
    with lock_run_dir(tmp_path), pytest.raises(RunDirLockedError):
        train(compose_config(TINY), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()
    # Held by train itself while it trains: a second holder is refused mid-run.
    seen = []
    original = trainer._finish

    def finish(*args, **kwargs):
        try:
            with lock_run_dir(tmp_path):
                seen.append("free")
        except RunDirLockedError:
            seen.append("held")
        return original(*args, **kwargs)

    monkeypatch.setattr(trainer, "_finish", finish)
    train(compose_config([*TINY, "trainer.total_frames=200"]), tmp_path)
    assert seen == ["held"] and (tmp_path / "evaluation.json").exists()
    # Released after a finished run and after a failed one: the next holder gets it.
    with lock_run_dir(tmp_path):
        pass
    with pytest.raises(ConfigError, match="trainer.total_frames"):
        train(compose_config([*TINY, "trainer.total_frames=0"]), tmp_path / "failed")
    with lock_run_dir(tmp_path / "failed"):
        pass


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A finished 400-frame SAC-TLA run (the saved config that resumes are compared with)."""
    run_dir = tmp_path_factory.mktemp("finished")
    train(compose_config([*TINY, "trainer.total_frames=400"]), run_dir)
    return run_dir


def mtimes(run_dir: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in run_dir.rglob("*") if p.is_file()}


def resume(run_dir: Path, *overrides: str) -> dict:
    """``train`` as the app calls it for ``resume=true OVERRIDES`` (a finished budget)."""
    given = ["resume=true", *overrides]
    return train(compose_config([*TINY, *given]), run_dir, overrides=given)


def test_resuming_a_finished_run_says_so_and_how_to_continue(finished_run, capsys):
    before = mtimes(finished_run)
    result = resume(finished_run)
    assert result == json.loads((finished_run / "evaluation.json").read_text())
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [
        f"[train] the run in {finished_run} is finished at 400 frames (trainer.total_frames=400, "
        "evaluation.json written): nothing to do; to continue it, raise the budget: "
        "resume=true trainer.total_frames=800"
    ]
    assert mtimes(finished_run) == before


@pytest.mark.parametrize(
    ("overrides", "refused"),
    [
        (["algorithm=td3"], "algorithm=td3 (algorithm.name: saved 'sac_tla', given 'td3'"),
        (["seed=3", "trainer.total_frames=800"], "seed=3 (seed: saved 0, given 3)"),
        (["algorithm.lr=0.01"], "algorithm.lr=0.01 (algorithm.lr: saved 0.0003, given 0.01)"),
        # a group of the _global_ package: the keys its yaml sets
        (
            ["+experiment/ablation=no_window"],
            "+experiment/ablation=no_window (model.window: saved 8, given 1)",
        ),
        # tiny's 800 frames, not given as trainer.total_frames: refused, not ignored
        (["trainer=tiny"], "trainer=tiny (trainer.total_frames: saved 400, given 800)"),
    ],
)
def test_resume_refuses_keys_that_differ_from_the_saved_config(finished_run, overrides, refused):
    before = mtimes(finished_run)
    with pytest.raises(ConfigError) as error:
        resume(finished_run, *overrides)
    message = str(error.value)
    assert message.startswith("resume=true continues the run with its saved config")
    assert refused in message and "only trainer.total_frames, " in message
    assert mtimes(finished_run) == before  # refused before anything is written


def test_resume_accepts_a_sweeps_grid_keys_given_again(finished_run):
    """A multirun's ``resume=true`` passes its grid and common keys again, equal to the saved."""
    before = mtimes(finished_run)
    again = [*TINY, "algorithm=sac_tla", "seed=0", "trainer.total_frames=400", "device=cpu"]
    assert resume(finished_run, *again) == json.loads(
        (finished_run / "evaluation.json").read_text()
    )
    assert mtimes(finished_run) == before


def test_a_scenario_too_large_for_memory_is_refused_before_any_file(tmp_path):
    from marl_uav.training.config import check_run_memory, validate_config

    with pytest.raises(ConfigError) as error:
        train(compose_config([*TINY, "scenario.n_uav=1000000"]), tmp_path)
    message = str(error.value)
    assert message.startswith("scenario.n_uav=1000000, scenario.n_sn=12 and env.num_envs=4 need ")
    assert re.search(r"need at least [\d,.]+ GiB .* but [\d,.]+ GiB is free on cpu", message)
    assert not (tmp_path / "config.yaml").exists() and not (tmp_path / "git.json").exists()
    overrides = ["algorithm=greedy", "scenario.n_uav=1000000", "gif=false", "device=cpu"]
    with pytest.raises(ConfigError, match=r"and episodes=10 need at least"):
        run_evaluation(compose_config(overrides, "evaluate"), tmp_path / "eval", overrides)
    # What works today passes: the large preset (8 UAVs x 200 SNs) on 4,096 environments.
    check_run_memory(validate_config(compose_config(["scenario=large", "env.num_envs=4096"])))


def test_the_memory_estimate_is_compared_with_the_free_memory(monkeypatch):
    """Above the threshold, the estimate (a lower bound) against what the device has free."""
    from marl_uav.core.config import make_scenario
    from marl_uav.core.simulator import simulator_bytes
    from marl_uav.training import config

    scenario = make_scenario("paper", n_uav=64, n_sn=200)
    needed = simulator_bytes(scenario, 4096)
    assert needed > config.CHECKED_BYTES
    # (B, U, 2U + 3N) observations twice and the (B, U, U, 2) ordered positions, in float32
    assert needed >= 4 * 4096 * (2 * 64 * (2 * 64 + 600) + 2 * 64 * 64)
    monkeypatch.setattr(config, "available_memory", lambda device: needed + 1)
    config.check_memory(scenario, {"env.num_envs": 4096}, "cpu")
    monkeypatch.setattr(config, "available_memory", lambda device: needed - 1)
    with pytest.raises(ConfigError, match=r"env.num_envs=4096 need at least 1\.5 GiB"):
        config.check_memory(scenario, {"env.num_envs": 4096}, "cpu")


@pytest.mark.parametrize("seed", [-1, 2**32])
def test_a_bad_seed_fails_before_any_run_file_is_written(seed, tmp_path):
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 4294967295\]"):
        train(compose_config([*TINY, f"seed={seed}"]), tmp_path)
    assert not (tmp_path / "config.yaml").exists()
    assert not (tmp_path / "git.json").exists()
    assert not (tmp_path / "metrics.csv").exists()


def test_an_object_action_array_names_the_agent():
    env = parallel_env("small")
    env.reset(seed=0)
    actions = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
    actions["uav_1"] = np.array([0.5, "left"], dtype=object)
    with pytest.raises(TypeError, match=r"action of uav_1 must be real numbers, got dtype object"):
        env.step(actions)
    actions["uav_1"] = np.array([0.5, 0.1], dtype=np.float64)  # plain floats still step
    env.step(actions)
