"""The replay-buffer learners' shared machinery (SAC, SAC-TLA, TD3, TQC, MASAC).

A buffer of single frames (windows rebuilt at sampling, ``marl_uav.algorithms.replay``),
one TorchRL loss, its ``SoftUpdate`` targets and the shared-encoder plumbing. Each
collected batch goes into the buffer and owes ``utd_ratio`` gradient steps per frame; the
steps themselves are ``Algorithm``'s.
"""

from __future__ import annotations

import copy
from abc import abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from tensordict import NestedKey, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.envs import EnvBase
from torchrl.objectives import LossModule, SoftUpdate, ValueEstimators

from marl_uav.algorithms.actor_critic import Networks, build_networks
from marl_uav.algorithms.base import GROUP_KEYS, Algorithm, Losses, load_module_state
from marl_uav.algorithms.capabilities import BuildContext
from marl_uav.algorithms.config import AlgorithmConfig, ModelConfig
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
    STEP_COUNT,
    STEPS_TO_NEXT,
    TERMINATED,
    TRAJ_IDS,
)


@dataclass
class OffPolicyConfig(AlgorithmConfig):
    """Replay-buffer algorithms (SAC, TD3, TQC)."""

    # the tuned discount that every off-policy yaml sets (docs/tuning.md); an algorithm from
    # outside inherits it without a yaml
    gamma: float = 0.95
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

    def __init__(
        self,
        cfg: OffPolicyConfig,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: EnvBase,
        device: str | torch.device,
        *,
        context: BuildContext | None = None,
    ) -> None:
        super().__init__(cfg, model, scenario, env, device, context=context)
        action_spec = env.full_action_spec[ACTION]
        self.nets: Networks = build_networks(
            model, scenario, action_spec, self.stochastic, self.n_outputs(), device
        )
        self.loss: LossModule = self.make_loss(self.nets, action_spec)
        self.loss.set_keys(**{k: v for k, v in GROUP_KEYS.items() if k in self._loss_keys()})
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
        self.loss.value_estimator.set_keys(steps_to_next_obs=STEPS_TO_NEXT)  # n-step returns
        self.target_updater = SoftUpdate(self.loss, tau=cfg.tau)
        self.target_encoder: TensorDictModule | None = None
        if self.nets.encoder is not None:
            self.target_encoder = copy.deepcopy(self.nets.encoder).requires_grad_(False)
            if model.compile:
                # Fuses the LNGRU's small ops; state_dict keys stay the same. After the
                # deepcopy: a copy drops the compiled call.
                self.nets.encoder.module.compile()
                self.target_encoder.module.compile()
            self.add_soft_target(self.nets.encoder, self.target_encoder, cfg.tau)
        self.setup_optimizer()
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
        self._owed_updates = 0.0

    # ----------------------------------------------------------------- hooks
    def n_outputs(self) -> int:
        """Critic outputs per agent (TQC: quantiles)."""
        return 1

    @abstractmethod
    def make_loss(self, nets: Networks, action_spec: Any) -> LossModule: ...

    def _loss_keys(self) -> set[str]:
        return set(self.loss.tensor_keys.__dataclass_fields__)

    def stored_keys(self) -> list[NestedKey]:
        """What the replay buffer keeps of each collected frame."""
        keys: list[NestedKey] = [OBSERVATION, ACTION, STEP_COUNT, TRAJ_IDS]
        keys += [("next", *OBSERVATION), ("next", STEP_COUNT)]
        keys += [("next", *k) for k in (REWARD, DONE, TERMINATED)]
        if self.model.centralised_critic:
            keys += [STATE, ("next", STATE)]
        return keys

    def parameter_groups(self) -> list[dict[str, Any]]:
        params = list(self.loss.parameters())
        if self.nets.encoder is not None:
            params += list(self.nets.encoder.parameters())
        return [{"params": params}]

    # ----------------------------------------------------------------- API
    @property
    def policy(self) -> TensorDictModule:
        return self.nets.policy

    def samples(self, batch: TensorDictBase) -> Iterator[TensorDictBase]:
        """Store the batch, then ``utd_ratio`` replay samples per collected frame."""
        self.buffer.extend(batch)
        if len(self.buffer) < self.cfg.batch_size:
            return
        self._owed_updates += batch.numel() * self.cfg.utd_ratio
        n = int(self._owed_updates)
        self._owed_updates -= n
        for _ in range(n):
            yield self._scaled(self.buffer.sample())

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

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        if self.nets.encoder is None:
            out = self.loss(sample)
            losses = {k: out[k] for k in (*self.critic_loss_keys, *self.actor_loss_keys)}
        else:
            losses, out = self._shared_encoder_losses(sample)
        extras = {k: out[k] for k in ("alpha", "entropy") if k in out.keys()}  # noqa: SIM118
        return losses, extras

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

    def _shared_encoder_losses(
        self, sample: TensorDictBase
    ) -> tuple[dict[str, torch.Tensor], TensorDictBase]:
        # Generic: the whole loss on each view, each view's own terms kept.
        critic_view, actor_view = self._shared_encoder_views(sample)
        critic_out = self.loss(critic_view)
        actor_out = self.loss(actor_view)
        losses = {k: critic_out[k] for k in self.critic_loss_keys}
        losses.update({k: actor_out[k] for k in self.actor_loss_keys})
        return losses, actor_out

    # ----------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        state = {"loss": self.loss.state_dict(), **super().state_dict()}
        state["owed_updates"] = self._owed_updates
        if self.nets.encoder is not None:
            state["encoder"] = self.nets.encoder.state_dict()
            state["target_encoder"] = self.target_encoder.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_module_state(self.loss, state["loss"], "loss")  # lazy buffers made first
        super().load_state_dict(state)
        self._owed_updates = state["owed_updates"]
        if self.nets.encoder is not None:
            self.nets.encoder.load_state_dict(state["encoder"])
            self.target_encoder.load_state_dict(state["target_encoder"])
