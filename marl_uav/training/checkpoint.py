"""Atomic checkpoints that load safely, and a ``metrics.csv`` that survives a crash without
duplicated rows.

A checkpoint holds only tensors and plain containers (dicts, lists, tuples, ints, floats, str,
bool, None), so ``load_checkpoint`` reads it with ``torch.load(weights_only=True)``: opening a
checkpoint someone shared cannot run code hidden in its pickle. A checkpoint saved before that
(numpy arrays in its RNG state) is refused with the command that converts it once:

    python -m marl_uav.training.checkpoint convert outputs/<date>/<time>/checkpoints/last.pt
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import pickle
import random
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

CHECKPOINT_DIR = "checkpoints"
LAST = "last.pt"
CONVERT_COMMAND = "python -m marl_uav.training.checkpoint convert"


class UnsafeCheckpointError(pickle.UnpicklingError):
    """A checkpoint holds objects that ``torch.load(weights_only=True)`` does not rebuild."""


def atomic_torch_save(obj: Any, path: Path) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``.

    A crash (even SIGKILL) leaves either the old file or the new one, never half a file.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def plain_rng_state(state: dict[str, Any]) -> dict[str, Any]:
    """RNG states as tensors and plain containers, from ours or the raw ``getstate()`` values.

    Raw values (numpy's ``get_state()`` tuple holds an ndarray) are what checkpoints saved
    before safe loading carry, so ``convert`` and ``rng_state`` share this one conversion.
    """
    numpy_state, python_state = state["numpy"], state["python"]
    if not isinstance(numpy_state, dict):
        name, key, pos, has_gauss, gauss = numpy_state
        numpy_state = {
            "bit_generator": str(name),
            "key": torch.from_numpy(np.asarray(key, dtype=np.int64)),
            "pos": int(pos), "has_gauss": int(has_gauss), "gauss": float(gauss),
        }  # fmt: skip
    if not isinstance(python_state, dict):
        version, internal, gauss_next = python_state
        python_state = {"version": version, "internal": list(internal), "gauss_next": gauss_next}
    cuda = state.get("cuda")
    return {
        "torch": state["torch"],
        "numpy": numpy_state,
        "python": python_state,
        "cuda": None if cuda is None else list(cuda),
    }


def rng_state() -> dict[str, Any]:
    """The global torch, numpy, python ``random`` and CUDA RNG states, safe to checkpoint."""
    return plain_rng_state(
        {
            "torch": torch.get_rng_state(),
            "numpy": np.random.get_state(),  # noqa: NPY002  the global RNG is what needs saving
            "python": random.getstate(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        }
    )


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what ``rng_state`` returned (raw ``getstate()`` values are accepted too)."""
    state = plain_rng_state(state)
    numpy_state, python_state = state["numpy"], state["python"]
    torch.set_rng_state(state["torch"])
    np.random.set_state(  # noqa: NPY002
        (
            numpy_state["bit_generator"],
            np.asarray(numpy_state["key"], dtype=np.int64).astype(np.uint32),
            numpy_state["pos"],
            numpy_state["has_gauss"],
            numpy_state["gauss"],
        )
    )
    random.setstate(
        (python_state["version"], tuple(python_state["internal"]), python_state["gauss_next"])
    )
    if state["cuda"] is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def find_checkpoint(run_dir: Path) -> Path | None:
    path = run_dir / CHECKPOINT_DIR / LAST
    return path if path.exists() else None


def _checkpoint_path(path: str | Path) -> Path:
    """``path`` itself, or a run directory's ``checkpoints/last.pt``."""
    path = Path(path)
    if path.is_dir():
        found = find_checkpoint(path)
        if found is None:
            raise FileNotFoundError(f"no checkpoint in {path / CHECKPOINT_DIR}")
        path = found
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint file or a run directory's last one, on the CPU, running no pickled code.

    Raises:
        FileNotFoundError: no such file, or no checkpoint in the run directory.
        UnsafeCheckpointError: the file holds other objects than tensors and plain
            containers (an old checkpoint, or a tampered one); the message says how to convert.
    """
    path = _checkpoint_path(path)
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        raise UnsafeCheckpointError(
            f"{path} holds objects other than tensors and plain containers, so it was not "
            "loaded: unpickling them could run arbitrary code. A checkpoint saved by an older "
            "marl_uav (numpy arrays in its RNG state) can be converted once with\n"
            f"    {CONVERT_COMMAND} {path}\n"
            "which allows numpy arrays besides tensors and nothing else."
        ) from error


def _numpy_globals() -> list[Callable | tuple[Callable, str]]:
    """What unpickling numpy arrays and scalars calls, under numpy 2's and numpy 1's names."""
    multiarray = np._core.multiarray if hasattr(np, "_core") else np.core.multiarray
    # A dtype's class rebuilds its state (byte order, ...): allow one class per type code.
    dtypes = {type(np.dtype(code)) for code in np.typecodes["All"]}
    allowed: list[Callable | tuple[Callable, str]] = [np.ndarray, np.dtype, *dtypes]
    for module in ("numpy._core.multiarray", "numpy.core.multiarray"):
        allowed += [
            (multiarray._reconstruct, f"{module}._reconstruct"),
            (multiarray.scalar, f"{module}.scalar"),
        ]
    return allowed


def _without_numpy(obj: Any) -> Any:
    """Arrays as tensors and numpy scalars as Python numbers, through dicts, lists and tuples."""
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(obj.copy())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return type(obj)((k, _without_numpy(v)) for k, v in obj.items())
    if type(obj) in (list, tuple):  # exact types: a namedtuple takes no iterable
        return type(obj)(_without_numpy(v) for v in obj)
    return obj


def convert_checkpoint(
    path: str | Path, output: str | Path | None = None, unsafe: bool = False
) -> Path:
    """Rewrite an old checkpoint so that ``load_checkpoint`` reads it (a one-off per file).

    Args:
        path: the checkpoint, or a run directory (its ``checkpoints/last.pt``).
        output: where to write; default over ``path`` (atomically).
        unsafe: load with ``weights_only=False``, which runs whatever code the file holds:
            only for a file you saved yourself that the numpy-only load refused.

    Returns:
        The path written (``path`` unchanged when it already loads safely).

    Raises:
        UnsafeCheckpointError: the file holds more than numpy arrays besides tensors (without
            ``unsafe``), or still does after conversion.
    """
    path = _checkpoint_path(path)
    output = path if output is None else Path(output)
    try:
        checkpoint = load_checkpoint(path)
        if output == path:
            return path
    except UnsafeCheckpointError:
        if unsafe:
            checkpoint = torch.load(path, map_location="cpu", weights_only=False)
        else:
            try:
                with torch.serialization.safe_globals(_numpy_globals()):
                    checkpoint = torch.load(path, map_location="cpu", weights_only=True)
            except pickle.UnpicklingError as error:
                raise UnsafeCheckpointError(
                    f"{path} holds objects other than tensors, plain containers and numpy "
                    "arrays, so it was not converted. Only if you saved it yourself, pass "
                    "--unsafe (it runs whatever code the file holds)."
                ) from error
    if isinstance(checkpoint, dict) and "rng" in checkpoint:
        checkpoint["rng"] = plain_rng_state(checkpoint["rng"])
    checkpoint = _without_numpy(checkpoint)
    buffer = io.BytesIO()  # check before writing: never replace a file with one that is refused
    torch.save(checkpoint, buffer)
    buffer.seek(0)
    try:
        torch.load(buffer, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        raise UnsafeCheckpointError(
            f"{path} still holds objects other than tensors and plain containers after "
            "conversion; it was left as it is"
        ) from error
    atomic_torch_save(checkpoint, output)
    return output


def main(argv: list[str] | None = None) -> None:
    """``python -m marl_uav.training.checkpoint convert PATH [--output OUT] [--unsafe]``."""
    parser = argparse.ArgumentParser(prog="python -m marl_uav.training.checkpoint")
    commands = parser.add_subparsers(dest="command", required=True)
    convert = commands.add_parser(
        "convert", help="rewrite an old checkpoint so that it loads with weights_only=True"
    )
    convert.add_argument("path", type=Path, help="a checkpoint file or a run directory")
    convert.add_argument("--output", type=Path, default=None, help="default: over PATH")
    convert.add_argument(
        "--unsafe", action="store_true",
        help="load with weights_only=False, running any code the file holds: only for a "
        "checkpoint you saved yourself that the numpy-only load refused",
    )  # fmt: skip
    args = parser.parse_args(argv)
    written = convert_checkpoint(args.path, args.output, unsafe=args.unsafe)
    print(f"{written} loads with weights_only=True")


class MetricsCSV:
    """``metrics.csv``: one row per logging step; columns fixed by the first row.

    On resume, rows past the checkpoint's frame count are dropped (they were written after
    the checkpoint and will be produced again), so no row appears twice.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.columns: list[str] | None = None
        if path.exists():
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                self.columns = reader.fieldnames
                self._rows = list(reader)
        else:
            self._rows = []

    def truncate_after(self, frames: int, source: Path | None = None) -> None:
        """Keep rows with ``frames <= frames`` (from ``source``'s csv when given)."""
        if source is not None and source != self.path and source.exists():
            other = MetricsCSV(source)
            self.columns, self._rows = other.columns, other._rows
        self._rows = [r for r in self._rows if int(float(r["frames"])) <= frames]
        self._rewrite()

    def _rewrite(self) -> None:
        if self.columns is None:
            return
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.columns)
            writer.writeheader()
            writer.writerows(self._rows)
        os.replace(tmp, self.path)

    def append(self, row: dict[str, float]) -> None:
        if self.columns is None:
            self.columns = list(row)
            self._rewrite_header()
        extra = [k for k in row if k not in self.columns]
        if extra:  # a new metric appeared (e.g. losses after warm-up): widen the file
            self.columns += extra
            self._rewrite()
        full = {k: row.get(k, "") for k in self.columns}
        self._rows.append(full)
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writerow(full)
            f.flush()
            os.fsync(f.fileno())

    def _rewrite_header(self) -> None:
        with open(self.path, "w", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writeheader()


if __name__ == "__main__":
    main()
