"""PPO: on-policy clipped PPO (TorchRL's ``ClipPPOLoss``) with GAE, parameters shared by all UAVs.

Per collected ``(num_envs, T)`` batch: GAE writes ``ADVANTAGE``, ``VALUE_TARGET`` and
``STATE_VALUE`` (``marl_uav.envs.keys``) per agent (each agent's reward,
``done`` and ``terminated``: truncation still bootstraps); the batch is flattened to
``num_envs * T`` frames; then ``ppo_epochs`` passes over shuffled minibatches of
``minibatch_size`` frames (``PPO.samples``), one step of ``Algorithm``'s each (Adam, clipped
gradient norm). Nothing is kept between batches, so every update uses data of the policy it
updates.

The policy is a ``ProbabilisticActor`` (``TanhNormal``) that writes its log-prob to
``LOG_PROB``, ClipPPOLoss's ``sample_log_prob``. With ``model=tla`` both the
policy and the value read the observation window; ``model.shared_encoder=true`` gives them
one TLA trunk trained by the whole PPO loss, ``false`` one encoder each (see
``build_actor_critic``). ``model.centralised_critic=true`` makes the value a function of the
global state (MAPPO).

The trainer's ``init_random_frames`` are uniform random actions: not this policy's, so PPO
skips those batches (set ``trainer.init_random_frames=0`` not to collect them at all).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs import EnvBase
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from marl_uav.algorithms.actor_critic import ActorCritic, build_actor_critic
from marl_uav.algorithms.base import GROUP_KEYS, Algorithm, Losses
from marl_uav.algorithms.capabilities import BuildContext, Capabilities
from marl_uav.algorithms.config import AlgorithmConfig, ModelConfig
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.checks import check_choice, check_positive
from marl_uav.core.config import ScenarioConfig
from marl_uav.envs.keys import (
    ACTION,
    ADVANTAGE,
    LOG_PROB,
    NORMALISED_VALUE,
    NORMALISED_VALUE_TARGET,
    REWARD,
    SCALE,
    STATE_VALUE,
    VALUE_TARGET,
)
from marl_uav.models.value_norm import ValueNorm


@dataclass
class PPOConfig(AlgorithmConfig):
    """PPO hyperparameters (the defaults are the tuned ones, docs/tuning.md "PPO")."""

    # discount factor (the off-policy algorithms' 0.95; 0.99 learned far slower here)
    gamma: float = 0.95
    # GAE's lambda
    gae_lambda: float = 0.95
    # PPO's ratio clipping epsilon
    clip_epsilon: float = 0.2
    # weight of the entropy bonus
    entropy_coef: float = 0.01
    # weight of the value loss
    critic_coef: float = 0.5
    # value loss: l2, l1 or smooth_l1
    critic_loss: str = "smooth_l1"
    # standardise the advantage per minibatch (each agent separately)
    normalize_advantage: bool = True
    # passes over each collected batch
    ppo_epochs: int = 20
    # env frames (each holds every agent) per minibatch
    minibatch_size: int = 400
    # rewards are multiplied by this before GAE (value scale, as the off-policy
    # algorithms' reward_scale); metrics keep the env's
    reward_scale: float = 0.1
    # normalise the value targets by their running mean and std (MAPPO's ValueNorm): the
    # value network learns targets of unit scale, GAE reads it in the reward's units
    value_norm: bool = False
    # decay of ValueNorm's running moments per collected batch (debiased, as MAPPO's)
    value_norm_decay: float = 0.99

    # ppo runs eager (its tuned runs did); mappo and ippo compile the gradient step
    compilable: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.compile and not self.compilable:
            raise ValueError(
                "algorithm.compile=true compiles the gradient step of sac, sac_tla, "
                "sac_critic_ln, td3, tqc, masac, mappo and ippo; PPO runs eager: leave it "
                "null or false"
            )
        if not 0.0 < self.value_norm_decay < 1.0:
            raise ValueError(
                f"algorithm.value_norm_decay must be in (0, 1), got {self.value_norm_decay!r}"
            )
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(f"algorithm.gae_lambda must be in [0, 1], got {self.gae_lambda!r}")
        check_positive("algorithm", "clip_epsilon", self.clip_epsilon)
        check_positive("algorithm", "entropy_coef", self.entropy_coef, allow_zero=True)
        check_positive("algorithm", "critic_coef", self.critic_coef)
        check_choice("algorithm", "critic_loss", self.critic_loss, ("l2", "l1", "smooth_l1"))
        check_positive("algorithm", "ppo_epochs", self.ppo_epochs)
        check_positive("algorithm", "minibatch_size", self.minibatch_size)
        check_positive("algorithm", "reward_scale", self.reward_scale)


@register_algorithm("ppo", PPOConfig)
class PPO(Algorithm):
    """Clipped PPO with GAE; one network set shared by all UAVs (IPPO, or MAPPO with a
    centralised critic)."""

    # Learns from its own rollouts: no random warm-up (random actions have no log-probs).
    # Each batch is used once, so a batch of any size (one size a batch) trains it.
    capabilities: ClassVar[Capabilities] = Capabilities(
        on_policy=True, random_warmup=False, any_size=True
    )
    # Its logged means were sums of Python floats (float64): kept, so the numbers repeat.
    metric_dtype: ClassVar[torch.dtype] = torch.float64
    loss_keys: ClassVar[tuple[str, ...]] = ("loss_objective", "loss_critic", "loss_entropy")

    def __init__(
        self,
        cfg: PPOConfig,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: EnvBase,
        device: str | torch.device,
        *,
        context: BuildContext | None = None,
    ) -> None:
        super().__init__(cfg, model, scenario, env, device, context=context)
        self.check_model(model)
        action_spec = env.full_action_spec[ACTION]
        value_key, target_key = STATE_VALUE, VALUE_TARGET
        if cfg.value_norm:
            # The value network writes NORMALISED_VALUE, ValueNorm turns it into STATE_VALUE
            # for GAE; the loss compares the network's own output with normalised targets.
            value_key, target_key = NORMALISED_VALUE, NORMALISED_VALUE_TARGET
        self.nets: ActorCritic = build_actor_critic(
            model, scenario, action_spec, device, value_key=value_key
        )
        if model.compile:
            self.nets.encoder.module.compile()  # the shared trunk (the config checks it exists)
        self.value_norm: ValueNorm | None = None
        if cfg.value_norm:
            self.value_norm = ValueNorm(decay=cfg.value_norm_decay).to(self.device)
            self.nets.value = normalised_value(self.nets.value, self.value_norm)
        # functional=False: the modules are used as they are, so a trunk shared by the
        # policy and the value is one set of parameters trained by both losses.
        self.loss = ClipPPOLoss(
            self.nets.policy,
            self.nets.value,
            clip_epsilon=cfg.clip_epsilon,
            entropy_coeff=cfg.entropy_coef,
            critic_coeff=cfg.critic_coef,
            loss_critic_type=cfg.critic_loss,
            normalize_advantage=cfg.normalize_advantage,
            normalize_advantage_exclude_dims=(-2,),  # the agent dimension of (..., U, 1)
            functional=False,
        )
        group = {k: v for k, v in GROUP_KEYS.items() if k in ("reward", "done", "terminated")}
        self.loss.set_keys(
            action=ACTION,
            sample_log_prob=LOG_PROB,
            value=value_key,
            advantage=ADVANTAGE,
            value_target=target_key,
            **group,
        )
        self.gae = GAE(
            gamma=cfg.gamma,
            lmbda=cfg.gae_lambda,
            value_network=self.nets.value,
            average_gae=False,
            device=self.device,
        )
        self.gae.set_keys(
            value=STATE_VALUE, advantage=ADVANTAGE, value_target=VALUE_TARGET, **group
        )
        self.setup_optimizer()
        self.skipped_frames = 0

    @property
    def policy(self) -> TensorDictModule:
        return self.nets.policy

    def sized_modules(self) -> list[torch.nn.Module]:
        """The policy and the value (with GAE's and the loss's, the same modules)."""
        return [self.nets.policy, self.nets.value]

    def check_model(self, model: ModelConfig) -> None:
        """Refuse a model this variant cannot train (``mappo`` and ``ippo`` fix the critic)."""

    # ----------------------------------------------------------------- hooks
    @staticmethod
    def collected_by_policy(batch: TensorDictBase) -> bool:
        """Whether the policy acted in ``batch``: during the collector's random frames it
        is not called and its outputs are zero-filled (the policy's scale is always > 0)."""
        if LOG_PROB not in batch.keys(True) or SCALE not in batch.keys(True):
            return False
        return bool((batch.get(SCALE) > 0).all())

    def parameter_groups(self) -> list[dict[str, Any]]:
        return [{"params": list(self.loss.parameters())}]

    def samples(self, batch: TensorDictBase) -> Iterator[TensorDictBase]:
        """GAE on the whole batch, then ``ppo_epochs`` passes over shuffled minibatches of
        ``minibatch_size`` frames (nothing of a random-action batch)."""
        cfg: PPOConfig = self.cfg
        if not self.collected_by_policy(batch):
            if self.skipped_frames == 0:
                warnings.warn(
                    "PPO skips the trainer's random-action frames (not on-policy); set "
                    "trainer.init_random_frames=0 to not collect them",
                    stacklevel=3,
                )
            self.skipped_frames += batch.numel()
            return
        batch = batch.to(self.device)
        if cfg.reward_scale != 1.0:  # on a shallow copy: the caller's batch keeps its rewards
            key = ("next", *REWARD)
            batch = batch.clone(recurse=False)
            batch.set(key, batch.get(key) * cfg.reward_scale)
        with torch.no_grad():
            self.gae(batch)  # in place: advantage, value_target, state_value
            if self.value_norm is not None:
                # The moments first take this batch's targets (MAPPO's order), then normalise.
                target = batch.get(VALUE_TARGET)
                self.value_norm.update(target)
                batch.set(NORMALISED_VALUE_TARGET, self.value_norm.normalize(target))
        keys = (ADVANTAGE, VALUE_TARGET, NORMALISED_VALUE_TARGET)
        frames = batch.reshape(-1).select(*self.loss.in_keys, *keys, strict=False)
        n = frames.shape[0]
        for _ in range(cfg.ppo_epochs):
            for index in torch.randperm(n, device=self.device).split(cfg.minibatch_size):
                yield frames[index]

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        """The clipped PPO loss of a minibatch (objective, value and entropy terms)."""
        out = self.loss(sample)
        losses = {k: out[k] for k in self.loss_keys}
        extras = {}
        for key in ("entropy", "clip_fraction", "kl_approx", "explained_variance"):
            value = out.get(key, None)
            if value is not None:
                extras[key] = value.mean()
        return losses, extras

    # ----------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        return {
            "loss": self.loss.state_dict(),
            **super().state_dict(),
            "skipped_frames": self.skipped_frames,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.loss.load_state_dict(state["loss"])  # ValueNorm's moments are the value's buffers
        super().load_state_dict(state)
        self.skipped_frames = state["skipped_frames"]


def normalised_value(value: TensorDictModule, value_norm: ValueNorm) -> TensorDictSequential:
    """``value`` (writing ``NORMALISED_VALUE``), then ``value_norm`` mapping it to the
    reward's units as ``STATE_VALUE`` (what GAE reads)."""
    return TensorDictSequential(
        value, TensorDictModule(value_norm, in_keys=[NORMALISED_VALUE], out_keys=[STATE_VALUE])
    )
