"""Typed config schemas of the Hydra apps, registered in Hydra's ConfigStore.

The yaml files under ``conf/`` hold the values; these dataclasses hold the types and the
checks. ``validate_config`` turns a composed ``DictConfig`` into these objects, so a bad
value fails before any training with a message naming the key and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from marl_uav.core.config import ScenarioConfig, make_scenario

ENCODERS = ("tla", "mlp")
# algorithm.compile=null compiles runs with at least this many planned gradient steps: the
# compiled step saves ~25 % of a 30-50 ms update on 1 thread and costs 0.5-1 min to build.
COMPILE_AUTO_UPDATES = 10_000
BACKENDS = ("native", "pettingzoo")
LOGGERS = ("csv", "tensorboard", "wandb")


def _positive(section: str, key: str, value: float, allow_zero: bool = False) -> None:
    ok = value >= 0 if allow_zero else value > 0
    if isinstance(value, bool) or not math.isfinite(value) or not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{section}.{key} must be {bound}, got {value!r}")


def _choice(section: str, key: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{section}.{key} must be one of {list(allowed)}, got {value!r}")


@dataclass
class EnvConfig:
    """How the training environments are built."""

    num_envs: int = 16
    backend: str = "native"

    def __post_init__(self) -> None:
        _positive("env", "num_envs", self.num_envs)
        _choice("env", "backend", self.backend, BACKENDS)


@dataclass
class ModelConfig:
    """Networks: the encoder (SAC-TLA's temporal one or an MLP) and the heads."""

    encoder: str = "tla"
    window: int = 8
    hidden_size: int = 64
    layer_norm: bool = True
    attention: bool = True
    shared_encoder: bool = True
    mlp_hidden: list[int] = field(default_factory=lambda: [256, 256])
    actor_hidden: list[int] = field(default_factory=lambda: [256, 256])
    critic_hidden: list[int] = field(default_factory=lambda: [256, 256])
    # LayerNorm before each hidden activation of the Q heads (RLPD, BRO); not PPO's value.
    # conf/model/tla.yaml turns it on (it took SAC-TLA past greedy, README); off here so a
    # config saved before the key existed rebuilds the plain heads its checkpoint holds.
    critic_layer_norm: bool = False
    activation: str = "relu"
    centralised_critic: bool = False
    agent_id: bool = False
    compile: bool = False

    @property
    def uses_shared_encoder(self) -> bool:
        """One TLA encoder under actor and critic(s)? Not with a centralised critic: it reads
        the state, not the embedding, so nothing would train a shared encoder."""
        return self.shared_encoder and self.encoder == "tla" and not self.centralised_critic

    def __post_init__(self) -> None:
        _choice("model", "encoder", self.encoder, ENCODERS)
        if self.compile and not self.uses_shared_encoder:
            raise ValueError(
                "model.compile=true compiles the shared TLA encoder: it needs model.encoder=tla, "
                f"model.shared_encoder=true and model.centralised_critic=false (got encoder="
                f"{self.encoder}, shared_encoder={self.shared_encoder}, "
                f"centralised_critic={self.centralised_critic})"
            )
        _positive("model", "window", self.window)
        _positive("model", "hidden_size", self.hidden_size)
        if self.encoder == "mlp" and self.window != 1:
            raise ValueError(
                f"model.window must be 1 with model.encoder=mlp (got {self.window}); "
                "use model=tla for a temporal window"
            )
        for key in ("mlp_hidden", "actor_hidden", "critic_hidden"):
            for size in getattr(self, key):
                _positive("model", key, size)
        _choice(
            "model", "activation", self.activation,
            ("relu", "elu", "tanh", "silu", "gelu", "leaky_relu"),
        )  # fmt: skip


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
            "total_frames", "frames_per_batch", "eval_every_frames", "eval_episodes",
            "final_eval_episodes",
        ):  # fmt: skip
            _positive("trainer", key, getattr(self, key))
        _positive("trainer", "init_random_frames", self.init_random_frames, allow_zero=True)
        _positive("trainer", "checkpoint_every_frames", self.checkpoint_every_frames)
        if self.max_wall_seconds is not None:
            _positive("trainer", "max_wall_seconds", self.max_wall_seconds)
        if self.num_threads is not None:
            _positive("trainer", "num_threads", self.num_threads)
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
        _choice("logger", "backend", self.backend, LOGGERS)


