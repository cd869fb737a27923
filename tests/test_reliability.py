"""Defects found by probing the entry points, each pinned by a test.

Two processes on one run directory, an empty or cut-off checkpoint in every entry point, a
seed numpy cannot take, and an action array of objects.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from marl_uav.envs import parallel_env
from marl_uav.experiments.evaluate import run_evaluation
from marl_uav.training.checkpoint import (
    LOCK_FILE,
    CorruptCheckpointError,
    RunDirLockedError,
    load_checkpoint,
    load_trained,
    lock_run_dir,
    main,
)
from marl_uav.training.config import compose_config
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
            "marl_uav.bench.generalisation",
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
            "from marl_uav.training.checkpoint import lock_run_dir\n"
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


def test_the_lock_is_held_while_training_and_released_after(tmp_path):
    with lock_run_dir(tmp_path), pytest.raises(RunDirLockedError):
        train(compose_config(TINY), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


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
