"""Typed config schemas of the training app, registered in Hydra's ConfigStore.

The yaml files under ``conf/`` hold the values; these dataclasses hold the types and the
checks (the algorithm and model schemas are the algorithms' own, ``marl_uav.algorithms``).
``validate_config`` turns a composed ``DictConfig`` into these objects, so a bad value fails
before any training with a message naming the key and what is allowed. ``compose_config``
composes ``conf/`` in-process (tests, benchmarks, scripts).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import torch
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

import marl_uav.algorithms  # noqa: F401  registers the built-in algorithms' schemas
from marl_uav.algorithms import get_algorithm, registered_algorithms
from marl_uav.algorithms.config import AlgorithmConfig, ModelConfig
from marl_uav.checks import ConfigError, check_choice, check_positive
from marl_uav.console.cli import register_resolvers
from marl_uav.console.plugins import load_entry_points
from marl_uav.core.config import ScenarioConfig, conf_dir, make_scenario
from marl_uav.envs import BACKENDS

# algorithm.compile=null compiles runs with at least this many planned gradient steps: the
# compiled step saves ~25 % of a 30-50 ms update on 1 thread and costs 0.5-1 min to build.
COMPILE_AUTO_UPDATES = 10_000
LOGGERS = ("csv", "tensorboard", "wandb")
# The largest seed numpy's global RNG takes (``np.random.seed``).
MAX_SEED = 2**32 - 1
# The key of a run's config (config.yaml, checkpoints, exports) naming the plugin module that
# registered its algorithm; absent for a built-in one.
ALGORITHM_PLUGIN = "algorithm_plugin"


@dataclass
class EnvConfig:
    """How the training environments are built."""

    num_envs: int = 16
    backend: str = "native"

    def __post_init__(self) -> None:
        check_positive("env", "num_envs", self.num_envs)
        check_choice("env", "backend", self.backend, BACKENDS)


@dataclass
class TrainerConfig:
    """Budget and cadence of the training loop (frames count env steps, all envs together)."""

    total_frames: int = 200_000
    frames_per_batch: int = 1_600
    init_random_frames: int = 5_000
    eval_every_frames: int = 20_000
    eval_episodes: int = 8
    eval_seed: int = 12345
    # The final evaluation (evaluation.json): held-out episodes whose starts come from a
    # seed used neither in training (seed, seed + frames) nor by the periodic evaluation.
    final_eval_episodes: int = 64
    final_eval_seed: int = 999
    checkpoint_every_frames: int = 20_000
    max_wall_seconds: float | None = None
    progress: bool = True
    gif: bool = False
    num_threads: int | None = None

    def __post_init__(self) -> None:
        for key in (
            "total_frames",
            "frames_per_batch",
            "eval_every_frames",
            "eval_episodes",
            "final_eval_episodes",
        ):
            check_positive("trainer", key, getattr(self, key))
        check_positive("trainer", "init_random_frames", self.init_random_frames, allow_zero=True)
        check_positive("trainer", "checkpoint_every_frames", self.checkpoint_every_frames)
        if self.max_wall_seconds is not None:
            check_positive("trainer", "max_wall_seconds", self.max_wall_seconds)
        if self.num_threads is not None:
            check_positive("trainer", "num_threads", self.num_threads)
        if self.final_eval_seed == self.eval_seed:
            raise ValueError(
                "trainer.final_eval_seed must differ from trainer.eval_seed (held-out "
                f"episodes), got {self.final_eval_seed} for both"
            )


@dataclass
class LoggerConfig:
    """TorchRL logger beside ``metrics.csv``: ``csv``, ``tensorboard`` or ``wandb``."""

    backend: str = "csv"
    project: str = "marl-uav"
    wandb_mode: str = "offline"

    def __post_init__(self) -> None:
        check_choice("logger", "backend", self.backend, LOGGERS)


@dataclass
class TrainConfig:
    """The whole ``marl_uav.train`` config (``conf/config.yaml``)."""

    seed: int = 0
    device: str = "auto"
    resume: bool = False
    checkpoint: str | None = None
    # modules to import first, which register algorithms from outside marl_uav
    plugins: list[str] = field(default_factory=list)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    # Typed by the algorithm's own dataclass in validate_config (the registry knows it).
    algorithm: Any = MISSING


@dataclass
class Settings:
    """The validated pieces of a run, as typed objects."""

    seed: int
    device: str
    resume: bool
    checkpoint: str | None
    scenario: ScenarioConfig
    env: EnvConfig
    model: ModelConfig
    trainer: TrainerConfig
    logger: LoggerConfig
    algorithm: AlgorithmConfig


def resolve_device(device: str) -> str:
    """``auto`` is CUDA when present, else CPU."""
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device={device!r} asked for, but CUDA is not available; use auto or cpu")
    if not (device == "cpu" or device.startswith("cuda")):
        raise ValueError(f"device must be 'auto', 'cpu' or 'cuda[:N]', got {device!r}")
    return device


def _section(schema: type, cfg: Any, name: str) -> Any:
    """Merge ``cfg`` into ``schema`` (unknown keys and wrong types fail) and build the object."""
    try:
        if isinstance(cfg, DictConfig):  # interpolations into other sections (env=batched's)
            cfg = OmegaConf.to_container(cfg, resolve=True)
        merged = OmegaConf.merge(OmegaConf.structured(schema), cfg)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as err:
        raise ValueError(f"bad value in '{name}': {err.msg}") from None


def validate_config(cfg: DictConfig | dict[str, Any]) -> Settings:
    """Check a composed config and return typed objects.

    Raises:
        ConfigError: a bad value, an unknown key or an unknown algorithm (the key is named).
    """
    try:
        return _validate(OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg)
    except (ValueError, KeyError) as err:  # the schemas' checks: the message names the key
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(err.args[0] if err.args else str(err)) from err


def _validate(cfg: DictConfig) -> Settings:
    algo_cfg = cfg.get("algorithm")
    if algo_cfg is None or "name" not in algo_cfg:
        raise ValueError(f"algorithm must be chosen; allowed: {registered_algorithms()}")
    name = algo_cfg["name"]
    try:
        # A run's record names the plugin module of an outside algorithm, never imported here.
        spec = get_algorithm(name, plugin=cfg.get(ALGORITHM_PLUGIN))
    except KeyError as err:
        raise ValueError(str(err.args[0])) from None
    scenario = cfg.get("scenario") or {}
    scenario = make_scenario(OmegaConf.to_container(scenario, resolve=True))
    given = cfg.get("seed", 0)
    try:
        seed = int(given)
    except (TypeError, ValueError):
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {given!r}") from None
    # numpy's global seed (set before anything is written) takes 0 <= seed < 2**32 only.
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {given!r}")
    model = _section(ModelConfig, cfg.get("model", {}), "model")
    check_size_choices(name, spec.builder, model, scenario)
    return Settings(
        seed=seed,
        device=resolve_device(str(cfg.get("device", "auto"))),
        resume=bool(cfg.get("resume", False)),
        checkpoint=cfg.get("checkpoint"),
        scenario=scenario,
        env=_section(EnvConfig, cfg.get("env", {}), "env"),
        model=model,
        trainer=_section(TrainerConfig, cfg.get("trainer", {}), "trainer"),
        logger=_section(LoggerConfig, cfg.get("logger", {}), "logger"),
        algorithm=_section(spec.config_class, algo_cfg, "algorithm"),
    )


def check_size_choices(name: str, builder: type, model: ModelConfig, scenario: Any) -> None:
    """Refuse ``scenario.n_uav_choices`` / ``n_sn_choices`` (training across sizes) for an
    algorithm that does not declare ``Capabilities.any_size`` and for networks sized by
    ``n_uav`` or ``n_sn``.

    Raises:
        ConfigError: one line naming the algorithm or the model keys, and the scenario key.
    """
    if not scenario.draws_sizes:
        return
    key = "n_uav_choices" if scenario.n_uav_choices is not None else "n_sn_choices"
    if not builder.capabilities.any_size:
        able = [
            n for n in registered_algorithms() if get_algorithm(n).builder.capabilities.any_size
        ]
        raise ConfigError(
            f"algorithm {name!r} cannot train across sizes (scenario.{key}); those that can: "
            f"{able} (off-policy replay learners keep no per-size memory yet)"
        )
    if model.obs_encoder != "set" or model.agent_id:
        raise ConfigError(
            f"scenario.{key} needs size-free networks: model.obs_encoder=set and "
            f"model.agent_id=false (got model.obs_encoder={model.obs_encoder}, "
            f"model.agent_id={str(model.agent_id).lower()}); a flat encoder is sized by "
            "n_uav and n_sn"
        )


# Below this many bytes the simulator's tensors are not compared with the free memory.
CHECKED_BYTES = 2**30


def available_memory(device: str) -> int | None:
    """Bytes free for new tensors on ``device``: the GPU's free memory, or the host's
    ``MemAvailable`` (less under a cgroup limit); ``None`` where neither can be read."""
    if device.startswith("cuda"):
        return int(torch.cuda.mem_get_info(torch.device(device))[0])
    if device != "cpu":
        return None
    sizes = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                sizes.append(int(line.split()[1]) * 1024)
        cgroup = Path("/sys/fs/cgroup")
        limit = (cgroup / "memory.max").read_text().strip()
        if limit != "max":  # its usage counts page cache, which is given back on demand
            stat = dict(line.split() for line in (cgroup / "memory.stat").read_text().splitlines())
            used = int((cgroup / "memory.current").read_text()) - int(stat.get("inactive_file", 0))
            sizes.append(int(limit) - used)
    except (OSError, ValueError):
        pass
    return min(sizes) if sizes else None


def check_memory(scenario: ScenarioConfig, envs: dict[str, int], device: str) -> None:
    """Refuse a scenario whose simulator cannot fit in the free memory of ``device``, before
    anything is allocated or written: ``simulator_bytes`` (a lower bound) for the most
    environments stepped at once.

    Args:
        scenario: the scenario to simulate.
        envs: the numbers of environments stepped at once, by the key that sets each
            (``{"env.num_envs": 16, "trainer.final_eval_episodes": 64}``).
        device: where they are stepped.

    Raises:
        ConfigError: the keys that set the sizes, the GiB needed and the GiB free.
    """
    from marl_uav.core.simulator import simulator_bytes

    key = max(envs, key=envs.get)
    needed = simulator_bytes(scenario, envs[key])
    if needed < CHECKED_BYTES:
        return
    free = available_memory(device)
    if free is None or needed <= free:
        return
    raise ConfigError(
        f"scenario.n_uav={scenario.n_uav}, scenario.n_sn={scenario.n_sn} and {key}={envs[key]} "
        f"need at least {needed / 2**30:,.1f} GiB for the simulator's (B, N_UAV, N_UAV) and "
        f"(B, N_UAV, N_SN) tensors and observations, but {free / 2**30:,.1f} GiB is free on "
        f"{device}; lower scenario.n_uav, scenario.n_sn or {key}"
    )


def check_run_memory(settings: Settings) -> None:
    """``check_memory`` for a training run: its training envs and its evaluations' episodes."""
    trainer = settings.trainer
    envs = {
        "env.num_envs": settings.env.num_envs,
        "trainer.eval_episodes": trainer.eval_episodes,
        "trainer.final_eval_episodes": trainer.final_eval_episodes,
    }
    check_memory(settings.scenario, envs, settings.device)
    if settings.scenario.draws_sizes:  # every size the training envs may be drawn at
        for n_uav, n_sn in settings.scenario.size_choices():
            sized = settings.scenario.at_size(n_uav, n_sn)
            check_memory(sized, {"env.num_envs": settings.env.num_envs}, settings.device)


