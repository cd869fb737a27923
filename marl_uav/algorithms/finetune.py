"""Planner-guided fine-tuning: SAC-TLA or SAC with the critic's layer norm, started from a
distilled actor, with the planner's transitions beside the agent's (RLPD).

``algorithm=sac_tla_finetune`` / ``sac_critic_ln_finetune`` are ``algorithm=sac_tla`` /
``sac_critic_ln`` with three additions:

* **The actor starts trained** (``algorithm.init_actor``: a DAgger run directory, a
  checkpoint, a policy export or its name; declared as ``Capabilities.pretrained_start``).
  ``marl_uav.training.trainer`` loads it with the one loader (``load_trained``) on a fresh
  run and hands it to ``load_actor``, which copies
  its weights (its encoder into the shared encoder, and the target encoder, where the run
  has one). The trainer then scores it at frame 0, before any update, and collects no
  random warm-up frames: ``metrics.csv``'s first row is the student as loaded, so a
  fine-tune that forgets it shows on the curve.
* **Demonstrations** (``marl_uav.algorithms.demonstrations``): ``algorithm.demo_frames``
  frames of the closed-loop MPPI planner on the training env (the cheap teacher of
  ``algorithm=dagger``, ``64x30x1``), in a second ``WindowReplayBuffer``. Each gradient
  batch is ``demo_ratio`` demonstrations and the rest online frames (RLPD's symmetric
  sampling at 0.5); ``DEMO`` marks the demonstration rows.
* **A critic warm-up**: before the first online update, ``algorithm.critic_warmup_updates``
  gradient steps of the Q loss alone on demonstration batches, the actor (and a shared
  encoder, which the actor reads) frozen and the entropy coefficient fixed; then every
  network trains as in SAC.
* **A fading behaviour-cloning term** (``algorithm.bc_coef``, off at 0): the actor's loss
  adds ``bc_coef(t)`` times the negative log-likelihood of the planner's actions under the
  actor's tanh-Gaussian, on the demonstration rows of each mixed batch (TD3+BC, AWAC and
  Nair et al.'s demonstration-regularised actor: the actor stays near the teacher while the
  critic, trained on the planner's transitions only, catches up with the agent's). Its
  weight is ``bc_coef`` throughout (``bc_schedule=constant``) or falls linearly to 0 over
  the first ``bc_frames`` online frames (``linear``); ``metrics.csv`` logs it (``bc_coef``)
  beside the term (``loss_bc``) and the plain likelihood (``bc_nll``).
* **The student as the demonstrations' proposal** (``algorithm.teacher_proposal``): the
  loaded actor's closed-loop sequence is one more candidate of the planner that plays the
  demonstrations, as ``algorithm=dagger``'s ``student_proposal`` does for its labels.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import torch
from tensordict import TensorDictBase
from torch import nn

from marl_uav.algorithms.actor_critic import tanh_normal_nll
from marl_uav.algorithms.base import Algorithm, Losses
from marl_uav.algorithms.capabilities import Capabilities
from marl_uav.algorithms.config import ModelConfig
from marl_uav.algorithms.demonstrations import collect_demonstrations
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.algorithms.replay import WindowReplayBuffer
from marl_uav.algorithms.sac import SACAlgorithm, SACConfig
from marl_uav.checks import ConfigError, check_choice, check_positive
from marl_uav.envs.keys import ACTION, EMBEDDING
from marl_uav.models import ActorNet
from marl_uav.policies.labeller import PlannerSettings

# Marks the demonstration rows of a sampled batch (``(batch,)`` bool).
DEMO = "demo"
# What decides the actor's parameters: a student must match the run's model in these.
ACTOR_MODEL_KEYS = (
    "encoder",
    "window",
    "hidden_size",
    "layer_norm",
    "attention",
    "mlp_hidden",
    "actor_hidden",
    "activation",
    "agent_id",
    "obs_encoder",
    "set_embed_dim",
    "set_pooling",
)
# How the behaviour-cloning weight moves over the online frames.
BC_SCHEDULES = ("constant", "linear")


@dataclass
class FinetuneConfig(SACConfig):
    """SAC's settings plus the start from a trained actor, demonstrations and the warm-up."""

    # the actor to start from: a run directory, checkpoint, policy export or export name
    # (None: a fresh actor, i.e. SAC with demonstrations from scratch)
    init_actor: str | None = None
    # directory of the demonstration shards (None: <run directory>/demos); collected there
    # when missing, kept when present (a resumed or repeated run reuses them)
    demos: str | None = None
    # planner frames of demonstrations (env steps, all UAVs together; whole episodes of
    # demo_envs environments); 0: none (then demo_ratio and critic_warmup_updates must be 0)
    demo_frames: int = 16_000
    # environments the planner's episodes run in side by side
    demo_envs: int = 16
    # share of each gradient batch drawn from the demonstrations (RLPD: 0.5)
    demo_ratio: float = 0.5
    # critic-only gradient steps on demonstration batches before the actor is released
    critic_warmup_updates: int = 1000
    # the teacher: candidates, horizon and iterations (algorithm=dagger's cheap 64x30x1)
    teacher_samples: int = 64
    teacher_horizon: int = 30
    teacher_iterations: int = 1
    # the teacher's noise and the demonstration episodes' seed
    teacher_seed: int = 0
    # intra-op threads while planning (null: torch's setting)
    teacher_num_threads: int | None = 1
    # the student (init_actor) as the demonstrations' planner's proposal: its closed-loop
    # sequence is one more candidate beside greedy's (algorithm=dagger's student_proposal)
    teacher_proposal: bool = False
    # weight of the behaviour-cloning term: the NLL of the planner's actions on the
    # demonstration rows, added to the actor's loss (0: none, SAC's actor loss alone)
    bc_coef: float = 0.0
    # constant: bc_coef throughout; linear: from bc_coef to 0 over the first bc_frames
    bc_schedule: str = "linear"
    # online frames over which the linear schedule fades the term to 0
    bc_frames: int = 50_000

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.bc_coef, bool) or not math.isfinite(self.bc_coef) or self.bc_coef < 0:
            raise ConfigError(f"algorithm.bc_coef must be finite and >= 0, got {self.bc_coef!r}")
        check_choice("algorithm", "bc_schedule", self.bc_schedule, BC_SCHEDULES)
        check_positive("algorithm", "bc_frames", self.bc_frames)
        if self.bc_coef > 0 and self.demo_ratio == 0:
            raise ConfigError(
                f"algorithm.bc_coef={self.bc_coef} clones the demonstration rows of each batch: "
                "it needs algorithm.demo_ratio > 0 (got 0)"
            )
        if self.teacher_proposal and self.init_actor is None:
            raise ConfigError(
                "algorithm.teacher_proposal=true makes the student the planner's proposal: it "
                "needs algorithm.init_actor (got null)"
            )
        if self.demo_frames < 0:
            raise ConfigError(f"algorithm.demo_frames must be >= 0, got {self.demo_frames!r}")
        check_positive("algorithm", "demo_envs", self.demo_envs)
        if not 0.0 <= self.demo_ratio < 1.0:
            raise ConfigError(
                f"algorithm.demo_ratio must be in [0, 1) (the share of each batch from the "
                f"demonstrations; RLPD: 0.5), got {self.demo_ratio!r}"
            )
        if self.critic_warmup_updates < 0:
            raise ConfigError(
                f"algorithm.critic_warmup_updates must be >= 0, got {self.critic_warmup_updates!r}"
            )
        if self.demo_frames == 0 and (self.demo_ratio > 0 or self.critic_warmup_updates > 0):
            raise ConfigError(
                "algorithm.demo_frames=0 collects no demonstrations: algorithm.demo_ratio "
                f"(got {self.demo_ratio}) and algorithm.critic_warmup_updates (got "
                f"{self.critic_warmup_updates}) must then be 0"
            )
        if self.demo_ratio > 0 and not 0 < self.demo_batch < self.batch_size:
            raise ConfigError(
                f"algorithm.demo_ratio={self.demo_ratio} of algorithm.batch_size="
                f"{self.batch_size} gives {self.demo_batch} demonstration rows; it must give "
                f"between 1 and {self.batch_size - 1}"
            )
        for key in ("teacher_samples", "teacher_horizon", "teacher_iterations"):
            check_positive("algorithm", key, getattr(self, key))
        if self.teacher_num_threads is not None and self.teacher_num_threads < 1:
            raise ConfigError(
                f"algorithm.teacher_num_threads must be >= 1 or null, got "
                f"{self.teacher_num_threads!r}"
            )

    @property
    def demo_batch(self) -> int:
        """Demonstration rows of each gradient batch."""
        return round(self.batch_size * self.demo_ratio)

    def teacher(self) -> PlannerSettings:
        """The planner's settings (``algorithm=dagger``'s defaults but K, H, iterations)."""
        return PlannerSettings(
            samples=self.teacher_samples,
            horizon=self.teacher_horizon,
            iterations=self.teacher_iterations,
            elites=min(16, self.teacher_samples),
        )

    def bc_weight(self, frames: int) -> float:
        """The behaviour-cloning weight after ``frames`` online frames."""
        if self.bc_schedule == "constant":
            return self.bc_coef
        return self.bc_coef * max(0.0, 1.0 - frames / self.bc_frames)


