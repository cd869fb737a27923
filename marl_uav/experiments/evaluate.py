"""Hydra entry point: ``python -m marl_uav.evaluate [overrides]`` (or ``marl-uav-evaluate``).

Evaluates a trained run or a heuristic on deterministic episodes and writes, into its own
run directory (default ``outputs/eval/<date>/<time>``), ``evaluation.json`` and a GIF of one
episode (``episode.gif``).

Examples::

    python -m marl_uav.evaluate checkpoint=outputs/<date>/<time>_sac_tla_paper episodes=20
    python -m marl_uav.evaluate checkpoint=<run>/checkpoints/last.pt gif_steps=30 device=cpu
    python -m marl_uav.evaluate algorithm=static scenario=paper episodes=20
    python -m marl_uav.evaluate algorithm=greedy scenario=small scenario.n_sn=30 gif=false
    python -m marl_uav.evaluate policy=sac_tla_paper gif=false   # a committed policy export
    python -m marl_uav.evaluate checkpoint=<run> plugins=[my_pkg.redq]   # an outside algorithm

A checkpoint brings its run's config: the policy is rebuilt from it and evaluated on the
run's scenario. ``policy=NAME`` does the same for a policy export (``docs/results/policies/
NAME.pt``, or a path to one; ``checkpoint=`` takes an export's path too). Scenario keys
given on the command line are applied on top of that scenario
(e.g. ``scenario.resample_sns=true`` to test generalisation). ``n_sn`` and ``n_uav`` change
only for a size-free policy (the set encoder without an agent one-hot:
``policy=dagger_set_layouts scenario.n_uav=6 scenario.n_sn=100``), and the run says the size
is zero-shot; a fixed-size one is refused with one line naming what it trained on.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from marl_uav.algorithms.config import ModelConfig
from marl_uav.checks import ConfigError
from marl_uav.console.cli import handle_command_line, one_line_errors
from marl_uav.console.plugins import load_plugins
from marl_uav.core.config import ScenarioConfig, conf_dir, make_scenario
from marl_uav.training.config import check_memory, register_configs, resolve_device

GIF = "episode.gif"
EVALUATION = "evaluation.json"
# Keys whose change would change the observation (and so the networks') size.
SIZE_KEYS = ("n_sn", "n_uav")

log = logging.getLogger(__name__)


@dataclass
class EvaluateConfig:
    """The whole ``marl_uav.evaluate`` config (``conf/evaluate.yaml``)."""

    checkpoint: str | None = None
    # A policy export: a name in docs/results/policies/ or a path (instead of checkpoint).
    policy: str | None = None
    episodes: int = 10
    seed: int = 0
    gif: bool = True
    gif_steps: int | None = None
    gif_fps: int = 8
    gif_dpi: int = 100
    device: str = "auto"
    progress: bool = True
    # Modules to import first: algorithms from outside marl_uav (never the checkpoint's own).
    plugins: list[str] = field(default_factory=list)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    # The algorithm group (a heuristic's yaml), or None to take it from the checkpoint.
    algorithm: Any = None
    # Set by the algorithm yaml's defaults list; heuristics ignore it.
    model: Any = None

    def __post_init__(self) -> None:
        for key in ("episodes", "gif_fps", "gif_dpi"):
            value = getattr(self, key)
            if value < 1:
                raise ValueError(f"{key} must be an integer >= 1, got {value!r}")
        if self.gif_steps is not None and self.gif_steps < 0:
            raise ValueError(f"gif_steps must be >= 0 or null, got {self.gif_steps!r}")


def _options(cfg: DictConfig) -> EvaluateConfig:
    """The typed scalar options (scenario and algorithm are handled on their own)."""
    plain = {k: v for k, v in cfg.items() if k not in ("scenario", "algorithm", "model")}
    try:
        merged = OmegaConf.merge(OmegaConf.structured(EvaluateConfig), plain)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as err:
        raise ValueError(f"bad value in the evaluate config: {err.msg}") from None


def _scenario_overrides(overrides: Sequence[str]) -> set[str] | None:
    """Scenario fields set on the command line; ``None`` when a whole preset was chosen."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    keys: set[str] = set()
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        name = override.key_or_group
        if name == "scenario":
            return None
        if name.startswith("scenario."):
            keys.add(name.split(".")[1])
    return keys