@dataclass
class AlgorithmConfig:
    """Fields every algorithm has; each algorithm extends it (see ``marl_uav.algorithms``)."""

    name: str = MISSING
    gamma: float = 0.99
    lr: float = 3e-4
    max_grad_norm: float | None = 10.0
    # torch.compile the whole gradient step; null: auto, on when the run plans at least
    # COMPILE_AUTO_UPDATES gradient steps (the compilation, ~0.5-1 min, then pays back)
    compile: bool | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"algorithm.gamma must be in (0, 1], got {self.gamma!r}")
        _positive("algorithm", "lr", self.lr)
        if self.max_grad_norm is not None:
            _positive("algorithm", "max_grad_norm", self.max_grad_norm)


@dataclass
class TrainConfig:
    """The whole ``marl_uav.train`` config (``conf/config.yaml``)."""

    seed: int = 0
    device: str = "auto"
    resume: bool = False
    checkpoint: str | None = None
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
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device={device!r} asked for, but CUDA is not available; use auto or cpu")
    if not (device == "cpu" or device.startswith("cuda")):
        raise ValueError(f"device must be 'auto', 'cpu' or 'cuda[:N]', got {device!r}")
    return device


def _section(schema: type, cfg: Any, name: str) -> Any:
    """Merge ``cfg`` into ``schema`` (unknown keys and wrong types fail) and build the object."""
    from omegaconf.errors import OmegaConfBaseException

    try:
        merged = OmegaConf.merge(OmegaConf.structured(schema), cfg)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as err:
        raise ValueError(f"bad value in '{name}': {err.msg}") from None


def validate_config(cfg: DictConfig | dict[str, Any]) -> Settings:
    """Check a composed config and return typed objects.

    Raises:
        ValueError: a bad value, an unknown key or an unknown algorithm (the key is named).
    """
    from marl_uav.algorithms import get_algorithm, registered_algorithms

    cfg = OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg
    algo_cfg = cfg.get("algorithm")
    if algo_cfg is None or "name" not in algo_cfg:
        raise ValueError(f"algorithm must be chosen; allowed: {registered_algorithms()}")
    name = algo_cfg["name"]
    try:
        spec = get_algorithm(name)
    except KeyError as err:
        raise ValueError(str(err.args[0])) from None
    scenario = cfg.get("scenario") or {}
    scenario = make_scenario(OmegaConf.to_container(scenario, resolve=True))
    return Settings(
        seed=int(cfg.get("seed", 0)),
        device=resolve_device(str(cfg.get("device", "auto"))),
        resume=bool(cfg.get("resume", False)),
        checkpoint=cfg.get("checkpoint"),
        scenario=scenario,
        env=_section(EnvConfig, cfg.get("env", {}), "env"),
        model=_section(ModelConfig, cfg.get("model", {}), "model"),
        trainer=_section(TrainerConfig, cfg.get("trainer", {}), "trainer"),
        logger=_section(LoggerConfig, cfg.get("logger", {}), "logger"),
        algorithm=_section(spec.config_class, algo_cfg, "algorithm"),
    )


def resolve_compile(settings: Settings) -> bool:
    """``algorithm.compile``, with null (auto) decided from the run's planned updates."""
    algo = settings.algorithm
    if algo.compile is not None:
        return bool(algo.compile)
    utd = getattr(algo, "utd_ratio", None)  # off-policy algorithms only
    return utd is not None and settings.trainer.total_frames * utd >= COMPILE_AUTO_UPDATES


def register_configs() -> None:
    """Register the schemas in Hydra's ConfigStore (the yaml files name them as defaults)."""

    cs = ConfigStore.instance()
    cs.store(name="base_config", node=TrainConfig)
    cs.store(group="scenario", name="base_scenario", node=ScenarioConfig)
    cs.store(group="env", name="base_env", node=EnvConfig)
    cs.store(group="model", name="base_model", node=ModelConfig)
    cs.store(group="trainer", name="base_trainer", node=TrainerConfig)
    cs.store(group="logger", name="base_logger", node=LoggerConfig)
    # The algorithm schemas are stored by ``register_algorithm``; importing the package
    # registers the built-in ones.
    import marl_uav.algorithms  # noqa: F401