class MixedReplayBuffer:
    """Each sample: ``demo_batch`` transitions of the demonstrations, then the rest from the
    online buffer (RLPD's symmetric sampling), ``DEMO`` marking the first.

    Two TorchRL buffers (``WindowReplayBuffer``) and a concatenation, not
    ``ReplayBufferEnsemble``: its ``sample_from_all`` splits equally only and its ``p`` draws
    the share at random per batch; this share is exact and configurable.
    """

    def __init__(self, online: WindowReplayBuffer, demos: WindowReplayBuffer, demo_batch: int):
        self.online = online
        self.demos = demos
        self.demo_batch = demo_batch

    def __len__(self) -> int:
        return len(self.online) + len(self.demos)

    def extend(self, batch: TensorDictBase) -> None:
        """Collected frames go to the online buffer."""
        self.online.extend(batch)

    def sample(self) -> TensorDictBase:
        demos = self.demos.sample(self.demo_batch)
        online = self.online.sample()
        demos.set(DEMO, torch.ones(demos.batch_size, dtype=torch.bool, device=demos.device))
        online.set(DEMO, torch.zeros(online.batch_size, dtype=torch.bool, device=online.device))
        return torch.cat([demos, online])

    def state_dict(self) -> dict[str, Any]:
        return self.online.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.online.load_state_dict(state)