def check_sizes(
    trained: Mapping[str, Any],
    wanted: Mapping[str, Any],
    model: ModelConfig,
    export: str | None = None,
) -> None:
    """Refuses an ``n_sn`` / ``n_uav`` the checkpoint's or the export's networks cannot take.

    Args:
        trained: the run's scenario values.
        wanted: the scenario values to evaluate on.
        model: the run's model config. A checkpoint takes any size with
            ``ModelConfig.any_size`` (the set encoder with a decentralised critic and no
            agent one-hot); an export, which holds the policy alone, with
            ``ModelConfig.policy_any_size`` (a size-free policy).
        export: the policy export's path, or ``None`` for a checkpoint.

    Raises:
        ValueError: a size changed that the networks depend on (the keys are named; for an
            export also the export, the size it trained on and that it is not size-free).
    """
    changed = [k for k in SIZE_KEYS if wanted[k] != trained[k]]
    if not changed or (model.policy_any_size if export else model.any_size):
        return
    detail = ", ".join(f"scenario.{k}={wanted[k]} (trained with {trained[k]})" for k in changed)
    if model.obs_encoder == "set":
        sized = "model.centralised_critic=true" if model.policy_any_size else "model.agent_id"
        why = f"its set encoder takes any size, but {sized} is sized by n_uav and n_sn"
    else:
        obs_dim = 2 * trained["n_uav"] + 3 * trained["n_sn"]
        why = (
            f"its networks (model.obs_encoder=flat) read flat observations of "
            f"2 n_uav + 3 n_sn = {obs_dim} values (model.obs_encoder=set takes any size)"
        )
    if export:
        trained_size = f"n_uav={trained['n_uav']}, n_sn={trained['n_sn']}"
        raise ValueError(
            f"policy export {export} is not size-free: it trained at {trained_size} and "
            f"cannot run at {detail}: {why}; leave the override out to evaluate at its size"
        )
    raise ValueError(
        f"{detail}: the checkpoint cannot change {' and '.join(changed)}: {why}; leave the "
        "override out to evaluate at the run's own sizes"
    )


def size_record(trained: Mapping[str, Any] | None, scenario: ScenarioConfig) -> dict[str, Any]:
    """What ``evaluation.json`` records of the size: ``n_uav``, ``n_sn`` evaluated at, the
    ``trained_n_uav`` / ``trained_n_sn`` (``None`` for a heuristic), ``trained_sizes`` (every
    size a run across sizes drew from), ``size_free`` and ``zero_shot`` (a learned policy at
    a size it did not train on).

    Args:
        trained: ``marl_uav.training.checkpoint.policy_sizes`` of the checkpoint or export,
            or ``None`` for a heuristic (which takes every size and trained on none).
        scenario: the scenario evaluated on.
    """
    record = {
        "n_uav": scenario.n_uav,
        "n_sn": scenario.n_sn,
        "trained_n_uav": None if trained is None else trained["n_uav"],
        "trained_n_sn": None if trained is None else trained["n_sn"],
        "size_free": True if trained is None else bool(trained["size_free"]),
    }
    sizes = (
        []
        if trained is None
        else trained.get("trained_sizes") or [[trained["n_uav"], trained["n_sn"]]]
    )
    record["trained_sizes"] = None if trained is None else sizes
    record["zero_shot"] = trained is not None and [scenario.n_uav, scenario.n_sn] not in sizes
    return record


def checkpoint_scenario(
    saved: dict[str, Any],
    requested: dict[str, Any],
    overrides: Sequence[str],
    model: ModelConfig | None = None,
    export: str | None = None,
) -> ScenarioConfig:
    """The run's scenario with the command line's scenario keys applied on top.

    Args:
        saved: the checkpoint's ``config["scenario"]``.
        requested: the composed ``scenario`` of the evaluate app.
        overrides: the command line's overrides (``scenario=small``, ``scenario.n_sn=30``).
        model: the run's model config (``None``: flat, sized networks).
        export: the policy export's path (``None``: a checkpoint), as ``check_sizes``.

    Raises:
        ValueError: the overrides change ``n_sn`` or ``n_uav`` and the networks cannot take
            it (``check_sizes``; the key is named).
    """
    keys = _scenario_overrides(overrides)
    values = dict(saved)
    for key in requested if keys is None else keys:
        values[key] = requested[key]
    check_sizes(saved, values, model or ModelConfig(), export)
    return make_scenario(values)


