"""What every algorithm gives the trainer, and the one optimisation step all learners share.

The trainer only calls ``policy`` (for the collector), ``update(batch)`` after each
collected batch, ``state_dict`` / ``load_state_dict`` for checkpoints, ``refill_frames`` /
``store`` on resume and ``evaluation_policy``, and reads the class's ``capabilities``
(``marl_uav.algorithms.capabilities``: random warm-up, a start from a trained actor, a
proposal policy); what a run hands it (seed, run directory, proposal) comes in as
``context`` when it is built. ``Algorithm.update`` is the one loop, as in
BenchMARL's experiment: for each sample an algorithm draws from the batch
(``samples``), its ``losses`` are summed, backpropagated, clipped (``max_grad_norm``) and
stepped by one Adam over its ``parameter_groups``; then the target networks are
Polyak-averaged. A learner supplies those hooks and never copies the step.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, ClassVar

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs import EnvBase
from torchrl.objectives import SoftUpdate

from marl_uav.algorithms.actor_critic import resize_networks
from marl_uav.algorithms.capabilities import BuildContext, Capabilities
from marl_uav.algorithms.config import AlgorithmConfig, ModelConfig
from marl_uav.algorithms.policy_callable import LearnedPolicy
from marl_uav.checks import ConfigError
from marl_uav.core.config import ScenarioConfig
from marl_uav.envs.keys import ACTION, DONE, REWARD, STATE_ACTION_VALUE, TERMINATED

# A TorchRL loss's key names -> ours (terminated: truncation still bootstraps).
GROUP_KEYS = {
    "action": ACTION,
    "state_action_value": STATE_ACTION_VALUE,
    "reward": REWARD,
    "done": DONE,
    "terminated": TERMINATED,
}

Losses = tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]
_ABSENT = object()


def load_module_state(module: nn.Module, state: dict[str, torch.Tensor], what: str) -> None:
    """``module.load_state_dict(state)``, first making the buffers it creates lazily.

    Some TorchRL losses register a buffer on first use only (``REDQLoss``'s
    ``target_entropy_buffer`` is ``None`` until the alpha loss asks for it), so a freshly
    built loss lacks a key that its trained twin saved. Such a key, whose attribute is
    ``None``, is registered as a buffer of the saved shape, then loaded.

    Raises:
        ConfigError: other keys do not match (``what`` and the keys are named).
    """
    for key in state.keys() - module.state_dict().keys():
        path, _, name = key.rpartition(".")
        owner = module.get_submodule(path) if path else module
        if owner._buffers.get(name, _ABSENT) is None or vars(owner).get(name, _ABSENT) is None:
            vars(owner).pop(name, None)
            owner.register_buffer(name, torch.empty_like(state[key]))
    try:
        module.load_state_dict(state)
    except RuntimeError as error:
        raise ConfigError(
            f"the checkpoint's {what} does not fit {type(module).__name__} (keys that are "
            "neither built nor made lazily from a None attribute): " + " ".join(str(error).split())
        ) from error


class Algorithm(ABC):
    """Base class of everything ``algorithm=...`` can name for training.

    A learner builds its networks, then calls ``setup_optimizer`` (and
    ``add_soft_target`` for target networks outside its TorchRL loss), and implements
    ``samples``, ``losses`` and ``parameter_groups``.
    """

    name: ClassVar[str] = "?"
    # What the trainer does for it (checked by register_algorithm).
    capabilities: ClassVar[Capabilities] = Capabilities()
    # Learners; the evaluation-only entries (marl_uav.algorithms.heuristic.EvaluationOnly)
    # are not Algorithms and say False.
    trainable: ClassVar[bool] = True
    # The dtype the steps' metrics are summed in before ``update`` averages them.
    metric_dtype: ClassVar[torch.dtype] = torch.float32

    def __init__(
        self,
        cfg: AlgorithmConfig,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: EnvBase,
        device: str | torch.device,
        *,
        context: BuildContext | None = None,
    ) -> None:
        self.cfg = cfg
        self.model = model
        self.scenario = scenario
        self.env = env
        self.device = torch.device(device)
        self.context = context or BuildContext()
        self.updates = 0
        self.optimizer: torch.optim.Optimizer | None = None
        # The TorchRL loss's target networks, and (target, online, tau) parameter views of
        # others (a shared encoder's), Polyak-averaged after each actor step.
        self.target_updater: SoftUpdate | None = None
        self._soft_targets: list[tuple[TensorDictBase, TensorDictBase, float]] = []

    # ----------------------------------------------------------------- what the trainer calls
    @property
    def run_dir(self) -> Path | None:
        """The run's directory (``None`` outside a training run), for data kept on disk."""
        return self.context.run_dir

    @property
    def frames(self) -> int:
        """The frames behind the weights it was loaded with (``load_trained``); 0 when fresh."""
        return self.context.frames

    @property
    def pretrained_actor(self) -> str | None:
        """``algorithm.init_actor``, the trained actor a fresh run starts from, where the
        class declares ``pretrained_start``; otherwise ``None``."""
        return self.cfg.init_actor if self.capabilities.pretrained_start else None

    @property
    @abstractmethod
    def policy(self) -> TensorDictModule:
        """The exploration policy the collector runs (deterministic under
        ``set_exploration_type(DETERMINISTIC)``)."""

    def evaluation_policy(
        self, deterministic: bool = True
    ) -> Callable[[torch.Tensor], torch.Tensor]:
        """``obs (B, U, D) -> actions (B, U, 2)`` (with ``reset``) for
        ``marl_uav.training.episodes``."""
        return LearnedPolicy(self.policy, self.model.window, deterministic=deterministic)

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """Learn from one collected ``(num_envs, T)`` batch: one gradient step per sample of
        ``samples(batch)``; returns each metric's mean over the steps that logged it."""
        sums: dict[str, torch.Tensor] = {}
        counts: dict[str, int] = defaultdict(int)
        for sample in self.samples(batch):
            for k, v in self._gradient_step(sample).items():
                v = v.to(self.metric_dtype)
                sums[k] = sums[k] + v if k in sums else v
                counts[k] += 1  # per key: e.g. TD3's actor loss exists on delayed steps only
        # One host sync per collected batch, not one per gradient step.
        return {k: float(v) / counts[k] for k, v in sums.items()}

    def set_scenario(self, scenario: ScenarioConfig, env: EnvBase | None = None) -> None:
        """Act and learn at ``scenario``'s size from now on (training across sizes; an
        evaluation at the run's own size): ``sized_modules`` read its observations, with the
        same weights; ``env`` is the env of that size, if any. At the same size, nothing
        changes.

        Raises:
            ConfigError: another size for a class that does not declare ``any_size``.
        """
        size = (scenario.n_uav, scenario.n_sn, scenario.area_size, scenario.comm_radius)
        same = size == (
            self.scenario.n_uav,
            self.scenario.n_sn,
            self.scenario.area_size,
            self.scenario.comm_radius,
        )
        if not same and not self.capabilities.any_size:
            raise ConfigError(
                f"algorithm {self.name!r} trains at one size (Capabilities.any_size is "
                f"false): cannot switch to n_uav={scenario.n_uav}, n_sn={scenario.n_sn}"
            )
        self.scenario = scenario
        if env is not None:
            self.env = env
        if not same:
            for module in self.sized_modules():
                resize_networks(module, scenario)

    def refill_frames(self, warmup_frames: int) -> int:
        """Frames to collect without learning when a run resumes (its memory is empty)."""
        return 0

    def store(self, batch: TensorDictBase) -> None:  # noqa: B027  (nothing kept by default)
        """Keep a collected batch without learning from it (the refill after a resume)."""

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: networks, optimisers, loss state, counters (a
        learner adds its own entries to these)."""
        if self.optimizer is None:
            return {}
        return {"optimizer": self.optimizer.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if self.optimizer is not None:
            self.optimizer.load_state_dict(state["optimizer"])
            self.updates = state["updates"]

    # ----------------------------------------------------------------- hooks of a learner
    def samples(self, batch: TensorDictBase) -> Iterator[TensorDictBase]:
        """What to take a gradient step on, drawn from a collected batch (replay samples,
        or PPO's minibatches): one step each, in order, each drawn after the previous step."""
        raise NotImplementedError(f"{type(self).__name__} does not learn")

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        """The losses to minimise on one sample (summed), and extra scalars to log."""
        raise NotImplementedError(f"{type(self).__name__} does not learn")

    def parameter_groups(self) -> list[dict[str, Any]]:
        """The Adam parameter groups (every parameter the losses train)."""
        raise NotImplementedError(f"{type(self).__name__} does not learn")

    def actor_step_due(self) -> bool:
        """Whether this gradient step also updates the actor and the targets (TD3 delays)."""
        return True

    # ----------------------------------------------------------------- the optimisation step
    def setup_optimizer(self) -> None:
        """Adam over ``parameter_groups`` (gradient clipping covers all of them), and the
        compiled step with ``algorithm.compile``. Call once the networks exist."""
        self.optimizer = torch.optim.Adam(self.parameter_groups(), lr=self.cfg.lr)
        self._clipped = [p for group in self.optimizer.param_groups for p in group["params"]]
        if self.cfg.compile:  # resolved by the trainer when null (auto)
            # One graph per value of step_actor; sample shapes are fixed by batch_size.
            self._update_step = torch.compile(self._update_step)

    def add_soft_target(self, online: nn.Module, target: nn.Module, tau: float) -> None:
        """Polyak-average ``target`` towards ``online`` after each actor step."""
        # Parameter views (the modules' own tensors, not copies).
        self._soft_targets.append(
            (TensorDict.from_module(target), TensorDict.from_module(online), tau)
        )

    def gradient_step(self, sample: TensorDictBase) -> dict[str, float]:
        """One optimiser step on ``sample``; returns the metrics as floats."""
        return {k: float(v) for k, v in self._gradient_step(sample).items()}

    def _gradient_step(self, sample: TensorDictBase) -> dict[str, torch.Tensor]:
        step_actor = self.actor_step_due()
        self.updates += 1
        return self._update_step(sample.to(self.device), step_actor)

    def _update_step(self, sample: TensorDictBase, step_actor: bool) -> dict[str, torch.Tensor]:
        """Losses, backward, clipping, Adam and the target updates: the whole step, which
        ``algorithm.compile`` hands to ``torch.compile`` in one piece (TorchRL's sota SAC)."""
        losses, extras = self.losses(sample, step_actor)
        sum(losses.values()).backward()
        if self.cfg.max_grad_norm is not None:
            grad_norm = torch.nn.utils.clip_grad_norm_(self._clipped, self.cfg.max_grad_norm)
        else:
            grad_norm = torch.full((), math.nan, device=self.device)
        self.optimizer.step()  # parameters without a gradient (TD3's actor off-steps) stay
        self.optimizer.zero_grad(set_to_none=True)
        if step_actor:
            self.update_targets()
        metrics = {k: v.detach() for k, v in losses.items()}
        metrics["grad_norm"] = grad_norm.detach()
        metrics.update({k: v.detach() for k, v in extras.items()})
        return metrics

    def update_targets(self) -> None:
        """Polyak-average every target network towards its online network."""
        if self.target_updater is not None:
            self.target_updater.step()
        for target, online, tau in self._soft_targets:
            target.data.lerp_(online.data, tau)