class StartsFromTrained:
    """What a learner whose actor can start from ``algorithm.init_actor`` shares (the
    fine-tunes, and ``algorithm=dagger`` for a second round): the start-up check of the
    student's shape and the copy of its weights: the hooks of ``Capabilities.pretrained_start``
    (``marl_uav.algorithms.capabilities.PRETRAINED_HOOKS``). The trainer calls ``check_student``
    with the saved config, then ``load_actor`` with the loaded algorithm.
    """

    cfg: Any
    model: ModelConfig
    scenario: Any

    def _actor_targets(self) -> tuple[ActorNet, nn.Module]:
        """This run's actor network and the encoder it reads."""
        raise NotImplementedError

    def _actor_loaded(self) -> None:  # noqa: B027  (nothing more by default)
        """After the copy (a fine-tune: the target encoder follows)."""

    def load_actor(self, trained: Algorithm) -> None:
        """Copy a trained algorithm's actor (``algorithm=dagger``'s student, or a SAC-family
        actor) into this one (its encoder into a shared one, where this run has one).

        Raises:
            ConfigError: its actor does not fit this run's model (the keys that differ are
                named: pass the student's model settings).
        """
        source_net, source_encoder = _actor_parts(trained)
        target_net, target_encoder = self._actor_targets()
        differ = self.student_differences(
            dataclasses.asdict(trained.model), dataclasses.asdict(trained.scenario)
        )
        if not differ:
            try:
                target_encoder.load_state_dict(source_encoder.state_dict())
                missing, unexpected = target_net.load_state_dict(
                    _head_state(source_net), strict=False
                )
            except RuntimeError as error:  # shapes the model keys above do not decide
                differ = [str(error).splitlines()[0]]
            else:
                if unexpected or any(not k.startswith("encoder.") for k in missing):
                    differ = [f"parameters missing {missing}, unexpected {unexpected}"]
        if differ:
            raise self._misfit(differ)
        self._actor_loaded()

    def check_student(self, config: dict[str, Any]) -> None:
        """Refuse a student whose saved run ``config`` (a checkpoint's or an export's) gives
        an actor of another shape than this run's, before anything is loaded or built.

        Raises:
            ConfigError: one line naming every key that differs.
        """
        differ = self.student_differences(config.get("model", {}), config.get("scenario", {}))
        if differ:
            raise self._misfit(differ)

    def student_differences(self, model: dict[str, Any], scenario: dict[str, Any]) -> list[str]:
        """``"key: student X, this run Y"`` for each actor-shaping key that differs: the
        ``ACTOR_MODEL_KEYS`` and, for an actor sized by the layout (flat, or with the agent
        one-hot), ``scenario.n_sn`` and ``n_uav``."""
        defaults = ModelConfig()
        differ = []
        for key in ACTOR_MODEL_KEYS:
            theirs, ours = model.get(key, getattr(defaults, key)), getattr(self.model, key)
            if _plain(theirs) != _plain(ours):
                differ.append(f"model.{key}: student {_plain(theirs)!r}, this run {_plain(ours)!r}")
        sized = model.get("obs_encoder", defaults.obs_encoder) != "set" or model.get(
            "agent_id", defaults.agent_id
        )
        if sized:
            for key in ("n_sn", "n_uav"):
                theirs, ours = scenario.get(key), getattr(self.scenario, key)
                if theirs is not None and theirs != ours:
                    differ.append(f"scenario.{key}: student {theirs!r}, this run {ours!r}")
        return differ

    def _misfit(self, differ: list[str]) -> ConfigError:
        return ConfigError(
            f"algorithm.init_actor={self.cfg.init_actor!r}: its actor does not fit this "
            f"run's model ({'; '.join(differ)}); pass the student's model and scenario "
            "settings (a model=mlp student: algorithm=sac_critic_ln_finetune; a model=tla "
            "one: algorithm=sac_tla_finetune; a set student: model.obs_encoder=set)"
        )


