"""Checkpoints load with ``weights_only=True``: RNG round trip, pickled code refused, old files
converted once by ``python -m marl_uav.training.checkpoint convert``."""

from __future__ import annotations

import os
import pickle
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import REPO

from marl_uav.training.checkpoint import (
    CHECKPOINT_DIR,
    LAST,
    CorruptCheckpointError,
    UnsafeCheckpointError,
    atomic_torch_save,
    convert_checkpoint,
    load_checkpoint,
    rng_state,
    set_rng_state,
)
from marl_uav.training.export import main


class CreatesMarker:
    """Unpickling this calls ``open(marker, "w")``: stands for any code a pickle can run."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return open, (str(self.marker), "w")


def draws() -> tuple[list[float], list[float], list[float]]:
    return (
        torch.rand(3).tolist(),
        np.random.random(3).tolist(),  # noqa: NPY002  the global RNG is what is checkpointed
        [random.random() for _ in range(3)],
    )


def scramble() -> None:
    torch.manual_seed(99)
    np.random.seed(99)  # noqa: NPY002
    random.seed(99)


def old_checkpoint() -> tuple[dict, tuple]:
    """A checkpoint as marl_uav wrote it before safe loading, and the draws that follow it."""
    torch.manual_seed(0)
    np.random.seed(0)  # noqa: NPY002
    random.seed(0)
    np.random.standard_normal()  # noqa: NPY002  a cached Gaussian is part of the state too
    rng = {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),  # noqa: NPY002
        "python": random.getstate(),
        "cuda": None,
    }
    after = draws()
    checkpoint = {
        "algorithm": {"weight": torch.arange(4.0), "updates": 3},
        "frames": 400,
        "rng": rng,
        "config": {"seed": 0, "scenario": {"name": "small"}},
        "last_eval": {"time_avg_aoi": np.float64(2.5)},
    }
    return checkpoint, after


def test_rng_state_round_trips_through_a_safe_checkpoint(tmp_path):
    state = rng_state()
    expected = draws()
    path = tmp_path / "rng.pt"
    atomic_torch_save({"rng": state}, path)
    assert torch.serialization.get_unsafe_globals_in_checkpoint(path) == []
    scramble()
    set_rng_state(load_checkpoint(path)["rng"])
    assert draws() == expected


@pytest.mark.parametrize("writer", ["torch.save", "pickle.dump"])
def test_checkpoint_with_pickled_code_is_refused_and_the_code_never_runs(tmp_path, writer):
    marker = tmp_path / "marker"
    path = tmp_path / "run" / CHECKPOINT_DIR / LAST
    path.parent.mkdir(parents=True)
    payload = {"frames": 1, "config": {}, "evil": CreatesMarker(marker)}
    if writer == "torch.save":
        torch.save(payload, path)
    else:
        with open(path, "wb") as f:
            pickle.dump(payload, f, protocol=2)
    with pytest.raises(UnsafeCheckpointError, match="convert"):
        load_checkpoint(tmp_path / "run")  # a run directory, as the trainer and evaluate pass
    # The conversion allows numpy arrays only, so it refuses the same file.
    with pytest.raises(UnsafeCheckpointError, match="--unsafe"):
        convert_checkpoint(path)
    assert not marker.exists()


def test_old_checkpoint_is_refused_with_the_convert_command(tmp_path):
    path = tmp_path / LAST
    torch.save(old_checkpoint()[0], path)
    with pytest.raises(UnsafeCheckpointError) as refused:
        load_checkpoint(path)
    assert f"python -m marl_uav.training.checkpoint convert {path}" in str(refused.value)


def test_convert_rewrites_an_old_checkpoint_that_then_resumes_the_same_rng(tmp_path):
    checkpoint, after = old_checkpoint()
    path = tmp_path / LAST
    torch.save(checkpoint, path)
    main(["convert", str(path)])
    assert torch.serialization.get_unsafe_globals_in_checkpoint(path) == []
    converted = load_checkpoint(path)
    assert converted["frames"] == 400 and converted["config"] == checkpoint["config"]
    assert torch.equal(converted["algorithm"]["weight"], torch.arange(4.0))
    value = converted["last_eval"]["time_avg_aoi"]
    assert value == 2.5 and type(value) is float
    scramble()
    set_rng_state(converted["rng"])
    assert draws() == after
    # Idempotent: an already safe file is left as it is.
    before = path.stat().st_mtime_ns
    assert convert_checkpoint(path) == path and path.stat().st_mtime_ns == before


def test_convert_command_line_writes_to_output(tmp_path):
    path, output = tmp_path / "old.pt", tmp_path / "new.pt"
    torch.save(old_checkpoint()[0], path)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "marl_uav.training.checkpoint", "convert", str(path)]
    proc = subprocess.run(
        [*cmd, "--output", str(output)], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "loads with weights_only=True" in proc.stdout
    assert load_checkpoint(output)["frames"] == 400
    with pytest.raises(UnsafeCheckpointError):
        load_checkpoint(path)  # the original is untouched


def test_unsafe_conversion_never_writes_a_file_that_would_be_refused(tmp_path):
    from fractions import Fraction  # any class outside the allowlist that survives conversion

    path = tmp_path / LAST
    torch.save({"frames": 1, "last_eval": {"aoi": Fraction(1, 3)}}, path)
    before = path.read_bytes()
    with pytest.raises(UnsafeCheckpointError, match="left as it is"):
        convert_checkpoint(path, unsafe=True)
    assert path.read_bytes() == before
    old = tmp_path / "old.pt"
    torch.save(old_checkpoint()[0], old)
    assert load_checkpoint(convert_checkpoint(old, unsafe=True))["frames"] == 400


@pytest.mark.parametrize("key", ["checkpoint", "policy"])
def test_evaluate_refuses_pickled_code_in_one_line_naming_the_file(tmp_path, key):
    marker = tmp_path / "marker"
    path = tmp_path / "shared.pt"
    torch.save({"frames": 1, "config": {}, "evil": CreatesMarker(marker)}, path)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    env.pop("HYDRA_FULL_ERROR", None)
    cmd = [sys.executable, "-m", "marl_uav.evaluate", f"{key}={path}", "gif=false"]
    proc = subprocess.run(
        [*cmd, f"hydra.run.dir={tmp_path / 'eval'}"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr[-3000:]
    assert lines[0].startswith("marl_uav.evaluate: error: ")
    assert str(path) in lines[0] and "io.open" in lines[0] and "could run code" in lines[0]
    assert not marker.exists() and not (tmp_path / "eval" / "evaluation.json").exists()


def test_random_bytes_are_not_a_checkpoint_and_not_told_to_convert(tmp_path):
    """Three kinds of unreadable file, each told what it is: not a torch file, a torch file
    cut off, an old checkpoint that ``convert`` fixes."""
    import zipfile

    noise = tmp_path / "noise.pt"
    noise.write_bytes(bytes(range(7, 256)) * 20)  # no zip, no pickle (0x07 is no opcode)
    archive = tmp_path / "notes.pt"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("notes/readme.txt", "a zip, but not torch's")
    for path, kind in [
        (noise, "neither a zip archive nor a pickle"),
        (archive, "a zip archive without data.pkl"),
    ]:
        for load in (load_checkpoint, convert_checkpoint):
            with pytest.raises(CorruptCheckpointError) as refused:
                load(path)
            message = str(refused.value)
            assert f"{path} is not a torch file ({kind}" in message
            assert "convert" not in message and "older" not in message
        with pytest.raises(SystemExit) as exit_:
            main(["convert", str(path)])
        assert "is not a torch file" in str(exit_.value.code)
    whole = tmp_path / "whole.pt"
    torch.save({"frames": 3, "weights": torch.zeros(1000)}, whole)
    cut = tmp_path / "cut.pt"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    with pytest.raises(CorruptCheckpointError, match=f"checkpoint {cut} is corrupt or truncated"):
        convert_checkpoint(cut)
    old = tmp_path / "old.pt"
    torch.save(old_checkpoint()[0], old)
    with pytest.raises(UnsafeCheckpointError, match=r"saved by an older marl_uav \(it holds numpy"):
        load_checkpoint(old)
    assert load_checkpoint(convert_checkpoint(old))["frames"] == 400


def test_a_plain_pickle_with_code_is_refused_naming_what_it_calls(tmp_path):
    """``pickle.dump`` (protocol 5: the name on the stack) and torch's legacy format."""
    marker = tmp_path / "marker"
    for name, save in [
        ("plain.pt", lambda obj, f: pickle.dump(obj, f)),
        ("legacy.pt", lambda obj, f: torch.save(obj, f, _use_new_zipfile_serialization=False)),
    ]:
        path = tmp_path / name
        with open(path, "wb") as f:
            save({"frames": 1, "evil": CreatesMarker(marker)}, f)
        with pytest.raises(
            UnsafeCheckpointError,
            match=f"checkpoint {path} was not loaded: it holds io.open besides",
        ):
            load_checkpoint(path)
    assert not marker.exists()
