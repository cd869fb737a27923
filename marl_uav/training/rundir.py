"""A run directory's own files: the lock a training process holds on it, ``metrics.csv``
(one row per evaluation, no row twice after a crash), ``git.json`` (the commits that
trained it) and ``run.json`` (what the run is: its method, algorithm and seed), with the
names of the files a run writes."""

from __future__ import annotations

import contextlib
import csv
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

SAVED_CONFIG = "config.yaml"
EVALUATION = "evaluation.json"
METRICS = "metrics.csv"
GIT = "git.json"
RUN_RECORD = "run.json"
# The lock file ``lock_run_dir`` holds while a process trains in a run directory.
LOCK_FILE = ".train.lock"


class RunDirLockedError(FileExistsError):
    """Another process is training in the run directory (it is occupied: the entry points
    print it as one line)."""


@contextlib.contextmanager
def lock_run_dir(run_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``run_dir`` (``.train.lock``) while a process trains there.

    Two processes on one run directory (say two ``resume=true`` launches) would both train
    and both append to ``metrics.csv``; the second one is refused instead. The OS releases
    the lock when the process ends, even on SIGKILL, so a stale lock file never blocks.

    Raises:
        RunDirLockedError: another process holds the lock (the directory is named).
    """
    try:
        import fcntl
    except ImportError:  # no flock (Windows): no lock
        yield
        return
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / LOCK_FILE, "a+") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunDirLockedError(
                f"another process is training in {run_dir} (it holds {run_dir / LOCK_FILE}); "
                "wait for it to finish or stop it before resuming this run"
            ) from None
        # Nothing is written into the file: a finished run's files keep their mtimes.
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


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


def git_provenance() -> dict[str, Any]:
    """The code's git commit and whether the work tree had changes (None outside a checkout)."""
    import subprocess

    repo = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(status.strip())}


def record_provenance(run_dir: Path, frames: int) -> None:
    """``git.json``: the commit that started the run, and each commit that resumed it."""
    path = run_dir / GIT
    info = json.loads(path.read_text()) if path.exists() else None
    current = {**git_provenance(), "frames": frames}
    if info is None:
        info = {**current, "resumes": []}
    else:
        info.setdefault("resumes", []).append(current)
    path.write_text(json.dumps(info, indent=2))


def settings_method(settings: Any) -> str:
    """The method a run's validated settings stand for (``methods.method_of`` on its
    algorithm, model and scenario, every default filled in)."""
    import dataclasses

    from marl_uav.algorithms.methods import method_of

    parts = ("algorithm", "model", "scenario")
    return method_of({name: dataclasses.asdict(getattr(settings, name)) for name in parts})


def record_run(run_dir: Path, settings: Any) -> None:
    """``run.json`` for a run starting (or resuming) with ``settings``."""
    method = settings_method(settings)
    write_run_record(run_dir, method, settings.algorithm.name, settings.seed)


def write_run_record(run_dir: Path, method: str, algorithm: str, seed: int) -> None:
    """``run.json``: the run's method (``marl_uav.algorithms.methods.method_of``, computed
    when it starts), algorithm and seed, which the results group it by."""
    record = {"method": method, "algorithm": algorithm, "seed": int(seed)}
    (run_dir / RUN_RECORD).write_text(json.dumps(record, indent=2) + "\n")


def read_run_record(run_dir: Path) -> dict[str, Any]:
    """``run.json`` as written, ``{}`` when the run has none (it predates the record)."""
    path = run_dir / RUN_RECORD
    return json.loads(path.read_text()) if path.exists() else {}
