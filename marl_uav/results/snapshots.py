"""Results as data: a finished run folder copied into the results folder, without what is
not data (checkpoints, logs, locks, labels, demonstrations) and without machine paths."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from marl_uav.experiments.chain import CHAIN_RECORD
from marl_uav.results.migrate_methods import migrate_folder

REPO = Path(__file__).resolve().parents[2]
# What a committed run folder keeps (results as data; checkpoints, logs, labels, demos stay out).
KEPT_FILES = ("config.yaml", "evaluation.json", "git.json", "metrics.csv", "run.json")
KEPT_HYDRA = ("config.yaml", "hydra.yaml", "overrides.yaml")


def relative_paths(text: str, runs: Path) -> str:
    """Machine paths out of a committed file: the work trees, the runs root, the checkout."""
    text = text.replace(str(runs / "trees"), "$WORKTREES").replace(str(runs), "$RUNS")
    return text.replace(str(REPO) + "/", "").replace(str(REPO), ".")


def snapshot(run_dir: Path, dest: Path, runs: Path, chain: bool = False) -> None:
    """``KEPT_FILES`` and Hydra's records, machine paths made relative, with ``run.json``
    written (``migrate_methods``) where the run's code did not write it. ``chain``: the run
    is a chain's stage, and the chain's ``chain.json`` goes beside it (the stages so far)."""
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / ".hydra").mkdir(parents=True)
    for name in KEPT_FILES:
        if (run_dir / name).exists():
            text = (run_dir / name).read_text()
            (tmp / name).write_text(relative_paths(text, runs))
    for name in KEPT_HYDRA:
        if (run_dir / ".hydra" / name).exists():
            text = (run_dir / ".hydra" / name).read_text()
            (tmp / ".hydra" / name).write_text(relative_paths(text, runs))
    # A row pinned to an old commit trains code that records no method: the name it had.
    migrate_folder(tmp)
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    if chain and (run_dir.parent / CHAIN_RECORD).exists():
        record = dest.parent / CHAIN_RECORD
        part = record.with_name(f".{record.name}.tmp")
        part.write_text(relative_paths((run_dir.parent / CHAIN_RECORD).read_text(), runs))
        os.replace(part, record)
