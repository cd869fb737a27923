"""Resuming a run: its saved config wins, the few keys the command line may still change
(``RESUME_OVERRIDES``), the refusal of overrides it would ignore, and whether a resumed run
is finished already."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from marl_uav.training.checkpoint import CHECKPOINT_DIR, LAST, find_checkpoint, load_checkpoint
from marl_uav.training.rundir import EVALUATION

# Keys the command line may change when resuming (the saved config wins for the rest).
RESUME_OVERRIDES = (
    "trainer.total_frames",
    "trainer.max_wall_seconds",
    "trainer.progress",
    "device",
    "plugins",
)


def override_keys(overrides: list[str] | None) -> set[str]:
    """The dotted keys that command-line overrides (``key=value``, ``+key=``, ``++key=``) set."""
    keys = set()
    for item in overrides or []:
        key = item.split("=", 1)[0].lstrip("+~")
        keys.add(key)
    return keys


def config_and_checkpoint(
    cfg: DictConfig, run_dir: Path, overrides: list[str] | None, start_if_missing: bool
) -> tuple[DictConfig, dict[str, Any] | None]:
    """On resume, the run's saved config wins; of ``RESUME_OVERRIDES`` only the keys given
    on the command line (``overrides``) replace the saved values (a raised budget)."""
    checkpoint = None
    if cfg.get("checkpoint"):
        checkpoint = load_checkpoint(cfg.checkpoint)
    elif cfg.get("resume"):
        path = find_checkpoint(run_dir)
        if path is not None:
            checkpoint = load_checkpoint(path)
        elif not start_if_missing:
            raise FileNotFoundError(
                f"resume=true but {run_dir / CHECKPOINT_DIR / LAST} does not exist; "
                "pass hydra.run.dir=<the run's directory> or checkpoint=PATH"
            )
    if checkpoint is not None:
        saved = OmegaConf.create(checkpoint["config"])
        refuse_changed_keys(cfg, saved, overrides)
        given = override_keys(overrides)
        for key in RESUME_OVERRIDES:
            if key in given:
                OmegaConf.update(saved, key, OmegaConf.select(cfg, key), merge=False)
        cfg = saved
    return cfg, checkpoint


def _changed_keys(
    cfg: DictConfig, saved: DictConfig, overrides: list[str]
) -> list[tuple[str, list[tuple[str, Any, Any]]]]:
    """The command line's overrides that set a value other than the saved config's, each
    with its ``(key, saved, given)`` leaves: a ``key=value`` as it is, a group choice
    (``algorithm=td3``, ``budget=full``) by the keys its yaml sets. ``RESUME_OVERRIDES`` given
    on the command line, ``resume``, ``checkpoint`` and ``hydra.*`` are left out."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from marl_uav.paths import conf_dir

    given = override_keys(overrides)
    skipped = {"resume", "checkpoint", *(k for k in RESUME_OVERRIDES if k in given)}
    changed = []
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        name = override.key_or_group
        if override.is_delete() or name.split(".")[0].split("/")[0] == "hydra":
            continue
        keys = [name]
        if (conf_dir() / name).is_dir():  # a group: the keys its option sets
            option = conf_dir() / name / f"{override.value()}.yaml"
            keys = _yaml_keys(option, name) if option.is_file() else [f"{name}.name"]
        differ = []
        for key in keys:
            if key in skipped:
                continue
            try:
                values = [OmegaConf.select(c, key) for c in (saved, cfg)]
                values = [
                    OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
                    for v in values
                ]
            except Exception:  # noqa: BLE001  an interpolation only Hydra's app resolves
                continue
            if values[0] != values[1]:
                differ.append((key, *values))
        if differ:
            changed.append((str(override.input_line), differ))
    return changed


def _yaml_keys(path: Path, group: str) -> list[str]:
    """The dotted keys a group option's yaml sets, under its package (``_global_``: the
    root; else the group), ``defaults`` and ``hydra`` left out."""
    text = path.read_text()
    header = [line for line in text.splitlines() if line.startswith("#")][:3]
    package = "" if any("@package _global_" in line for line in header) else group
    keys: list[str] = []

    def walk(value: Any, prefix: str) -> None:
        if isinstance(value, dict) and value:
            for key, item in value.items():
                walk(item, f"{prefix}.{key}" if prefix else str(key))
        elif prefix:
            keys.append(prefix)

    values = OmegaConf.to_container(OmegaConf.create(text), resolve=False) or {}
    walk(
        {k: v for k, v in values.items() if k not in ("defaults", "hydra")},
        package.replace("/", "."),
    )
    return keys


def refuse_changed_keys(cfg: DictConfig, saved: DictConfig, overrides: list[str] | None) -> None:
    """Refuse overrides that a resumed run would ignore (its saved config wins), before any
    file is written; a sweep's grid keys, given again with the saved values, pass.

    Raises:
        ConfigError: the overrides and their keys, saved and given values.
    """
    from marl_uav.checks import ConfigError

    changed = _changed_keys(cfg, saved, overrides or [])
    if not changed:
        return
    source = f"checkpoint={cfg.checkpoint}" if cfg.get("checkpoint") else "resume=true"
    details = []
    for line, leaves in changed:
        shown = "; ".join(f"{k}: saved {a!r}, given {b!r}" for k, a, b in leaves[:3])
        more = f" and {len(leaves) - 3} more" if len(leaves) > 3 else ""
        details.append(f"{line} ({shown}{more})")
    raise ConfigError(
        f"{source} continues the run with its saved config, which these overrides would "
        f"change: {', '.join(details)}; refused. On resume only {', '.join(RESUME_OVERRIDES)} "
        "may change (a new hydra.run.dir starts a run with the others)"
    )


def run_finished(run_dir: Path, checkpoint: dict[str, Any] | None, total_frames: int) -> bool:
    """A run that reached its budget and wrote its final evaluation (nothing left to do)."""
    if not (run_dir / EVALUATION).exists():
        return False
    return checkpoint is None or checkpoint["frames"] >= total_frames


def say_finished(run_dir: Path, checkpoint: dict[str, Any] | None, total_frames: int) -> None:
    """One line on stderr: ``resume=true`` found the run finished, and how to continue it."""
    if checkpoint is None:  # a heuristic's run: evaluated, nothing to train
        line = f"[train] the run in {run_dir} is finished ({EVALUATION} written): nothing to do"
    else:
        frames = int(checkpoint["frames"])
        line = (
            f"[train] the run in {run_dir} is finished at {frames:,} frames "
            f"(trainer.total_frames={total_frames}, {EVALUATION} written): nothing to do; to "
            f"continue it, raise the budget: resume=true trainer.total_frames={2 * frames}"
        )
    print(line, file=sys.stderr, flush=True)