def algorithm_to_evaluate(
    cfg: DictConfig, options: EvaluateConfig, device: str, overrides: Sequence[str] = ()
) -> tuple[Any, ScenarioConfig, dict[str, Any]]:
    """The algorithm to evaluate, its scenario, and what to record about where it came from.

    A checkpoint is rebuilt from its saved config and loaded; otherwise ``algorithm`` must
    name an evaluation-only (``trainable=False``) algorithm.

    Raises:
        ValueError: neither a checkpoint nor a heuristic, a trainable algorithm without a
            checkpoint, an algorithm that disagrees with the checkpoint's, or a size change.
    """
    from marl_uav.algorithms import get_algorithm, registered_algorithms
    from marl_uav.training.checkpoint import (
        export_path,
        is_policy_export,
        load_policy_export,
        load_source,
        policy_sizes,
    )
    from marl_uav.training.config import validate_config
    from marl_uav.training.factory import load_trained
    from marl_uav.training.rundir import settings_method
    from marl_uav.training.trainer import build_algorithm

    chosen = cfg.get("algorithm")
    chosen_name = None if chosen is None else str(chosen.name)
    if options.checkpoint and options.policy:
        raise ValueError("give checkpoint=PATH or policy=NAME, not both")
    if options.checkpoint or options.policy:
        # Loaded once; the algorithm is built from this state below.
        if options.policy:
            key, given = "policy", options.policy
            checkpoint, path = load_policy_export(given), export_path(given)
        else:
            key, given = "checkpoint", options.checkpoint
            checkpoint, path = load_source(given)
        saved = OmegaConf.create(checkpoint["config"])
        if chosen_name is not None and chosen_name != saved.algorithm.name:
            raise ValueError(
                f"algorithm={chosen_name} but {key}={given} was trained "
                f"with algorithm={saved.algorithm.name}; leave algorithm out with a {key}"
            )
        scenario = checkpoint_scenario(
            OmegaConf.to_container(saved.scenario, resolve=True),
            OmegaConf.to_container(cfg.scenario, resolve=True),
            overrides,
            ModelConfig(**OmegaConf.to_container(saved.model, resolve=True)),
            export=str(path) if is_policy_export(checkpoint) else None,
        )
        check_memory(scenario, {"episodes": options.episodes}, device)
        algo, settings = load_trained(checkpoint, device, scenario=scenario)
        size = size_record(policy_sizes(checkpoint), settings.scenario)
        source = {"checkpoint": str(path), "frames": algo.frames, "size": size}
        return algo, settings.scenario, {**source, "method": settings_method(settings)}

    heuristics = [n for n in registered_algorithms() if not get_algorithm(n).builder.trainable]
    if chosen_name is None:
        raise ValueError(
            "nothing to evaluate: give checkpoint=PATH (a .pt file or a run directory) or "
            f"algorithm=NAME with one of the evaluation-only algorithms {heuristics}"
        )
    if get_algorithm(chosen_name).builder.trainable:
        raise ValueError(
            f"algorithm={chosen_name} is trainable: evaluating it needs checkpoint=PATH (a .pt "
            f"file or a run directory of marl_uav.train); without a checkpoint use one of "
            f"{heuristics}"
        )
    settings = validate_config(
        {
            "seed": options.seed,
            "device": device,
            "scenario": cfg.scenario,
            "algorithm": chosen,
            "model": cfg.get("model") or {},
        }
    )
    check_memory(settings.scenario, {"episodes": options.episodes}, device)
    source = {
        "checkpoint": None,
        "frames": 0,
        "method": settings_method(settings),
        "size": size_record(None, settings.scenario),
    }
    return build_algorithm(settings), settings.scenario, source


