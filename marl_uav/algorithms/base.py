"""What every algorithm gives the trainer, and the shared off-policy machinery.

The trainer only calls ``policy`` (for the collector), ``update(batch)`` after each
collected batch, ``state_dict`` / ``load_state_dict`` for checkpoints, and
``stored_keys`` to know what it collects. Everything algorithm-specific lives here and in
the algorithm's own module.
"""

from __future__ import annotations

import copy
import math
from abc import ABC, abstractmethod
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.envs import EnvBase
from torchrl.objectives import LossModule, SoftUpdate, ValueEstimators

from marl_uav.algorithms.config import AlgorithmConfig, ModelConfig
from marl_uav.algorithms.networks import Networks, build_networks
from marl_uav.algorithms.policy import LearnedPolicy
from marl_uav.algorithms.replay import WindowReplayBuffer
from marl_uav.checks import check_positive
from marl_uav.core.config import ScenarioConfig
from marl_uav.envs.keys import (
    ACTION,
    DONE,
    EMBEDDING,
    OBSERVATION,
    REWARD,
    STATE,
    STATE_ACTION_VALUE,
    STEP_COUNT,
    STEPS_TO_NEXT,
    TERMINATED,
    TRAJ_IDS,
)

# A TorchRL loss's key names -> ours (terminated: truncation still bootstraps).
GROUP_KEYS = {
    "action": ACTION,
    "state_action_value": STATE_ACTION_VALUE,
    "reward": REWARD,
    "done": DONE,
    "terminated": TERMINATED,
}