def resolve_compile(settings: Settings) -> bool:
    """``algorithm.compile``, with null (auto) decided from the run's planned updates."""
    algo = settings.algorithm
    if algo.compile is not None:
        return bool(algo.compile)
    utd = getattr(algo, "utd_ratio", None)  # off-policy algorithms only
    return utd is not None and settings.trainer.total_frames * utd >= COMPILE_AUTO_UPDATES


def hydra_record_dir(output_dir: str | None) -> str:
    """Where Hydra writes its record of a launch (``hydra.output_subdir``, relative to the run).

    ``.hydra`` for a new run directory. A relaunch into one that has a record already (a
    resumed run, or a finished sweep job that ``resume=true`` skips) writes into
    ``.hydra/relaunch-<UTC time>`` instead, so the first launch's record stays as it was.
    """
    if output_dir and (Path(output_dir) / ".hydra" / "config.yaml").exists():
        return f".hydra/relaunch-{datetime.now(timezone.utc):%Y%m%dT%H%M%S%fZ}"
    return ".hydra"


# env=batched's rollouts: every environment runs at least this many slots per batch.
ROLLOUT_SLOTS = 32


def rollout_envs(frames_per_batch: int | str, slots: int = ROLLOUT_SLOTS) -> int:
    """``env=batched``'s ``num_envs``: the most environments whose rollouts of at least
    ``slots`` slots make up ``frames_per_batch`` exactly (a divisor of it, so the collector
    neither rounds the batch up nor warns): 1,024 for 32,768 frames, 5 for 200."""
    frames = int(frames_per_batch)
    check_positive("trainer", "frames_per_batch", frames)
    most = max(1, frames // slots)
    return max(n for n in range(1, most + 1) if frames % n == 0)


def register_configs() -> None:
    """Register the schemas in Hydra's ConfigStore (the yaml files name them as defaults),
    and the ``marl_uav_hydra_record`` resolver that ``conf/config.yaml`` uses."""

    if not OmegaConf.has_resolver("marl_uav_hydra_record"):
        OmegaConf.register_new_resolver("marl_uav_hydra_record", hydra_record_dir)
    if not OmegaConf.has_resolver("marl_uav_rollout_envs"):
        OmegaConf.register_new_resolver("marl_uav_rollout_envs", rollout_envs)
    register_resolvers()  # the --help templates' (conf/hydra/help)
    load_entry_points()  # installed algorithms' schemas, before anything composes
    cs = ConfigStore.instance()
    cs.store(name="base_config", node=TrainConfig)
    cs.store(group="scenario", name="base_scenario", node=ScenarioConfig)
    cs.store(group="env", name="base_env", node=EnvConfig)
    cs.store(group="model", name="base_model", node=ModelConfig)
    cs.store(group="trainer", name="base_trainer", node=TrainerConfig)
    cs.store(group="logger", name="base_logger", node=LoggerConfig)
    # The algorithm schemas are stored by ``register_algorithm`` (importing
    # ``marl_uav.algorithms``, above, registers the built-in ones).


def compose_config(
    overrides: list[str] | None = None,
    config_name: str = "config",
    return_hydra_config: bool = False,
) -> DictConfig:
    """A config of ``conf/`` composed in-process, as the command line would compose it.

    Args:
        overrides: Hydra overrides, e.g. ``["algorithm=sac", "scenario=small"]``.
        config_name: ``config`` (``marl_uav.train``) or ``evaluate`` (``marl_uav.evaluate``,
            whose schema importing that module registers).
        return_hydra_config: also compose the ``hydra`` node (sweeps, launchers).
    """
    register_configs()
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        return compose(
            config_name, overrides=list(overrides or []), return_hydra_config=return_hydra_config
        )