class FinetuneAlgorithm(StartsFromTrained, SACAlgorithm):
    """SAC from a trained actor, with the planner's demonstrations (see the module docstring)."""

    # With algorithm.init_actor the trainer loads it and skips the random warm-up; without,
    # SAC's warm-up (SAC with demonstrations from scratch).
    capabilities: ClassVar[Capabilities] = Capabilities(pretrained_start=True)

    def __init__(self, cfg: FinetuneConfig, *args: Any, **kwargs: Any) -> None:
        super().__init__(cfg, *args, **kwargs)
        self.warmed_up = cfg.critic_warmup_updates == 0
        self._warming_up = False
        self._demos: WindowReplayBuffer | None = None
        # Online frames so far (the behaviour-cloning schedule's clock; a refill after a
        # resume is not counted, as the trainer's frames are not).
        self.online_frames = 0
        # A tensor, so a compiled step reads the schedule's value instead of baking it in.
        self._bc_weight = torch.zeros((), device=self.device)
        if cfg.demo_ratio > 0:
            # The online part's batch: what the demonstrations leave (the buffer itself is
            # built lazily by TorchRL, so replacing it here allocates nothing twice).
            self.buffer = self._window_buffer(
                cfg.buffer_size, self.buffer.num_envs, cfg.batch_size - cfg.demo_batch
            )

    # ----------------------------------------------------------------- the start
    def _actor_targets(self) -> tuple[ActorNet, nn.Module]:
        net = self.nets.actor.module[0].module
        return net, net.encoder if self.nets.encoder is None else self.nets.encoder.module

    def _actor_loaded(self) -> None:
        if self.target_encoder is not None:
            self.target_encoder.load_state_dict(self.nets.encoder.state_dict())

    def demonstrations(self) -> WindowReplayBuffer:
        """The demonstration buffer, its shards collected first where missing."""
        if self._demos is None:
            cfg: FinetuneConfig = self.cfg
            shards = collect_demonstrations(
                self._demo_dir(),
                cfg.demo_frames,
                self.scenario,
                cfg.teacher(),
                self.stored_keys(),
                num_envs=cfg.demo_envs,
                seed=cfg.teacher_seed,
                num_threads=cfg.teacher_num_threads,
                device=self.device,
                **self._teacher_proposal(),
            )
            capacity = sum(s.numel() for s in shards)
            self._demos = self._window_buffer(capacity, cfg.demo_envs, None)
            for shard in shards:
                self._demos.extend(shard)
        return self._demos

    def _teacher_proposal(self) -> dict[str, Any]:
        """With ``algorithm.teacher_proposal``: the actor as the planner's proposal (at the
        first update, where the demonstrations are collected: the student as loaded) and
        what it is, for ``demos.json``; otherwise nothing."""
        if not self.cfg.teacher_proposal:
            return {}
        return {
            "proposal": self.evaluation_policy(deterministic=True),
            "proposal_id": f"init_actor={self.cfg.init_actor}",
        }

    def _demo_dir(self) -> Path:
        if self.cfg.demos is not None:
            return Path(self.cfg.demos)
        if self.run_dir is None:
            raise ConfigError("algorithm.demos must name a directory outside a training run")
        return Path(self.run_dir) / "demos"

    def _window_buffer(
        self, capacity: int, num_envs: int, batch_size: int | None
    ) -> WindowReplayBuffer:
        cfg: FinetuneConfig = self.cfg
        return WindowReplayBuffer(
            capacity=capacity,
            num_envs=num_envs,
            window=self.model.window,
            batch_size=batch_size,
            keys=self.stored_keys(),
            device=self.device,
            n_steps=cfg.n_steps,
            gamma=cfg.gamma,
        )

    # ----------------------------------------------------------------- hooks of a learner
    def samples(self, batch: TensorDictBase) -> Iterator[TensorDictBase]:
        """The critic warm-up on demonstrations (once), then SAC's samples, mixed."""
        cfg: FinetuneConfig = self.cfg
        self.online_frames += batch.numel()
        self._bc_weight.fill_(cfg.bc_weight(self.online_frames))
        if cfg.demo_ratio > 0 and not isinstance(self.buffer, MixedReplayBuffer):
            self.buffer = MixedReplayBuffer(self.buffer, self.demonstrations(), cfg.demo_batch)
        if not self.warmed_up:
            demos = self.demonstrations()
            self._warming_up = True
            try:
                for _ in range(cfg.critic_warmup_updates):
                    sample = demos.sample(cfg.batch_size)
                    every = torch.ones(sample.batch_size, dtype=torch.bool, device=sample.device)
                    sample.set(DEMO, every)
                    yield self._scaled(sample)
            finally:
                self._warming_up = False
            self.warmed_up = True
        yield from super().samples(batch)

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        if self._warming_up:
            return self._critic_warmup_losses(sample)
        losses, extras = super().losses(sample, step_actor)
        demo = sample.get(DEMO, None)
        if demo is not None:
            extras["demo_share"] = demo.float().mean()
        if self.cfg.bc_coef > 0:
            # MixedReplayBuffer puts the demonstrations first: a slice, not a mask, keeps
            # the shapes static for a compiled step.
            nll = self._demo_nll(sample[: self.cfg.demo_batch])
            losses["loss_bc"] = self._bc_weight * nll
            extras["bc_nll"] = nll
            extras["bc_coef"] = self._bc_weight.clone()
        return losses, extras

    def _demo_nll(self, demos: TensorDictBase) -> torch.Tensor:
        """The negative log-likelihood of the planner's actions under the actor, on its own
        inputs: the loss's actor (SAC-TLA: on the shared encoder's embedding, which the
        actor reads detached, so the term trains the actor's head and not the encoder)."""
        actor = self.loss.actor_network
        with self.loss.actor_network_params.to_module(actor):
            dist = actor.get_dist(demos)
        return tanh_normal_nll(dist, demos.get(ACTION))

    def _critic_warmup_losses(self, sample: TensorDictBase) -> Losses:
        """The Q loss alone; a shared encoder's output is detached (the actor reads it)."""
        if self.nets.encoder is not None:
            sample, _ = self._shared_encoder_views(sample)
            sample.set(EMBEDDING, sample.get(EMBEDDING).detach())
        loss_q, _ = self.loss.qvalue_v2_loss(sample)
        return {"loss_qvalue_warmup": loss_q.mean()}, {}

    # ----------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        state = {**super().state_dict(), "warmed_up": self.warmed_up}
        return {**state, "online_frames": self.online_frames}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.warmed_up = bool(state.get("warmed_up", True))
        self.online_frames = int(state.get("online_frames", 0))