class Algorithm(ABC):
    """Base class of everything ``algorithm=...`` can name for training."""

    name: ClassVar[str] = "?"
    on_policy: ClassVar[bool] = False
    # False for evaluation-only entries (the heuristics): no collector, no updates.
    trainable: ClassVar[bool] = True

    def __init__(
        self,
        cfg: AlgorithmConfig,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: EnvBase,
        device: str | torch.device,
    ) -> None:
        self.cfg = cfg
        self.model = model
        self.scenario = scenario
        self.env = env
        self.device = torch.device(device)
        # The run's seed (set by the trainer); seeds e.g. the random heuristic.
        self.seed = 0

    @property
    @abstractmethod
    def policy(self) -> TensorDictModule:
        """The exploration policy the collector runs (deterministic under
        ``set_exploration_type(DETERMINISTIC)``)."""

    def evaluation_policy(
        self, deterministic: bool = True
    ) -> Callable[[torch.Tensor], torch.Tensor]:
        """``obs (B, U, D) -> actions (B, U, 2)`` for ``marl_uav.evaluation`` (with ``reset``)."""
        return LearnedPolicy(self.policy, self.model.window, deterministic=deterministic)

    @abstractmethod
    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """Learn from one collected ``(num_envs, T)`` batch; returns mean losses etc."""

    def refill_frames(self, warmup_frames: int) -> int:
        """Frames to collect without learning when a run resumes (its memory is empty)."""
        return 0

    def store(self, batch: TensorDictBase) -> None:  # noqa: B027  (nothing kept by default)
        """Keep a collected batch without learning from it (the refill after a resume)."""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: networks, optimisers, loss state, counters."""

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@dataclass
class OffPolicyConfig(AlgorithmConfig):
    """Replay-buffer algorithms (SAC, TD3, TQC)."""

    # env frames (each holds every agent) per gradient step
    batch_size: int = 64
    # env frames kept in the replay buffer
    buffer_size: int = 200_000
    # gradient steps per collected env frame
    utd_ratio: float = 0.25
    # Polyak factor of the target networks
    tau: float = 0.005
    # rewards are multiplied by this in the loss (value scale); metrics keep the env's
    reward_scale: float = 0.1
    # steps of each bootstrapped return (1: one-step TD; n: n-step, rebuilt at sampling)
    n_steps: int = 3
    # learn from the mean of the UAVs' rewards (cooperative) instead of each UAV's own
    team_reward: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("algorithm", "batch_size", self.batch_size)
        check_positive("algorithm", "n_steps", self.n_steps)
        check_positive("algorithm", "buffer_size", self.buffer_size)
        check_positive("algorithm", "utd_ratio", self.utd_ratio)
        check_positive("algorithm", "reward_scale", self.reward_scale)
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"algorithm.tau must be in (0, 1], got {self.tau!r}")


class OffPolicyAlgorithm(Algorithm):
    """Replay buffer of single frames, a TorchRL loss, one Adam, ``SoftUpdate`` targets.

    With a shared encoder (``model.shared_encoder``) the encoder runs once per sample: the
    critic loss sees its output with gradients, the actor loss a detached copy, and the
    targets use a Polyak-averaged target encoder, as SAC-AE and DrQ do.
    """

    stochastic: ClassVar[bool] = True
    critic_loss_keys: ClassVar[tuple[str, ...]] = ("loss_qvalue",)
    actor_loss_keys: ClassVar[tuple[str, ...]] = ("loss_actor",)

    def __init__(self, cfg: OffPolicyConfig, model, scenario, env, device) -> None:
        super().__init__(cfg, model, scenario, env, device)
        action_spec = env.full_action_spec[ACTION]
        self.nets: Networks = build_networks(
            model, scenario, action_spec, self.stochastic, self.n_outputs(), device
        )
        self.loss: LossModule = self.make_loss(self.nets, action_spec)
        self.loss.set_keys(**{k: v for k, v in GROUP_KEYS.items() if k in self._loss_keys()})
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
        self.loss.value_estimator.set_keys(steps_to_next_obs=STEPS_TO_NEXT)  # n-step returns
        self.target_updater = SoftUpdate(self.loss, tau=cfg.tau)
        self.target_encoder = None
        params = list(self.loss.parameters())
        if self.nets.encoder is not None:
            self.target_encoder = copy.deepcopy(self.nets.encoder).requires_grad_(False)
            params += list(self.nets.encoder.parameters())
            if model.compile:
                # Fuses the LNGRU's small ops; state_dict keys stay the same. After the
                # deepcopy: a copy drops the compiled call.
                self.nets.encoder.module.compile()
                self.target_encoder.module.compile()
        self.optimizer = torch.optim.Adam(params, lr=cfg.lr)
        if self.target_encoder is not None:
            # Parameter views for the Polyak update (the module's own tensors, not copies).
            self._encoder_online = TensorDict.from_module(self.nets.encoder)
            self._encoder_target = TensorDict.from_module(self.target_encoder)
        if cfg.compile:  # resolved by the trainer when null (auto)
            # One graph per value of step_actor; sample shapes are fixed by batch_size.
            self._update_step = torch.compile(self._update_step)
        self.buffer = WindowReplayBuffer(
            capacity=cfg.buffer_size,
            num_envs=env.batch_size[0] if env.batch_size else 1,
            window=model.window,
            batch_size=cfg.batch_size,
            keys=self.stored_keys(),
            device=device,
            n_steps=cfg.n_steps,
            gamma=cfg.gamma,
        )
        self.updates = 0
        self._owed_updates = 0.0

    # ----------------------------------------------------------------- hooks
    def n_outputs(self) -> int:
        return 1

    @abstractmethod
    def make_loss(self, nets: Networks, action_spec: Any) -> LossModule: ...

    def _loss_keys(self) -> set[str]:
        return set(self.loss.tensor_keys.__dataclass_fields__)

    def stored_keys(self) -> list[NestedKey]:
        keys: list[NestedKey] = [OBSERVATION, ACTION, STEP_COUNT, TRAJ_IDS]
        keys += [("next", *OBSERVATION), ("next", STEP_COUNT)]
        keys += [("next", *k) for k in (REWARD, DONE, TERMINATED)]
        if self.model.centralised_critic:
            keys += [STATE, ("next", STATE)]
        return keys

    # ----------------------------------------------------------------- API
    @property
    def policy(self) -> TensorDictModule:
        return self.nets.policy

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        self.buffer.extend(batch)
        if len(self.buffer) < self.cfg.batch_size:
            return {}
        self._owed_updates += batch.numel() * self.cfg.utd_ratio
        n = int(self._owed_updates)
        self._owed_updates -= n
        sums: dict[str, torch.Tensor] = {}
        counts: dict[str, int] = defaultdict(int)
        for _ in range(n):
            for k, v in self._gradient_step(self._scaled(self.buffer.sample())).items():
                sums[k] = sums[k] + v if k in sums else v
                counts[k] += 1  # per key: e.g. TD3's actor loss exists on delayed steps only
        # One host sync per collected batch, not one per gradient step.
        return {k: float(v) / counts[k] for k, v in sums.items()}

    def refill_frames(self, warmup_frames: int) -> int:
        # The warm-up of a fresh run, and at least one sample's worth.
        return max(warmup_frames, self.cfg.batch_size)

    def store(self, batch: TensorDictBase) -> None:
        self.buffer.extend(batch)

    def _scaled(self, sample: TensorDictBase) -> TensorDictBase:
        """The loss's rewards: the team's mean with ``algorithm.team_reward``, times
        ``algorithm.reward_scale`` (the logs keep the env's per-agent rewards)."""
        key = ("next", *REWARD)
        reward = sample.get(key)  # (..., n_agents, 1); n-step sums are linear, so mean later
        if self.cfg.team_reward:
            # Each UAV's own coverage bonus is zero-sum between UAVs (DPAM gives an SN to
            # the nearest one); the mean rewards covering new SNs, not taking a neighbour's.
            reward = reward.mean(dim=-2, keepdim=True).expand_as(reward)
        if self.cfg.reward_scale != 1.0:
            reward = reward * self.cfg.reward_scale
        sample.set(key, reward)
        return sample

    def gradient_step(self, sample: TensorDictBase) -> dict[str, float]:
        """One optimiser step on a sampled batch; returns the losses as floats."""
        return {k: float(v) for k, v in self._gradient_step(sample).items()}

    def _gradient_step(self, sample: TensorDictBase) -> dict[str, torch.Tensor]:
        step_actor = self.actor_step_due()
        self.updates += 1
        return self._update_step(sample.to(self.device), step_actor)

    def actor_step_due(self) -> bool:
        """Whether this gradient step also updates the actor and the targets (TD3 delays)."""
        return True

    def losses(
        self, sample: TensorDictBase, step_actor: bool
    ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        """The losses to minimise on one sample, and extra scalars to log."""
        if self.nets.encoder is None:
            out = self.loss(sample)
            losses = {k: out[k] for k in (*self.critic_loss_keys, *self.actor_loss_keys)}
        else:
            losses, out = self._shared_encoder_losses(sample)
        extras = {k: out[k] for k in ("alpha", "entropy") if k in out.keys()}  # noqa: SIM118
        return losses, extras

    def _update_step(self, sample: TensorDictBase, step_actor: bool) -> dict[str, torch.Tensor]:
        """Losses, backward, clipping, Adam and the target updates: the whole step, which
        ``algorithm.compile`` hands to ``torch.compile`` in one piece (TorchRL's sota SAC)."""
        losses, extras = self.losses(sample, step_actor)
        sum(losses.values()).backward()
        params = self.optimizer.param_groups[0]["params"]
        if self.cfg.max_grad_norm is not None:
            grad_norm = torch.nn.utils.clip_grad_norm_(params, self.cfg.max_grad_norm)
        else:
            grad_norm = torch.full((), math.nan)
        self.optimizer.step()  # parameters without a gradient (TD3's actor off-steps) stay
        self.optimizer.zero_grad(set_to_none=True)
        if step_actor:
            self.target_updater.step()
            if self.target_encoder is not None:
                self._encoder_target.data.lerp_(self._encoder_online.data, self.cfg.tau)
        metrics = {k: v.detach() for k, v in losses.items()}
        metrics["grad_norm"] = grad_norm.detach()
        metrics.update({k: v.detach() for k, v in extras.items()})
        return metrics

    def _loss_view(self, td: TensorDictBase) -> TensorDictBase:
        """The layout the loss wants (identity; TQC takes a per-agent view)."""
        return td

    def _shared_encoder_views(
        self, sample: TensorDictBase
    ) -> tuple[TensorDictBase, TensorDictBase]:
        """Encode once: the critic's view with gradients, the actor's detached (SAC-AE / DrQ).

        The next observations go through the Polyak-averaged target encoder.
        """
        with torch.no_grad():
            self.target_encoder(sample.get("next"))
        self.nets.encoder(sample)
        critic_view = self._loss_view(sample)
        actor_view = critic_view.clone(False)
        actor_view.set(EMBEDDING, critic_view.get(EMBEDDING).detach())
        return critic_view, actor_view

    def _shared_encoder_losses(self, sample: TensorDictBase):
        # Generic: the whole loss on each view, each view's own terms kept.
        critic_view, actor_view = self._shared_encoder_views(sample)
        critic_out = self.loss(critic_view)
        actor_out = self.loss(actor_view)
        losses = {k: critic_out[k] for k in self.critic_loss_keys}
        losses.update({k: actor_out[k] for k in self.actor_loss_keys})
        return losses, actor_out

    def state_dict(self) -> dict[str, Any]:
        state = {
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
            "owed_updates": self._owed_updates,
        }
        if self.nets.encoder is not None:
            state["encoder"] = self.nets.encoder.state_dict()
            state["target_encoder"] = self.target_encoder.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = state["updates"]
        self._owed_updates = state["owed_updates"]
        if self.nets.encoder is not None:
            self.nets.encoder.load_state_dict(state["encoder"])
            self.target_encoder.load_state_dict(state["target_encoder"])

    def policy_state_dict(self) -> dict[str, Any]:
        """The weights the exploration/evaluation policy needs (for ``evaluate``)."""
        return self.nets.policy.state_dict()
