"""``python -m marl_uav.results.migrate_methods [ROOT ...]``: write ``run.json`` (the run's
method, algorithm and seed) into run folders made before runs recorded their method.

A run records its method when it starts (``marl_uav.algorithms.methods.method_of``); the
results read that and never guess. Folders trained before (the committed ones under
``docs/results``, and those the reproduce runner trains at an old pinned commit) get the
name the results gave them then: ``legacy_method_name``, the old derivation from the
config, kept here only, frozen (the planner's defaults written out) so that a change to
the methods never renames a committed run. A folder that has ``run.json`` is left as it is.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_uav.training.rundir import (
    EVALUATION,
    METRICS,
    RUN_RECORD,
    SAVED_CONFIG,
    write_run_record,
)

REPO = Path(__file__).resolve().parents[2]
# MPPIConfig's budget when the old derivation was retired: samples, horizon, iterations.
_LEGACY_MPPI_BUDGET = {"samples": 256, "horizon": 30, "iterations": 3}
_SKIP_DIRS = {"checkpoints", "logs", "figures"}


def legacy_method_name(config: dict[str, Any]) -> str:
    """The method the results derived from a run's config before runs recorded it."""
    name = str(config["algorithm"]["name"])
    model = config.get("model") or {}
    scenario = config.get("scenario") or {}
    suffixes = []
    if name == "dagger" and model.get("encoder") == "tla":
        suffixes.append("tla")
    if name == "mppi":
        algorithm = config["algorithm"]
        budget = [int(algorithm.get(k, v)) for k, v in _LEGACY_MPPI_BUDGET.items()]
        if budget != list(_LEGACY_MPPI_BUDGET.values()):
            suffixes.append("x".join(map(str, budget)))
        if algorithm.get("proposal") is not None:
            suffixes.append("student")
    if model.get("encoder") == "tla":
        if int(model.get("window", 8)) == 1:
            suffixes.append("no_window")
        if model.get("layer_norm", True) is False:
            suffixes.append("no_layer_norm")
        if model.get("attention", True) is False:
            suffixes.append("no_attention")
    if model.get("obs_encoder", "flat") == "set":
        suffixes.append("set")
    if scenario.get("beamforming", "coherent") == "single":
        suffixes.append("single_bf")
    return "_".join([name, *suffixes])


def run_folders(root: Path) -> list[Path]:
    """The run folders under ``root`` (``root`` itself may be one): a ``config.yaml`` with
    ``metrics.csv`` or ``evaluation.json`` beside it, Hydra's ``.hydra`` not included."""
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and d not in _SKIP_DIRS)
        if SAVED_CONFIG in filenames and (METRICS in filenames or EVALUATION in filenames):
            found.append(Path(dirpath))
    return sorted(found)


def migrate_folder(run_dir: Path) -> bool:
    """Write ``run.json`` into ``run_dir`` from its config if it has none; whether it wrote."""
    from marl_uav.results.runs import load_config

    if (run_dir / RUN_RECORD).exists():
        return False
    config = load_config(run_dir / SAVED_CONFIG)
    method = legacy_method_name(config)
    write_run_record(run_dir, method, str(config["algorithm"]["name"]), config.get("seed", 0))
    return True


def migrate(root: Path) -> list[Path]:
    """``migrate_folder`` for every run folder under ``root``; the folders written."""
    return [folder for folder in run_folders(root) if migrate_folder(folder)]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("roots", nargs="*", type=Path, default=[REPO / "docs" / "results"])
    args = parser.parse_args(argv)
    for root in args.roots:
        written = migrate(root)
        print(f"{root}: wrote {RUN_RECORD} into {len(written)} run folders")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
