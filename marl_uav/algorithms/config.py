"""Typed configs every algorithm shares: ``AlgorithmConfig`` (extended by each algorithm's
own dataclass) and ``ModelConfig`` (the ``model`` group: encoder and heads).

The yaml files under ``conf/algorithm`` and ``conf/model`` hold the values; these
dataclasses hold the types and the checks, so a bad value fails at start-up naming its key.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from omegaconf import MISSING

from marl_uav.checks import check_choice, check_positive
from marl_uav.models.encoders import ACTIVATIONS
from marl_uav.policies.labeller import PlannerSettings
from marl_uav.policies.mppi import check_planner_settings

ENCODERS = ("tla", "mlp")
OBS_ENCODERS = ("flat", "set")
SET_POOLINGS = ("attention", "deepsets")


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
    # Every conf/model/*.yaml sets it (tla, mlp_ln: on; the others off): that is where a
    # run's value comes from (tests/test_config.py). This default only fills configs saved
    # before the key existed, whose checkpoints hold the plain heads.
    critic_layer_norm: bool = False
    activation: str = "relu"
    centralised_critic: bool = False
    agent_id: bool = False
    compile: bool = False
    # How one observation is read: flat (today's vector, sized by n_sn and n_uav) or set
    # (marl_uav.models.set_encoder: own state + set of UAVs + set of SNs, order- and
    # count-independent, so a checkpoint runs on other layouts and sizes)
    obs_encoder: str = "flat"
    # set encoder: size of every per-element embedding
    set_embed_dim: int = 32
    # set encoder: attention pooling with the own state as the query, or deepsets (mean+max)
    set_pooling: str = "attention"

    @property
    def any_size(self) -> bool:
        """Do the networks take any ``n_sn`` and ``n_uav``? Only with the set encoder, a
        decentralised critic and no agent one-hot (the state and the one-hot are sized)."""
        return self.policy_any_size and not self.centralised_critic

    @property
    def policy_any_size(self) -> bool:
        """Does the policy alone (what an export keeps) take any ``n_sn`` and ``n_uav``? With
        the set encoder and no agent one-hot: the critic, centralised or not, is not in it."""
        return self.obs_encoder == "set" and not self.agent_id

    @property
    def uses_shared_encoder(self) -> bool:
        """One TLA encoder under actor and critic(s)? Not with a centralised critic: it reads
        the state, not the embedding, so nothing would train a shared encoder."""
        return self.shared_encoder and self.encoder == "tla" and not self.centralised_critic

    def __post_init__(self) -> None:
        check_choice("model", "encoder", self.encoder, ENCODERS)
        check_choice("model", "obs_encoder", self.obs_encoder, OBS_ENCODERS)
        check_choice("model", "set_pooling", self.set_pooling, SET_POOLINGS)
        check_positive("model", "set_embed_dim", self.set_embed_dim)
        if self.compile and not self.uses_shared_encoder:
            raise ValueError(
                "model.compile=true compiles the shared TLA encoder: it needs model.encoder=tla, "
                f"model.shared_encoder=true and model.centralised_critic=false (got encoder="
                f"{self.encoder}, shared_encoder={self.shared_encoder}, "
                f"centralised_critic={self.centralised_critic})"
            )
        check_positive("model", "window", self.window)
        check_positive("model", "hidden_size", self.hidden_size)
        if self.encoder == "mlp" and self.window != 1:
            raise ValueError(
                f"model.window must be 1 with model.encoder=mlp (got {self.window}); "
                "use model=tla for a temporal window"
            )
        for key in ("mlp_hidden", "actor_hidden", "critic_hidden"):
            for size in getattr(self, key):
                check_positive("model", key, size)
        check_choice("model", "activation", self.activation, tuple(ACTIVATIONS))


@dataclass
class AlgorithmConfig:
    """Fields every algorithm has; each algorithm extends it (see ``marl_uav.algorithms``)."""

    name: str = MISSING
    gamma: float = 0.99
    lr: float = 3e-4
    max_grad_norm: float | None = 10.0
    # torch.compile the whole gradient step; null: auto, on when the run plans enough
    # gradient steps (marl_uav.training.config.resolve_compile; the compilation, ~0.5-1 min,
    # then pays back)
    compile: bool | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"algorithm.gamma must be in (0, 1], got {self.gamma!r}")
        check_positive("algorithm", "lr", self.lr)
        if self.max_grad_norm is not None:
            check_positive("algorithm", "max_grad_norm", self.max_grad_norm)


@dataclass
class PlannerConfig(AlgorithmConfig):
    """The MPPI planner's keys, for the algorithms that plan (``mppi``) or label (``dagger``).

    ``gamma`` is the discount of the planning return (1: the plain sum, like the episode
    return); ``seed`` seeds the planner's noise, apart from the run's seed of the episodes.
    """

    gamma: float = 1.0
    samples: int = 256
    horizon: int = 30
    iterations: int = 3
    temperature: float = 0.5
    noise_std: float = 0.3
    method: str = "mppi"
    elites: int = 16
    seed: int = 0
    num_threads: int | None = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        check_planner_settings(**dataclasses.asdict(self.planner_settings()), section="algorithm")
        if self.num_threads is not None and self.num_threads < 1:
            raise ValueError(f"algorithm.num_threads must be >= 1 or null, got {self.num_threads}")

    def planner_settings(self) -> PlannerSettings:
        """``MPPIPlanner``'s settings (its ``discount`` is ``gamma``)."""
        return PlannerSettings(
            samples=self.samples,
            horizon=self.horizon,
            iterations=self.iterations,
            temperature=self.temperature,
            noise_std=self.noise_std,
            discount=self.gamma,
            method=self.method,
            elites=self.elites,
        )
