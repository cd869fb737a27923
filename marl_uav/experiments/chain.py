"""Expert iteration as one command: stages of ``marl_uav.training.trainer.train``, each a run
folder, resumable as a whole.

``python -m marl_uav.experiments.chain CONFIG --out DIR [--until STAGE] [OVERRIDE ...]``
runs the stages of the chain ``CONFIG`` (a yaml, e.g.
``conf/experiment/chain/set_expert_iteration.yaml``) in order, stage ``name`` in
``DIR/name``, up to ``STAGE`` if given; the overrides after ``--out`` (``seed=1``) go to
every stage. A stage is an ordinary training run of the overrides it lists (after the chain's
``common`` ones), with two additions:

* ``init_actor_from: NAME``: ``algorithm.init_actor`` is stage ``NAME``'s run folder (a
  fine-tune from the DAgger student; a second DAgger round from the fine-tuned actor).
* ``until_flat``: expert iteration until the periodic curve is flat. The stage trains to
  ``step_frames`` labels, then, while the stopping rule (``flat_decision``) says go on, to
  ``step_frames`` more, up to ``max_frames``: each step is the same run resumed with a raised
  ``trainer.total_frames`` (one of the trainer's ``RESUME_OVERRIDES``), so its labels and
  rounds carry on.

**The stopping rule** (``flat_decision``): the periodic evaluation's AoI (``metrics.csv``'s
``time_avg_aoi``, one row per ``trainer.eval_every_frames``, the loaded start's frame-0 row
included) is flat when none of its last ``patience`` evaluations beats the best before them
by more than ``min_delta``. Only evaluations under the teacher schedule's last stage
(``algorithm.teacher_rounds``) count towards the ``patience``: the cheap teacher's plateau
moves the run on to the expensive one, it does not end it. ``max_frames`` is the label
budget either way.

**Resuming.** Running the same command again after a kill repeats nothing: every stage
runs with ``resume=true`` (and starts afresh where it was killed before its first
checkpoint, as a sweep job does), the trainer returns at once from a run that reached its
budget, and the stopping rule reads ``metrics.csv`` up to each step's budget, so it makes
the decisions it made before. The labels (``<stage>/labels``: whole shards, a killed
round's saved states) and demonstrations (``<stage>/demos``) stay on disk and are reused.
``DIR/chain.json`` records each finished stage: its frames, wall time, final evaluation and
why it stopped.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from marl_uav.checks import ConfigError, check_positive

CHAIN_RECORD = "chain.json"
# Keys the chain sets itself: a stage's overrides must leave them alone (and an
# until_flat stage's trainer.total_frames).
_OWNED = ("hydra.run.dir", "resume", "checkpoint")


@dataclass
class UntilFlat:
    """Expert iteration until the periodic curve is flat (see the module docstring)."""

    # labels (env frames) added per step before the rule is checked again
    step_frames: int = 16_000
    # the label budget: the stage stops there even if its curve still falls
    max_frames: int = 96_000
    # evaluations without a new best (by more than min_delta) that make the curve flat
    patience: int = 3
    # AoI by which a new best must beat the best before it
    min_delta: float = 0.05


@dataclass
class StageConfig:
    """One stage: a training run in ``<out>/<name>``."""

    # the run folder's name (letters, digits, _ and -)
    name: str = "?"
    # train overrides of this stage, after the chain's common ones
    overrides: list[str] = field(default_factory=list)
    # an earlier stage whose run folder is this stage's algorithm.init_actor (null: none)
    init_actor_from: str | None = None
    # more rounds until the curve is flat (null: one run of trainer.total_frames)
    until_flat: UntilFlat | None = None


@dataclass
class ChainConfig:
    """A chain: overrides every stage shares, then the stages in order."""

    common: list[str] = field(default_factory=list)
    stages: list[StageConfig] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.stages:
            raise ConfigError("chain.stages must list at least one stage")
        seen: list[str] = []
        for i, stage in enumerate(self.stages):
            key = f"chain.stages[{i}]"
            if not re.fullmatch(r"[A-Za-z0-9_-]+", stage.name) or stage.name in seen:
                raise ConfigError(
                    f"{key}.name must be a new folder name (letters, digits, _ -), got "
                    f"{stage.name!r}"
                )
            if stage.init_actor_from is not None and stage.init_actor_from not in seen:
                raise ConfigError(
                    f"{key}.init_actor_from must name an earlier stage ({seen}), got "
                    f"{stage.init_actor_from!r}"
                )
            owned = (*_OWNED, "trainer.total_frames") if stage.until_flat else _OWNED
            for item in [*self.common, *stage.overrides]:
                if item.split("=", 1)[0].lstrip("+~") in owned:
                    raise ConfigError(
                        f"{key}: the chain sets {', '.join(owned)} itself; drop {item!r}"
                    )
            if stage.until_flat is not None:
                flat = stage.until_flat
                for name in ("step_frames", "max_frames", "patience"):
                    check_positive(f"{key}.until_flat", name, getattr(flat, name))
                check_positive(f"{key}.until_flat", "min_delta", flat.min_delta, allow_zero=True)
                if flat.max_frames < flat.step_frames:
                    raise ConfigError(
                        f"{key}.until_flat.max_frames ({flat.max_frames}) must be >= "
                        f"step_frames ({flat.step_frames})"
                    )
            seen.append(stage.name)


def load_chain(path: str | Path) -> ChainConfig:
    """A chain yaml, checked against ``ChainConfig`` (an unknown key fails naming it)."""
    try:
        merged = OmegaConf.merge(OmegaConf.structured(ChainConfig), OmegaConf.load(path))
        return OmegaConf.to_object(merged)
    except ConfigError:
        raise
    except Exception as error:  # omegaconf's errors: the key is in the message
        raise ConfigError(f"chain {path}: {' '.join(str(error).split())}") from None


def flat_decision(
    rows: list[tuple[float, float]], flat: UntilFlat, count_from: float = 0.0
) -> tuple[bool, str]:
    """Is the periodic curve flat? ``rows`` are ``(frames, time_avg_aoi)`` in order; only
    evaluations at ``frames > count_from`` (the teacher schedule's last stage) count towards
    ``patience``, every earlier one towards the best to beat.

    Returns:
        ``(flat, why)``, ``why`` a sentence for ``chain.json``.
    """
    recent = [aoi for frames, aoi in rows if frames > count_from][-flat.patience :]
    if len(recent) < flat.patience or len(rows) <= flat.patience:
        return False, f"{len(recent)} of {flat.patience} evaluations under the last teacher"
    best_before = min(aoi for _, aoi in rows[: -flat.patience])
    best_recent = min(recent)
    if best_recent > best_before - flat.min_delta:
        return True, (
            f"flat: the best of the last {flat.patience} evaluations ({best_recent:.3f}) "
            f"is not {flat.min_delta} below the best before them ({best_before:.3f})"
        )
    return False, f"improving: {best_recent:.3f} against {best_before:.3f} before"


def periodic_curve(run_dir: Path, up_to: int) -> list[tuple[float, float]]:
    """``(frames, time_avg_aoi)`` of ``metrics.csv``'s rows up to ``up_to`` frames."""
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = [(float(r["frames"]), float(r["time_avg_aoi"])) for r in csv.DictReader(f)]
    return [(frames, aoi) for frames, aoi in rows if frames <= up_to]


def run_chain(
    chain: ChainConfig,
    out: str | Path,
    overrides: list[str] | None = None,
    until: str | None = None,
) -> dict[str, Any]:
    """Run (or resume) every stage of ``chain`` under ``out``, or those up to stage ``until``;
    returns ``chain.json``'s content. ``overrides`` go to every stage, after the chain's
    common ones."""
    out = Path(out)
    names = [stage.name for stage in chain.stages]
    if until is not None and until not in names:
        raise ConfigError(f"--until must name a stage of the chain ({names}), got {until!r}")
    plans = {stage.name: stage_overrides(chain, stage, out, overrides) for stage in chain.stages}
    for stage in chain.stages:  # every stage's config, before anything is written
        _check_stage(stage.name, plans[stage.name])
    out.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {}
    for stage in chain.stages:
        run_dir = out / stage.name
        if stage.until_flat is None:
            result = _train_stage(plans[stage.name], run_dir, None)
            why = "its trainer.total_frames"
        else:
            result, why = _train_until_flat(plans[stage.name], run_dir, stage.until_flat)
        record[stage.name] = _stage_record(run_dir, result, why)
        _write_json(out / CHAIN_RECORD, record)
        if stage.name == until:
            break
    return record


def stage_overrides(
    chain: ChainConfig, stage: StageConfig, out: Path, overrides: list[str] | None
) -> list[str]:
    """A stage's train overrides: the chain's common ones, the command line's, its own."""
    items = [*chain.common, *(overrides or []), *stage.overrides]
    if stage.init_actor_from is not None:
        items.append(f"algorithm.init_actor={out / stage.init_actor_from}")
    return items


def _check_stage(name: str, overrides: list[str]) -> None:
    """Compose and validate a stage's config (a bad key or value: one line naming both)."""
    from hydra.errors import HydraException

    from marl_uav.training.config import compose_config, validate_config

    try:
        validate_config(compose_config(overrides))
    except (HydraException, ValueError) as error:
        raise ConfigError(f"chain stage {name!r}: {' '.join(str(error).split())}") from None


def _train_until_flat(
    overrides: list[str], run_dir: Path, flat: UntilFlat
) -> tuple[dict[str, float], str]:
    from marl_uav.training.config import compose_config, validate_config

    settings = validate_config(compose_config(overrides))
    schedule = list(getattr(settings.algorithm, "teacher_rounds", None) or [0])
    count_from = float(schedule[-1] * settings.trainer.frames_per_batch)
    budget = flat.step_frames
    while True:
        result = _train_stage(overrides, run_dir, budget)
        stop, why = flat_decision(periodic_curve(run_dir, budget), flat, count_from)
        if stop:
            return result, f"{why} at {budget:,} frames"
        if budget >= flat.max_frames:
            return result, f"the label budget, max_frames={flat.max_frames:,} ({why})"
        budget = min(budget + flat.step_frames, flat.max_frames)


def _train_stage(overrides: list[str], run_dir: Path, total_frames: int | None) -> dict[str, float]:
    """One stage's run to ``total_frames`` (``None``: its config's), resumed where it is."""
    from marl_uav.training.config import compose_config
    from marl_uav.training.trainer import train

    budget = [] if total_frames is None else [f"trainer.total_frames={total_frames}"]
    cfg = compose_config([*overrides, *budget, "resume=true"])
    _drop_stale_evaluation(run_dir)
    # The raised budget replaces the saved one on resume; start_if_missing: a stage killed
    # before its first checkpoint starts again (its labels and demonstrations stay).
    return train(cfg, run_dir, overrides=budget, start_if_missing=True)


def _drop_stale_evaluation(run_dir: Path) -> None:
    """Remove an ``evaluation.json`` older than the last checkpoint: the run trained on
    after it (killed between its checkpoint at a raised budget and the final evaluation),
    so the trainer must evaluate again rather than return it as the run's result."""
    from marl_uav.training.checkpoint import find_checkpoint
    from marl_uav.training.trainer import EVALUATION

    evaluation, checkpoint = run_dir / EVALUATION, find_checkpoint(run_dir)
    stale = evaluation.exists() and checkpoint is not None
    if stale and evaluation.stat().st_mtime_ns < checkpoint.stat().st_mtime_ns:
        evaluation.unlink()


def _stage_record(run_dir: Path, result: dict[str, float], why: str) -> dict[str, Any]:
    with open(run_dir / "metrics.csv", newline="") as f:
        last = list(csv.DictReader(f))[-1]
    return {
        "run_dir": str(run_dir),
        "frames": float(last["frames"]),
        "wall_seconds": float(last["wall_seconds"]),
        "stopped_by": why,
        "evaluation": {k: result[k] for k in ("time_avg_aoi", "energy_kj", "return_mean")},
    }


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> None:
    """``python -m marl_uav.experiments.chain CONFIG --out DIR [--until STAGE] [OVERRIDE ...]``."""
    from marl_uav.console.cli import one_line_errors

    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.experiments.chain", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("config", help="the chain's yaml (conf/experiment/chain/*.yaml)")
    parser.add_argument("--out", required=True, help="the chain's folder: one run per stage")
    parser.add_argument("--until", default=None, help="stop after this stage (default: the last)")
    parser.add_argument("overrides", nargs="*", help="train overrides of every stage (seed=1)")
    args = parser.parse_intermixed_args(argv)
    with one_line_errors("chain"):
        record = run_chain(load_chain(args.config), args.out, args.overrides, args.until)
    for name, stage in record.items():
        ev = stage["evaluation"]
        print(
            f"[chain] {name}: {ev['time_avg_aoi']:.3f} AoI, {ev['energy_kj']:.1f} kJ, return "
            f"{ev['return_mean']:.1f} after {stage['frames']:,.0f} frames in "
            f"{stage['wall_seconds'] / 60:.1f} min (stopped by {stage['stopped_by']})"
        )


if __name__ == "__main__":
    main()
