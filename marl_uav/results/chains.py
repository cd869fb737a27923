"""The reproduce runner's chain rows: records whose run is a stage of an expert-iteration
chain (``Record.chain``, ``marl_uav.experiments.chain``).

A chain row's run folder is ``<runs>/<sweep>/<chain folder>/<stage>``, written by the chain
app, not by a Hydra sweep: there is no ``.hydra/overrides.yaml`` to check it against, so its
``config.yaml`` is checked against the stage's overrides (a group's name, every dotted key's
value). A stage is finished when the chain's ``chain.json`` lists it (a DAgger stage that
trains until its curve is flat writes an ``evaluation.json`` at each step, so the evaluation
alone does not say the stage is over). Training a chain row runs the chain up to its stage,
each seed a process of its own, ``jobs`` side by side; the committed chain folder keeps
``chain.json`` beside the stages (each stage's frames, wall time and why it stopped).
"""

from __future__ import annotations

import functools
import operator
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from marl_uav.experiments.chain import CHAIN_RECORD
from marl_uav.experiments.records import Record, read_json


def stage_finished(record: Record, run_dir: Path) -> bool:
    """The stage's final evaluation is written and the chain has moved past the stage."""
    listed = record.stage in read_json(run_dir.parent / CHAIN_RECORD)
    return listed and (run_dir / "evaluation.json").exists()


def _lookup(config: dict[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def stage_problems(
    record: Record,
    run_dir: Path,
    seed: int,
    runs: Path,
    ignored: set[str],
    path_keys: set[str],
    value: Callable[[str], Any],
) -> list[str]:
    """How a stage's ``config.yaml`` differs from the overrides its record gives it: a config
    group by its ``name`` (``budget`` keeps none: it sets other keys), a dotted key by its
    value, a path key by its last part."""
    import yaml

    config = yaml.safe_load((run_dir / "config.yaml").read_text()) or {}
    problems = []
    for item in record.stage_overrides(runs, seed):
        key, _, text = item.partition("=")
        key = key.lstrip("+~")
        if key in ignored or key.startswith("hydra"):
            continue
        if "." not in key:
            group = config.get(key)
            if not isinstance(group, dict) or "name" not in group:
                continue  # a group the config keeps no name of (budget: it sets other keys)
            have, want = group["name"], text
        else:
            have, want = _lookup(config, key), value(text)
            if key in path_keys and have is not None and want is not None:
                have, want = Path(str(have)).name, Path(str(want)).name
        if have != want:
            problems.append(f"{key}: run {have!r}, record {want!r}")
    if config.get("seed") != seed:
        problems.append(f"seed: run {config.get('seed')!r}, record {seed}")
    return problems


def train_chain_row(
    record: Record,
    seeds: Sequence[int],
    runs: Path,
    log: Path,
    run: Callable[[list[str], Path], int],
    root: Path,
    jobs: int = 1,
) -> int:
    """Run the chain (``root / record.chain``) up to the row's stage for each of ``seeds``
    (resuming where each is), ``jobs`` seeds side by side, each through ``run(cmd, log)``
    into ``<log stem>_seed<N>.log``. Returns 0 when every seed's chain exited 0."""

    def one(seed: int) -> int:
        cmd = [sys.executable, "-m", "marl_uav.experiments.chain", str(root / record.chain)]
        cmd += ["--out", str(record.running(runs, seed).parent), "--until", record.stage]
        cmd += [f"seed={seed}", *record.train_overrides(runs, seed)]
        return run(cmd, log.with_name(f"{log.stem}_seed{seed}.log"))

    with ThreadPoolExecutor(max_workers=jobs) as pool:  # each thread waits on its process
        return functools.reduce(operator.or_, pool.map(one, seeds), 0)
