"""Atomic checkpoints and a ``metrics.csv`` that survives a crash without duplicated rows."""

from __future__ import annotations

import csv
import os
import random
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

CHECKPOINT_DIR = "checkpoints"
LAST = "last.pt"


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


def rng_state() -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),  # noqa: NPY002  the global RNG is what needs saving
        "python": random.getstate(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
    }


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])
    if state.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def find_checkpoint(run_dir: Path) -> Path | None:
    path = run_dir / CHECKPOINT_DIR / LAST
    return path if path.exists() else None


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.is_dir():
        found = find_checkpoint(path)
        if found is None:
            raise FileNotFoundError(f"no checkpoint in {path / CHECKPOINT_DIR}")
        path = found
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    return torch.load(path, map_location="cpu", weights_only=False)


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
