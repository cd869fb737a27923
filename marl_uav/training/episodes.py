"""Evaluate a policy over K episodes run side by side in one batched env.

The env is the one the method trains on (``marl_uav.training.environment``: the same
transforms, the observation window included), seeded with the evaluation seed, and it is
stepped through TorchRL's ``env.rollout`` under deterministic exploration, as TorchRL's
sota scripts and BenchMARL evaluate. A learned policy is its TorchRL module as trained; a
heuristic or the planner is an ``ObservationPolicy`` (``marl_uav.policies.modules``) on
the same env. ``run_episodes`` returns per-episode, per-agent tensors (for notebooks and
plots) from the env's step outputs (reward and infos); ``evaluate`` reduces them to the
headline metrics of the paper: time-averaged AoI, energy, forwarded fraction Q, coverage
and the agents' returns.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from marl_uav.algorithms.policy_callable import LearnedPolicy
from marl_uav.console.progress import progress_bar
from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.envs.keys import INFO, OBSERVATION, OBSERVATION_PARTS, REWARD, STATE, WINDOW
from marl_uav.models.set_encoder import frozen_weights
from marl_uav.policies.heuristics import make_heuristic
from marl_uav.policies.modules import ObservationPolicy
from marl_uav.training import metrics
from marl_uav.training.environment import make_environment, model_window

PolicyLike = Callable[[Tensor], Tensor]


@dataclass
class EvaluationPolicy:
    """What steps the evaluation env: a TorchRL policy and what it needs of the env.

    Attributes:
        module: reads the env's keys, writes ``ACTION``.
        window: the observation window the module reads (the env's ``CatFrames``), or
            ``None``.
        exploration: the exploration type it acts under (deterministic: the mode).
    """

    module: TensorDictModuleBase
    window: int | None = None
    exploration: ExplorationType = ExplorationType.DETERMINISTIC


def evaluation_policy(policy: Any, scenario: ScenarioConfig, seed: int = 0) -> EvaluationPolicy:
    """The TorchRL policy that ``policy`` stands for, and the window it reads.

    Args:
        policy: a heuristic name (``random``, ``static``, ``greedy``, built with ``seed``);
            an algorithm (anything with ``evaluation_policy``: a learner's deterministic
            TorchRL module as trained, reading the window its model trained with, or an
            evaluation-only algorithm's callable); a ``LearnedPolicy``; a TorchRL module;
            an ``EvaluationPolicy``; or a callable ``(B, U, obs_dim) -> (B, U, 2)`` (a
            heuristic, the MPPI planner).
        scenario: the scenario a heuristic given by name is built for.
        seed: seed of a heuristic given by name.

    Raises:
        TypeError: ``policy`` is none of these.
    """
    if isinstance(policy, EvaluationPolicy):
        return policy
    if isinstance(policy, str):
        return EvaluationPolicy(ObservationPolicy(make_heuristic(policy, scenario, seed=seed)))
    if callable(getattr(policy, "evaluation_policy", None)):
        inner = policy.evaluation_policy(deterministic=True)
        if isinstance(inner, LearnedPolicy):  # the module and window the algorithm trained
            return EvaluationPolicy(inner.module, model_window(policy.model), inner.exploration)
        return evaluation_policy(inner, scenario, seed)
    if isinstance(policy, LearnedPolicy):
        return EvaluationPolicy(policy.module, policy.window, policy.exploration)
    if isinstance(policy, TensorDictModuleBase):
        return EvaluationPolicy(policy)
    if not callable(policy):
        raise TypeError(
            f"policy must be a heuristic name, an algorithm or a callable, got {type(policy)!r}"
        )
    return EvaluationPolicy(ObservationPolicy(policy))


def make_evaluation_env(
    policy: EvaluationPolicy,
    scenario: ScenarioConfig,
    episodes: int,
    seed: int,
    device: str | torch.device = "cpu",
) -> EnvBase:
    """The env ``policy`` trains on, with ``episodes`` environments seeded with ``seed``
    (the starts of ``Simulator(scenario, episodes, seed=seed)``)."""
    return make_environment(scenario, episodes, window=policy.window, device=device, seed=seed)


def simulator_of(env: EnvBase) -> Simulator:
    """The batched simulator under the evaluation env (its native base env)."""
    return getattr(env, "base_env", env).sim


@dataclass
class EpisodeStats:
    """What K episodes produced. ``K`` episodes, ``T`` slots, ``U`` UAVs, ``S`` SNs.

    Attributes:
        rewards: ``(K, T, U)`` reward of every agent in every slot.
        energy: ``(K, U)`` energy of every UAV over the episode, in J.
        aoi: ``(K, T)`` slot AoI ``A(t)`` (mean over SNs after the update), in slots.
        q: ``(K, T)`` forwarded fraction ``Q`` of every slot.
        coverage: ``(K, U)`` share of the ``S T`` SN-slots served by each UAV (the sum
            over UAVs is the share served at all, since an SN has at most one UAV).
        rate_bs: ``(K, T)`` beamforming rate to the BS, in bit/s.
        speed: ``(K, T, U)`` flying speed, in m/s.
        collisions: ``(K, U)`` number of slots each UAV was in a collision.
        out_of_bounds: ``(K, U)`` number of slots each UAV aimed outside the area.
        trajectories: ``(K, T + 1, U, 2)`` UAV positions, from the start to the last slot.
        sn_pos: ``(K, S, 2)`` SN positions of the episodes, in metres (``None`` if unknown).
    """

    rewards: Tensor
    energy: Tensor
    aoi: Tensor
    q: Tensor
    coverage: Tensor
    rate_bs: Tensor
    speed: Tensor
    collisions: Tensor
    out_of_bounds: Tensor
    trajectories: Tensor
    sn_pos: Tensor | None = None

    @property
    def returns(self) -> Tensor:
        """``(K, U)`` undiscounted episode return of every agent."""
        return self.rewards.sum(1)

    @property
    def time_avg_aoi(self) -> Tensor:
        """``(K,)`` time-averaged AoI of every episode (mean of ``A(t)`` over its slots)."""
        return self.aoi.mean(1)

    @property
    def energy_kj(self) -> Tensor:
        """``(K,)`` energy of all UAVs together per episode, in kJ."""
        return self.energy.sum(1) / 1e3

    @property
    def total_coverage(self) -> Tensor:
        """``(K,)`` share of SN-slots served by some UAV."""
        return self.coverage.sum(1)

    @property
    def energy_kj_uav(self) -> list[float]:
        """Each UAV's energy per episode, in kJ (the mean in J, then scaled)."""
        return [float(self.energy[:, j].mean()) / 1e3 for j in range(self.energy.shape[1])]

    @property
    def collision_rate(self) -> float:
        """Share of UAV-slots in a collision."""
        return float(self.collisions.sum()) / (self.collisions.numel() * self.aoi.shape[1])

    @property
    def out_of_bounds_rate(self) -> float:
        """Share of UAV-slots that aimed outside the area."""
        return float(self.out_of_bounds.sum()) / (self.out_of_bounds.numel() * self.aoi.shape[1])


# What the policy reads and the metrics never do: not kept past the step (stacking them
# would copy every observation, and the window ``window`` times over).
UNSTORED = (WINDOW, OBSERVATION, OBSERVATION_PARTS, STATE)


@torch.no_grad()
def rollout(
    policy: EvaluationPolicy,
    env: EnvBase,
    steps: int,
    callback: Callable[[Simulator], None] | None = None,
) -> TensorDictBase:
    """Reset every environment of ``env`` and roll ``policy`` out for ``steps`` slots with
    ``env.rollout``, under the policy's exploration type.

    Args:
        policy: the TorchRL policy and its exploration type.
        env: the evaluation env (``make_evaluation_env``).
        steps: slots to run (at most an episode: no env is reset on the way).
        callback: called with the simulator once reset and after every slot (the
            trajectory, the GIF's frames, a progress bar).

    Returns:
        The rollout, batch ``(num_envs, steps)``, a lazy stack: the steps but the last lack
        the observations (``UNSTORED``: the window, the flat vector, its parts, the state),
        which the policy has read by then and the metrics never do.
    """
    sim = simulator_of(env)
    start = env.reset()
    if callback is not None:
        callback(sim)

    def after_step(_env: EnvBase, step: TensorDictBase) -> None:
        # ``step`` is the stored step; the next step's tensordict has its own containers.
        nxt = step.get("next")
        for key in UNSTORED:
            step.pop(key, None)
            nxt.pop(key, None)
        if callback is not None:
            callback(sim)

    # The weights do not change during a rollout: the set encoder folds its attention once.
    with set_exploration_type(policy.exploration), frozen_weights(policy.module):
        # TorchRL calls the callback after every step but the last.
        out = env.rollout(
            steps,
            policy.module,
            callback=after_step,
            auto_reset=False,
            tensordict=start,
            break_when_any_done=False,
            # The module writes ACTION (ObservationPolicy, or an algorithm's trained policy):
            # no per-step check of its output.
            trust_policy=True,
        )
    if callback is not None:
        callback(sim)
    return out


@torch.no_grad()
def run_episodes(
    policy: Any,
    env: EnvBase | Simulator,
    max_steps: int | None = None,
    progress: bool = False,
) -> EpisodeStats:
    """Reset every environment of ``env`` and run ``policy`` for one episode in each.

    Args:
        policy: anything ``evaluation_policy`` takes (an algorithm, a heuristic callable or
            name, a TorchRL module).
        env: the evaluation env (``make_evaluation_env``: its ``num_envs`` is the number of
            episodes ``K``, its seed fixes the starts), or a ``Simulator`` whose episodes
            to run (its state, the generator's included, is copied into the env the
            policy trains on, and the end state back).
        max_steps: slots to run; default (and at most) the scenario's ``episode_length``.
        progress: a tqdm bar over the slots (on a terminal only, ``marl_uav.console.progress``).
    """
    given = env if isinstance(env, Simulator) else None
    if given is not None:
        cfg = given.config
        resolved = evaluation_policy(policy, cfg)
        env = make_evaluation_env(resolved, cfg, given.num_envs, seed=0, device=given.device)
        simulator_of(env).restore(given.snapshot())
    else:
        cfg = simulator_of(env).config
        resolved = evaluation_policy(policy, cfg)
    steps = cfg.episode_length if max_steps is None else int(max_steps)
    if not 1 <= steps <= cfg.episode_length:
        raise ValueError(f"max_steps must be in [1, {cfg.episode_length}], got {steps}")
    desc = f"{env.batch_size[0]} episodes"
    # leave=False: the bar gives way to the caller's own line (or its outer bar) when done.
    bar = progress_bar(enabled=progress, total=steps, desc=desc, unit="slot", leave=False)
    positions: list[Tensor] = []

    def record(sim: Simulator) -> None:
        if positions:
            bar.update(1)
        positions.append(sim.uav_pos.clone())

    td = rollout(resolved, env, steps, record)
    bar.close()
    if given is not None:  # the given simulator ends where its episodes end, as if stepped
        given.restore(simulator_of(env).snapshot())
    nxt = td.get("next")
    info = nxt.get(INFO)
    # The slot-wide infos are repeated over the agents: one copy.
    served = info.get("served")
    return EpisodeStats(
        rewards=nxt.get(REWARD).squeeze(-1),
        energy=info.get("energy").sum(1),
        aoi=info.get("aoi_mean")[..., 0].contiguous(),
        q=info.get("q_fraction")[..., 0].contiguous(),
        coverage=served.sum(1) / (cfg.n_sn * steps),
        rate_bs=info.get("rate_bs")[..., 0].contiguous(),
        speed=info.get("speed"),
        collisions=info.get("collision").sum(1).to(torch.long),
        out_of_bounds=info.get("out_of_bounds").sum(1).to(torch.long),
        trajectories=torch.stack(positions, 1),
        sn_pos=simulator_of(env).sn_pos.clone(),
    )


def summarize(stats: EpisodeStats) -> dict[str, float]:
    """Reduce ``EpisodeStats`` to the scalar metrics of ``marl_uav.training.metrics``.

    Each evaluated row in the table's order: its value (the mean over episodes of its
    ``of``; per agent, ``<name>_<j>`` for every UAV), then ``<name>_std`` (standard
    deviation across episodes, ddof 1; 0 for one episode) for a row with ``spread``; and
    ``episodes``. Keys today: ``time_avg_aoi``, ``energy_kj``, ``q_fraction``,
    ``coverage``, ``return_mean``, ``return_uav_{j}``, ``energy_kj_uav_{j}``,
    ``coverage_uav_{j}``, ``collision_rate``, ``out_of_bounds_rate`` and the stds of
    ``time_avg_aoi``, ``energy_kj``, ``coverage`` and ``return_mean``.
    """
    k = stats.rewards.shape[0]
    out: dict[str, float] = {}
    for row in metrics.evaluated():
        value = getattr(stats, row.of)
        if row.per_agent:
            if isinstance(value, Tensor):
                value = [float(value[:, j].mean()) for j in range(value.shape[1])]
            out.update(zip(row.columns(len(value)), map(float, value), strict=True))
            continue
        out[row.name] = float(value.mean()) if isinstance(value, Tensor) else float(value)
        if row.spread:  # the spread of the per-episode values
            per_episode = value.reshape(k, -1).mean(1) if value.dim() > 1 else value
            out[f"{row.name}_std"] = float(per_episode.std()) if k > 1 else 0.0
    out["episodes"] = k
    return out


def evaluate(
    policy: PolicyLike | str | Any,
    scenario: str | ScenarioConfig | dict[str, Any] = "paper",
    episodes: int = 10,
    seed: int = 0,
    device: str | torch.device = "cpu",
    progress: bool = False,
    max_steps: int | None = None,
    **overrides: Any,
) -> dict[str, float]:
    """Run ``episodes`` episodes at once in one batched env (``make_evaluation_env``), the
    starts of ``Simulator(cfg, episodes, seed=seed)``.

    The same ``seed`` gives the same starts; a policy given by name is built with that
    seed too, so the whole evaluation repeats exactly. (A policy object with its own
    generator, such as ``RandomPolicy``, continues its stream: build a fresh one to repeat.)

    Args:
        policy: an algorithm (a learner: its TorchRL policy as trained), a heuristic name
            (``random``, ``static``, ``greedy``), a callable ``(B, U, obs_dim) -> (B, U, 2)``
            or a TorchRL module (``evaluation_policy``).
        scenario: a preset name, a ``ScenarioConfig`` or a mapping of its fields.
        episodes: number of episodes ``K`` (the simulator's batch size).
        seed: seed of the simulator (UAV starts, resampled layouts).
        device: torch device of the env.
        progress: a tqdm bar over the slots (on a terminal only).
        max_steps: slots per episode; default the scenario's ``episode_length``.
        **overrides: scenario fields by name, e.g. ``n_sn=30``.

    Returns:
        The metrics of ``summarize``: ``time_avg_aoi``, ``energy_kj``, ``q_fraction``,
        ``coverage``, ``return_mean``, ``return_uav_{j}``, ``episodes`` and stds.
    """
    cfg = make_scenario(scenario, **overrides)
    resolved = evaluation_policy(policy, cfg, seed)
    env = make_evaluation_env(resolved, cfg, episodes, seed, device)
    return summarize(run_episodes(resolved, env, max_steps=max_steps, progress=progress))