def _actor_parts(trained: Algorithm) -> tuple[ActorNet, nn.Module]:
    """A trained algorithm's Gaussian actor network and the encoder it reads (its own, or
    the shared one of a SAC-family run)."""
    actor = getattr(trained, "actor", None)  # algorithm=dagger's student
    encoder = None
    if actor is None and hasattr(trained, "nets"):
        actor = trained.nets.actor
        encoder = None if trained.nets.encoder is None else trained.nets.encoder.module
    net = None if actor is None else getattr(actor.module[0], "module", None)
    if not isinstance(net, ActorNet):
        raise ConfigError(
            f"algorithm.init_actor: {trained.name} has no Gaussian actor to start from "
            "(algorithm=dagger's student, or a SAC-family run's actor)"
        )
    return net, net.encoder if encoder is None else encoder


def _plain(value: Any) -> Any:
    """A config value as plain Python (a tuple as a list: the saved config has lists)."""
    return list(value) if isinstance(value, list | tuple) else value


def _head_state(net: ActorNet) -> dict[str, torch.Tensor]:
    """An actor network's parameters without its encoder's."""
    return {k: v for k, v in net.state_dict().items() if not k.startswith("encoder.")}


@register_algorithm("sac_tla_finetune", FinetuneConfig)
class SACTLAFinetune(FinetuneAlgorithm):
    """SAC-TLA started from a distilled ``model=tla`` actor, with the planner's transitions."""


@register_algorithm("sac_critic_ln_finetune", FinetuneConfig)
class SACCriticLNFinetune(FinetuneAlgorithm):
    """SAC with the critic's layer norm started from a distilled ``model=mlp`` actor, with the
    planner's transitions."""