def run_evaluation(
    cfg: DictConfig | dict[str, Any], run_dir: str | Path, overrides: Sequence[str] = ()
) -> dict[str, Any]:
    """Evaluate what ``cfg`` names and write ``evaluation.json`` (and ``episode.gif``).

    This is what the Hydra app runs; call it directly with a composed config.

    Args:
        cfg: the composed ``conf/evaluate.yaml`` config.
        run_dir: where the files go (created if needed).
        overrides: the command-line overrides ``cfg`` was composed with; they tell which
            scenario keys to apply on top of a checkpoint's scenario.

    Returns:
        What ``evaluation.json`` holds: the metrics of ``marl_uav.training.episodes.summarize``
        (``time_avg_aoi``, ``energy_kj``, ``q_fraction``, ``coverage``, ``return_mean``,
        ``return_uav_{j}``, ...), plus ``algorithm``, ``frames`` (0 for a heuristic),
        ``checkpoint``, ``method`` (``marl_uav.algorithms.methods.method_of`` of what is
        evaluated, on the scenario it is evaluated on), ``size`` (``size_record``: the sizes
        evaluated at and trained on, and ``zero_shot``), ``scenario`` (its name),
        ``scenario_config`` (every scenario value, command-line overrides applied),
        ``seed`` and ``gif`` (the GIF's path or ``None``).
    """
    from marl_uav.console.progress import plain_torchrl_log
    from marl_uav.training.episodes import evaluate
    from marl_uav.training.gif import save_episode_gif

    plain_torchrl_log()  # TorchRL is imported: no ANSI codes in logs
    started = time.perf_counter()
    cfg = OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    try:  # a bad option or source: ConfigError, one line on the command line (marl_uav.console.cli)
        options = _options(cfg)
        load_plugins(options.plugins)
        device = resolve_device(options.device)
        algo, scenario, source = algorithm_to_evaluate(cfg, options, device, overrides)
    except (ValueError, KeyError) as err:
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(err.args[0] if err.args else str(err)) from err

    log.info(
        "evaluating %s (%s) on scenario '%s': %d episodes, seed %d",
        algo.name,
        source["checkpoint"] or getattr(algo, "description", "heuristic"),
        scenario.name,
        options.episodes,
        options.seed,
    )
    size = source["size"]
    if size["zero_shot"]:
        log.info(
            "zero-shot size: n_uav=%d, n_sn=%d, not a trained size (trained at n_uav=%d, "
            "n_sn=%d; the policy is size-free)",
            *(size[k] for k in ("n_uav", "n_sn", "trained_n_uav", "trained_n_sn")),
        )
    # The policy as trained (a learner's TorchRL module), on the env it trains on.
    metrics = evaluate(
        algo,
        scenario,
        episodes=options.episodes,
        seed=options.seed,
        device=device,
        progress=options.progress,
    )
    result: dict[str, Any] = {
        "algorithm": algo.name,
        **source,
        "scenario": scenario.name,
        # every value, so that scenario.KEY=VALUE overrides (a layout, a size) are on record
        "scenario_config": asdict(scenario),
        "seed": options.seed,
        **metrics,
        "gif": None,
    }
    if options.gif:
        # A fresh policy object (evaluation_policy builds one): the random heuristic would
        # otherwise continue its stream, the planner its warm start.
        path = save_episode_gif(
            run_dir / GIF,
            scenario,
            algo,
            seed=options.seed,
            fps=options.gif_fps,
            max_steps=options.gif_steps,
            dpi=options.gif_dpi,
            device=device,
            progress=options.progress,
        )
        result["gif"] = str(path)
    (run_dir / EVALUATION).write_text(json.dumps(result, indent=2))
    # The last line, with or without a terminal: the headline and where the files are.
    log.info(
        "done: %s (%s frames), %d episodes at n_uav=%d, n_sn=%d%s in %.1f s: AoI %.3f, "
        "energy %.2f kJ, return %.2f (q_fraction %.3f, coverage %.3f); run directory %s",
        algo.name,
        f"{source['frames']:,}",
        options.episodes,
        size["n_uav"],
        size["n_sn"],
        " (zero-shot)" if size["zero_shot"] else "",
        time.perf_counter() - started,
        *(result[k] for k in ("time_avg_aoi", "energy_kj", "return_mean", "q_fraction")),
        result["coverage"],
        run_dir,
    )
    return result


register_configs()
ConfigStore.instance().store(name="base_evaluate", node=EvaluateConfig)
if not OmegaConf.has_resolver("marl_uav_eval_name"):
    # The run directory's name: the algorithm, else the policy export, else the checkpoint.
    OmegaConf.register_new_resolver(
        "marl_uav_eval_name", lambda *names: next((n for n in names if n), None)
    )


# An absolute path: the console script imports this module instead of running it as a file.
@hydra.main(config_path=str(conf_dir()), config_name="evaluate", version_base="1.3")
def app(cfg: DictConfig) -> float:
    """The Hydra app: evaluate what ``cfg`` names into Hydra's run directory."""
    hydra_cfg = HydraConfig.get()
    with one_line_errors("evaluate"):
        result = run_evaluation(cfg, Path(hydra_cfg.runtime.output_dir), hydra_cfg.overrides.task)
    # The returned value is what Hydra sweepers optimise.
    return float(result.get("time_avg_aoi", math.nan))


def main() -> None:
    """``python -m marl_uav.evaluate``: the curated ``--help``, the checks, then the app."""
    if not handle_command_line("evaluate"):
        app()


if __name__ == "__main__":
    main()
