"""``algorithm=dagger``: distil the MPPI planner into the project's actor, by DAgger.

The teacher is ``MPPIPlanner`` through the batched ``Labeller``
(``marl_uav.policies.labeller``); the student is the actor every learner has
(``model=mlp`` or ``tla``, flat or ``model.obs_encoder=set``; a ``TanhNormal`` head), so its
checkpoint evaluates, renders and benchmarks like any learner's.

It runs through the normal trainer, unchanged: each batch the collector gathers is one
DAgger round.

* **Collection** (``policy``): the student acts; in each env and slot, with probability
  ``beta``, the planner acts instead (planned from the state the observation and the step
  count describe), and that state's label is kept as it is. ``beta`` starts at
  ``algorithm.beta`` (1: the first round is the planner's own rollouts, plain behaviour
  cloning) and is multiplied by ``algorithm.beta_decay`` after every round.
* **Labelling** (``samples``): the round's other states (those the student chose the action
  in) become simulator snapshots in a TorchRL ``LazyMemmapStorage`` under
  ``<label_dir>/round_<r>/states``, labelled in resumable shards (``label_states``).
* **Aggregation and training**: every label so far sits in a replay buffer over a
  ``LazyMemmapStorage`` (on disk, ``<label_dir>/dataset``); ``updates_per_round`` minibatches
  of it train the actor on the planner's actions (``bc_updates`` after the first round).
  Each round logs ``fresh_action_error``, the student's error on the round's labels before
  it trains on them (states it never saw), beside the minibatches' ``action_error``.

Loss (``algorithm.loss``): ``nll``, the negative log-likelihood of the planner's action
under the student's tanh-Gaussian, or ``mse``, the squared error of its deterministic action
(the tanh of the mean) minus ``entropy_coef`` times the Gaussian's entropy.

Regret weighting (``algorithm.regret_weight`` = ``lambda``, with ``student_proposal``): each
label keeps the planner's predicted gain of its plan over the student's own closed loop from
that state (``LABEL_VALUE - PROPOSAL_VALUE``, both candidates of the same rollout), and a
label's loss is weighted ``(1 - lambda) + lambda gain / mean(gain)`` over the minibatch: the
states where following the student costs the most return count most (AggreVaTe's
cost-sensitive imitation, Ross & Bagnell 2014, with the student's proposal as the
baseline). 0 (the default) is plain DAgger.

Mirrored labels (``algorithm.mirror_labels=true``): the field's diagonal mirror is a
symmetry of the model (``marl_uav.core.symmetry``), so a label at a state is a label at its
mirror. Each minibatch mirrors a random half of its rows (observations and label actions;
torch's global generator, which the checkpoint keeps): twice the states at no labelling cost.

Across sizes (``scenario.n_uav_choices`` / ``n_sn_choices``, ``Capabilities.any_size``): a
round is labelled at its batch's size (its ``size.json``), the labels go into that size's
own storage (``<label_dir>/dataset_<U>uav_<N>sn``) and each minibatch comes from one size's
storage, drawn in proportion to its labels, with the student switched to that size.

Labels live outside git: ``algorithm.label_dir``, by default ``<run directory>/labels``. A
resumed run rebuilds the dataset from the rounds its checkpoint counted and labels the next
round from the states the killed process saved, if it saved them (no label twice).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers import RandomSampler

from marl_uav.algorithms.actor_critic import (
    ACTION_DIM,
    make_encoder,
    tanh_normal_actor,
    tanh_normal_log_prob,
)
from marl_uav.algorithms.base import Algorithm, Losses
from marl_uav.algorithms.capabilities import BuildContext, Capabilities
from marl_uav.algorithms.config import ModelConfig, PlannerConfig
from marl_uav.algorithms.finetune import StartsFromTrained
from marl_uav.algorithms.policy_callable import LearnedPolicy
from marl_uav.algorithms.registry import register_algorithm
from marl_uav.checks import ConfigError, check_choice, check_positive
from marl_uav.core.config import ScenarioConfig
from marl_uav.core.observation import ObservationLayout
from marl_uav.core.symmetry import is_mirror_symmetric, mirror_action, mirror_observation
from marl_uav.envs.keys import ACTION, LOC, OBSERVATION, SCALE, STEP_COUNT, WINDOW, WINDOW_MASK
from marl_uav.models import ActorNet
from marl_uav.policies.labeller import (
    GREEDY_VALUE,
    LABEL_ACTION,
    LABEL_VALUE,
    PROPOSAL_VALUE,
    Labeller,
    PlannerSettings,
    label_states,
    load_labels,
    load_states,
    save_states,
    snapshot_rows,
)
from marl_uav.policies.mppi import check_planner_settings, state_from_observations

LOSSES = ("nll", "mse")
# A round's (n_uav, n_sn), beside its states and labels.
ROUND_SIZE = "size.json"
Size = tuple[int, int]
# Which rows of a collected batch the planner acted in (their labels came with them).
LABELLED = "labelled"
# The planner noise of the collection's calls is seeded apart from the shards' seeds.
_COLLECTION_SEED_OFFSET = 1_000_000_007
_ROUND_SEED_STRIDE = 100_003


@dataclass
class DAggerConfig(PlannerConfig):
    """DAgger on MPPI labels; the planner's keys are ``PlannerConfig``'s (``gamma``: its
    discount, 1 the plain sum)."""

    lr: float = 1e-3
    max_grad_norm: float | None = 10.0
    compile: bool | None = False
    loss: str = "nll"
    entropy_coef: float = 1e-3
    batch_size: int = 256
    bc_updates: int = 500
    updates_per_round: int = 200
    beta: float = 1.0
    beta_decay: float = 0.5
    dataset_size: int = 200_000
    label_dir: str | None = None
    # The cheap teacher (64 x 1 iteration): 12x the labels/s of algorithm=mppi's 256 x 3,
    # at the same closed-loop AoI (docs/distillation.md).
    samples: int = 64
    iterations: int = 1
    student_proposal: bool = False
    chunk: int = 64
    # The student's start: a trained actor (a fine-tune's, for a second round), or None.
    init_actor: str | None = None
    # The teacher's budget by round: from round teacher_rounds[i] on, teacher_samples[i]
    # candidates and teacher_iterations[i] iterations (empty: samples and iterations).
    teacher_rounds: list[int] = field(default_factory=list)
    teacher_samples: list[int] = field(default_factory=list)
    teacher_iterations: list[int] = field(default_factory=list)
    # Weight of the regret weighting in [0, 1] (the module docstring); 0: plain DAgger.
    regret_weight: float = 0.0
    # Each minibatch mirrors a random half of its labels in x = y (marl_uav.core.symmetry).
    mirror_labels: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_teacher_schedule()
        self._check_regret_weight()
        check_choice("algorithm", "loss", self.loss, LOSSES)
        for key in ("batch_size", "updates_per_round", "dataset_size", "chunk"):
            check_positive("algorithm", key, getattr(self, key))
        if self.bc_updates < 0:
            raise ValueError(f"algorithm.bc_updates must be >= 0, got {self.bc_updates}")
        if self.entropy_coef < 0:
            raise ValueError(f"algorithm.entropy_coef must be >= 0, got {self.entropy_coef}")
        for key in ("beta", "beta_decay"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"algorithm.{key} must be in [0, 1], got {getattr(self, key)}")

    def _check_teacher_schedule(self) -> None:
        keys = ("teacher_rounds", "teacher_samples", "teacher_iterations")
        lengths = {key: len(getattr(self, key)) for key in keys}
        if len(set(lengths.values())) > 1:
            raise ConfigError(
                f"algorithm.teacher_rounds, teacher_samples and teacher_iterations must have "
                f"one entry per stage each, got lengths {lengths}"
            )
        rounds = list(self.teacher_rounds)
        if rounds and (rounds[0] != 0 or any(b <= a for a, b in itertools.pairwise(rounds))):
            raise ConfigError(
                f"algorithm.teacher_rounds must start at 0 and increase (the round each "
                f"teacher stage starts at), got {rounds}"
            )
        for i in range(len(rounds)):
            settings = self.teacher_at(rounds[i])
            try:
                check_planner_settings(**dataclasses.asdict(settings))
            except ValueError as error:
                raise ConfigError(f"algorithm.teacher_* stage {i}: {error}") from None

    def _check_regret_weight(self) -> None:
        weight = self.regret_weight
        if not (isinstance(weight, int | float) and math.isfinite(weight) and 0 <= weight <= 1):
            raise ConfigError(f"algorithm.regret_weight must be in [0, 1], got {weight!r}")
        if weight == 0:
            return
        if not self.student_proposal:
            raise ConfigError(
                "algorithm.regret_weight > 0 needs algorithm.student_proposal=true (the regret "
                "is the planner's gain over the student's proposal)"
            )
        least = min([self.samples, *map(int, self.teacher_samples)])
        if least < 3:
            raise ConfigError(
                f"algorithm.regret_weight > 0 needs at least 3 planner samples in every round "
                f"(the proposal is the third fixed candidate), got {least} (algorithm.samples "
                "or algorithm.teacher_samples)"
            )

    @property
    def value_keys(self) -> tuple[str, ...]:
        """The predicted returns a label keeps (``PROPOSAL_VALUE`` for the regret)."""
        extra = (PROPOSAL_VALUE,) if self.regret_weight > 0 else ()
        return (LABEL_VALUE, GREEDY_VALUE, *extra)

    def teacher_at(self, round_index: int) -> PlannerSettings:
        """The planner's settings in round ``round_index`` (the schedule's stage, or the
        fixed ``samples`` / ``iterations``)."""
        settings = self.planner_settings()
        stages = [i for i, start in enumerate(self.teacher_rounds) if start <= round_index]
        if not stages:
            return settings
        i = stages[-1]
        samples = int(self.teacher_samples[i])
        return dataclasses.replace(
            settings,
            samples=samples,
            iterations=int(self.teacher_iterations[i]),
            elites=min(self.elites, samples),
        )


def size_of(scenario: ScenarioConfig) -> Size:
    """``(n_uav, n_sn)``: what a label storage holds one of."""
    return scenario.n_uav, scenario.n_sn


class PlannerMixture(TensorDictModuleBase):
    """After the student's action: with probability ``beta`` per env, the planner's action
    instead, with its label (``LABELLED`` marks those rows)."""

    def __init__(self, owner: DAgger) -> None:
        super().__init__()
        self.owner = owner
        self.in_keys = [OBSERVATION, STEP_COUNT, ACTION]
        self.out_keys = [ACTION, LABEL_ACTION, *owner.cfg.value_keys, LABELLED]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        owner = self.owner
        obs, action = td.get(OBSERVATION), td.get(ACTION)
        n = obs.shape[0]
        use = torch.rand(n, generator=owner.mixture_generator) < owner.beta
        values = {key: torch.zeros(n, device=obs.device) for key in owner.cfg.value_keys}
        labels = TensorDict({LABEL_ACTION: torch.zeros_like(action), **values}, batch_size=[n])
        if use.any():
            t = td.get(STEP_COUNT).reshape(n)[use]
            rows = snapshot_rows(state_from_observations(obs[use], owner.scenario, t))
            planned = owner.labeller.plan_chunk(rows, _COLLECTION_SEED_OFFSET + owner.plan_calls)
            owner.plan_calls += 1
            labels[use] = planned.to(obs.device)
            action = action.clone()
            action[use] = planned.get(LABEL_ACTION).to(action)
        td.set(ACTION, action)
        td.update(labels)
        td.set(LABELLED, use)
        return td


@register_algorithm("dagger", DAggerConfig)
class DAgger(StartsFromTrained, Algorithm):
    """DAgger: the project's actor trained on the MPPI planner's actions at the states it
    visits (see the module docstring)."""

    # No random warm-up: every round labels the current student's (or the planner's) own
    # visits. algorithm.init_actor: a second round from a trained (fine-tuned) actor.
    # Across sizes (scenario.n_uav_choices / n_sn_choices): one label storage per size.
    capabilities: ClassVar[Capabilities] = Capabilities(
        random_warmup=False, pretrained_start=True, any_size=True
    )

    def __init__(
        self,
        cfg: DAggerConfig,
        model: ModelConfig,
        scenario: ScenarioConfig,
        env: Any,
        device: str | torch.device,
        *,
        context: BuildContext | None = None,
    ) -> None:
        super().__init__(cfg, model, scenario, env, device, context=context)
        if cfg.mirror_labels and not is_mirror_symmetric(scenario):
            raise ConfigError(
                "algorithm.mirror_labels=true needs the BS on the field's diagonal x = y "
                f"(scenario.bs_position [x, x, z]), got {scenario.bs_position}"
            )
        # The actor trains its own encoder (nothing else would train a shared one).
        self.input_keys = [OBSERVATION] if model.encoder == "mlp" else [WINDOW, WINDOW_MASK]
        head = ActorNet(
            make_encoder(model, scenario), ACTION_DIM, model.actor_hidden, model.activation
        )
        module = TensorDictModule(head, in_keys=self.input_keys, out_keys=[LOC, SCALE])
        self.actor = tanh_normal_actor(module, env.full_action_spec[ACTION]).to(self.device)
        self.beta = float(cfg.beta)
        self.rounds = 0
        self.plan_calls = 0
        self.mixture_generator = torch.Generator().manual_seed(int(cfg.seed))
        # The run's own scenario: it names the datasets and sizes a round without size.json.
        self.built_scenario = scenario
        self._labellers: dict[Size, Labeller] = {}
        self._buffers: dict[Size, TensorDictReplayBuffer] | None = None
        self._scenarios: dict[Size, ScenarioConfig] = {size_of(scenario): scenario}
        self._policy = TensorDictSequential(self.actor, PlannerMixture(self))
        self._round_metrics: dict[str, float] = {}
        self.setup_optimizer()

    # ----------------------------------------------------------------- what the trainer calls
    @property
    def policy(self) -> TensorDictSequential:
        return self._policy

    def evaluation_policy(self, deterministic: bool = True) -> Callable[[torch.Tensor], Any]:
        """The student alone (no planner)."""
        return LearnedPolicy(self.actor, self.model.window, deterministic=deterministic)

    @property
    def labeller(self) -> Labeller:
        """The current round's teacher (rebuilt where the schedule moves to a new stage)."""
        c: DAggerConfig = self.cfg
        settings = c.teacher_at(self.rounds)
        size = size_of(self.scenario)  # one teacher per size (training across sizes)
        labeller = self._labellers.get(size)
        if labeller is not None and (
            labeller.settings != settings or labeller.scenario != self.scenario
        ):
            labeller = None
        if labeller is None:
            proposal = None
            if c.student_proposal:
                proposal = LearnedPolicy(self.actor, self.model.window, deterministic=True)
            labeller = Labeller(
                self.scenario,
                settings,
                chunk=c.chunk,
                seed=c.seed,
                num_threads=c.num_threads,
                proposal=proposal,
                keep_proposal_value=c.regret_weight > 0,
            )
            self._labellers[size] = labeller
        return labeller

    def sized_modules(self) -> list[torch.nn.Module]:
        """The student (the labellers follow ``self.scenario``)."""
        return [self.actor]

    def label_dir(self) -> Path:
        """Where the rounds' states and labels go (``algorithm.label_dir``, or the run's)."""
        if self.cfg.label_dir is not None:
            return Path(self.cfg.label_dir)
        if self.run_dir is not None:
            return Path(self.run_dir) / "labels"
        if not hasattr(self, "_scratch"):  # built outside a run (a bench, a notebook)
            self._scratch = Path(tempfile.mkdtemp(prefix="dagger_labels_"))
        return self._scratch

    def _actor_targets(self) -> tuple[ActorNet, torch.nn.Module]:
        net = self.actor.module[0].module
        return net, net.encoder

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        metrics = super().update(batch)
        metrics.update(self._round_metrics)
        return metrics

    def state_dict(self) -> dict[str, Any]:
        return {
            **super().state_dict(),
            "actor": self.actor.state_dict(),
            "beta": self.beta,
            "rounds": self.rounds,
            "plan_calls": self.plan_calls,
            "mixture_generator": self.mixture_generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.actor.load_state_dict(state["actor"])
        self.beta = float(state["beta"])
        self.rounds = int(state["rounds"])
        self.plan_calls = int(state["plan_calls"])
        self.mixture_generator.set_state(state["mixture_generator"])
        self._buffers = None  # rebuilt from the label directory before the next update

    # ----------------------------------------------------------------- hooks of a learner
    def samples(self, batch: TensorDictBase) -> Iterator[TensorDictBase]:
        start = time.perf_counter()
        self._dataset()
        online, labels = self._label_round(batch)
        size = size_of(self.scenario)
        self._scenarios[size] = self.scenario
        rows = [self._training_rows(part) for part in (online, labels) if part.shape[0]]
        for part in rows:
            self._size_buffer(size).extend(part)
        labelled = online.shape[0] + labels.shape[0]
        seconds = time.perf_counter() - start
        updates = self.cfg.bc_updates if self.rounds == 0 else self.cfg.updates_per_round
        self._round_metrics = {
            "beta": self.beta,
            "round": float(self.rounds),
            "labels": float(self.label_count()),
            "planner_actions": float(online.shape[0]),
            "label_seconds": seconds,
            "labels_per_second": labelled / seconds if seconds > 0 else math.nan,
            # The student's error on states it has not trained on yet (its generalisation),
            # against the minibatches' action_error on those it has.
            "fresh_action_error": self.label_error(torch.cat(rows))["action_error"],
        }
        if self.cfg.regret_weight > 0:  # how far the student is behind its teacher
            parts = [p for p in (online, labels) if p.shape[0]]
            gains = [p.get(LABEL_VALUE) - p.get(PROPOSAL_VALUE) for p in parts]
            self._round_metrics["label_regret"] = float(torch.cat(gains).mean())
        if self.cfg.teacher_rounds:  # which stage of the schedule labelled this round
            teacher = self.labeller.settings
            self._round_metrics["teacher_samples"] = float(teacher.samples)
            self._round_metrics["teacher_iterations"] = float(teacher.iterations)
        self.rounds += 1
        self.beta *= self.cfg.beta_decay
        yield from self._minibatches(updates)

    def _minibatches(self, updates: int) -> Iterator[TensorDictBase]:
        """``updates`` minibatches, each of one size's storage: with several sizes, one is
        drawn per minibatch in proportion to its labels (torch's generator, which the
        checkpoint keeps) and the student switched to it for that step; then back to the
        round's size."""
        round_scenario = self.scenario
        sizes = list(self._buffers)
        weights = torch.tensor([len(self._buffers[s]) for s in sizes], dtype=torch.float)
        for _ in range(updates):
            size = sizes[0] if len(sizes) == 1 else sizes[int(torch.multinomial(weights, 1))]
            self.set_scenario(self._scenario_at(size))
            sample = self._buffers[size].sample()
            yield self._mirror_half(sample) if self.cfg.mirror_labels else sample
        self.set_scenario(round_scenario)

    def _mirror_half(self, sample: TensorDictBase) -> TensorDictBase:
        """``sample`` with a random half of its rows replaced by their mirrors: observations
        (each frame of a window) and label actions; the window mask and values as they are."""
        flip = torch.rand(sample.shape[0]) < 0.5
        layout = ObservationLayout.from_scenario(self.scenario)
        for key in (k for k in self.input_keys if k != WINDOW_MASK):
            x = sample.get(key)
            frames = x.unflatten(-1, (-1, layout.obs_dim))  # (..., T, obs_dim); T = 1 unwindowed
            mirrored = mirror_observation(frames, layout).flatten(-2)
            sample.set(key, torch.where(flip.view(-1, *[1] * (x.dim() - 1)), mirrored, x))
        action = sample.get(LABEL_ACTION)
        sample.set(LABEL_ACTION, torch.where(flip.view(-1, 1, 1), mirror_action(action), action))
        return sample

    def _scenario_at(self, size: Size) -> ScenarioConfig:
        if size not in self._scenarios:  # a round before a resume
            self._scenarios[size] = self.built_scenario.at_size(*size)
        return self._scenarios[size]

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        dist = self.actor.get_dist(sample)
        target = sample.get(LABEL_ACTION)
        mean = dist.deterministic_sample
        error = (mean - target).square().sum(-1).mean()
        entropy = torch.log(sample.get(SCALE)).sum(-1).mean()  # Gaussian's, up to a constant
        extras = {"action_error": error.detach(), "log_scale": entropy.detach()}
        if self.cfg.loss == "nll":
            per_label, bonus = -tanh_normal_log_prob(dist, target), 0.0
        else:
            per_label, bonus = (mean - target).square().sum(-1), self.cfg.entropy_coef * entropy
        if self.cfg.regret_weight > 0:
            lam = self.cfg.regret_weight
            gain = (sample.get(LABEL_VALUE) - sample.get(PROPOSAL_VALUE)).clamp(min=0.0)
            weight = (1 - lam) + lam * gain / gain.mean().clamp(min=1e-8)  # mean 1
            # a label is a state: its UAVs' terms share its weight
            per_label = weight.unsqueeze(-1) * per_label
            extras["regret"] = gain.mean().detach()
        return {"loss_bc": per_label.mean() - bonus}, extras

    def label_error(self, rows: TensorDictBase, batch_size: int = 1024) -> dict[str, float]:
        """The means over ``rows`` (the student's inputs and ``LABEL_ACTION``) of
        ``losses``' ``action_error`` and ``loss_bc``, without gradients."""
        sums = {"action_error": 0.0, "loss_bc": 0.0}
        with torch.no_grad():
            for start in range(0, rows.shape[0], batch_size):
                chunk = rows[start : start + batch_size].to(self.device)
                losses, extras = self.losses(chunk, step_actor=False)
                sums["action_error"] += float(extras["action_error"]) * chunk.shape[0]
                sums["loss_bc"] += float(losses["loss_bc"]) * chunk.shape[0]
        return {key: value / rows.shape[0] for key, value in sums.items()}

    def parameter_groups(self) -> list[dict[str, Any]]:
        return [{"params": list(self.actor.parameters())}]

    # ----------------------------------------------------------------- rounds
    def _training_rows(self, rows: TensorDictBase) -> TensorDict:
        keys = (LABEL_VALUE, PROPOSAL_VALUE) if self.cfg.regret_weight > 0 else ()
        return rows.select(*self.input_keys, LABEL_ACTION, *keys).to_tensordict().to("cpu")

    def _dataset(self) -> dict[Size, TensorDictReplayBuffer]:
        """Every label of the rounds done so far, one storage per ``(n_uav, n_sn)`` (rebuilt
        from disk after a resume, each round at the size its ``size.json`` says)."""
        if self._buffers is not None:
            return self._buffers
        self._buffers = {}
        for r in range(self.rounds):
            rdir = self._round_dir(r)
            size = self._round_size(rdir)
            for part in self._load_round(rdir):
                if part.shape[0]:
                    self._size_buffer(size).extend(self._training_rows(part))
        return self._buffers

    def label_count(self) -> int:
        """Every label the student trains on, over the sizes' storages."""
        return sum(len(buffer) for buffer in self._dataset().values())

    def _size_buffer(self, size: Size) -> TensorDictReplayBuffer:
        """The labels of one size: ``<label_dir>/dataset`` (``dataset_<U>uav_<N>sn`` when
        the run draws its sizes), made empty when first asked for."""
        if size not in self._buffers:
            name = "dataset"
            if self.built_scenario.draws_sizes:
                name = f"dataset_{size[0]}uav_{size[1]}sn"
            path = self.label_dir() / name
            if path.exists():
                shutil.rmtree(path)
            self._buffers[size] = TensorDictReplayBuffer(
                storage=LazyMemmapStorage(self.cfg.dataset_size, scratch_dir=path),
                sampler=RandomSampler(),
                batch_size=self.cfg.batch_size,
            )
        return self._buffers[size]

    def _round_size(self, rdir: Path) -> Size:
        path = rdir / ROUND_SIZE
        if not path.exists():  # a round of a run at one size
            return size_of(self.built_scenario)
        size = json.loads(path.read_text())
        return int(size["n_uav"]), int(size["n_sn"])

    def _round_dir(self, r: int) -> Path:
        return self.label_dir() / f"round_{r:05d}"

    def _label_round(self, batch: TensorDictBase) -> tuple[TensorDict, TensorDict]:
        """This round's labels: those the collection brought, and those of the other states
        (saved, then labelled in shards; a killed round's saved states are labelled instead
        of this batch's)."""
        rdir = self._round_dir(self.rounds)
        if not (rdir / "states").exists():
            if rdir.exists():  # killed before its states were saved: start it again
                shutil.rmtree(rdir)
            rows = self._state_rows(batch)
            done = rows.get(LABELLED)
            rows = rows.exclude(LABELLED)
            online = rows[done]
            if online.shape[0]:
                online.memmap(rdir / "online")
            size = dict(zip(("n_uav", "n_sn"), size_of(self.scenario), strict=True))
            rdir.mkdir(parents=True, exist_ok=True)
            (rdir / ROUND_SIZE).write_text(json.dumps(size))
            save_states(rows[~done].exclude(LABEL_ACTION, *self.cfg.value_keys), rdir / "states")
        # Each round's shards draw their own planner noise (seeds apart from other rounds').
        self.labeller.seed = self.cfg.seed + _ROUND_SEED_STRIDE * self.rounds
        labels = label_states(load_states(rdir / "states"), rdir / "labels", self.labeller)
        return self._load_online(rdir), labels

    def _load_round(self, rdir: Path) -> tuple[TensorDict, TensorDict]:
        """A finished round's labels: the collection's and the shards'."""
        return self._load_online(rdir), load_labels(rdir / "labels")

    @staticmethod
    def _load_online(rdir: Path) -> TensorDict:
        path = rdir / "online"
        if not path.exists():
            return TensorDict({}, batch_size=[0])
        return TensorDict.load_memmap(path).to_tensordict()

    def _state_rows(self, batch: TensorDictBase) -> TensorDict:
        """The batch's states, flattened: the student's inputs, the snapshot and, where the
        planner acted, its label."""
        flat = batch.reshape(-1)
        n = flat.shape[0]
        t = flat.get(STEP_COUNT).reshape(n)
        state = state_from_observations(flat.get(OBSERVATION), self.scenario, t)
        rows = flat.select(*self.input_keys, LABEL_ACTION, *self.cfg.value_keys, LABELLED)
        rows = rows.to_tensordict().to("cpu")
        rows.update(snapshot_rows(state).to("cpu"))
        return rows
