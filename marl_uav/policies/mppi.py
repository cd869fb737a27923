"""MPPI over the simulator itself: a privileged planning reference, not a competitor.

The planner reads the full state from the observations (which hold every UAV and SN
position and every AoI), knows every equation of MODEL.md and rolls the batched
``Simulator`` forward to score its plans. No learner has that model, so its AoI is an
upper bound (within its planning budget) of what the learners could reach, not a baseline
they are expected to beat.

At every slot, for every environment of the batch:

1. Greedy warm start: ``GreedyPolicy`` is run closed-loop for ``H`` slots from the present;
   its actions are candidate 0 of every iteration. The step is deterministic, so this
   open-loop sequence replays greedy exactly and the chosen plan never scores below it.
2. ``iterations`` rounds: ``K`` joint action sequences ``(H, N_UAV, 2)`` (candidate 0 greedy,
   then the best plan so far and the centre, unperturbed, the rest the centre plus Gaussian
   noise, projected on the unit disc) are rolled out from the present in one batched call
   (``Simulator.branch``: ``B`` environments become ``B K``) and scored by the fleet's
   summed reward ``sum_h gamma^h sum_j r_j`` over the slots left in the episode. The
   centre moves to the softmax-weighted mean of the candidates (``method="mppi"``,
   weights ``exp((R - max R) / (temperature std R))``) or to the mean of the best
   ``elites`` (``method="cem"``, which also refits the noise scale to them). The first
   round's centre is the previous slot's plan shifted by one slot (half the noisy
   candidates) and greedy's sequence (the other half).
3. The first action of the best sequence seen is applied; that sequence, shifted by one
   slot, is the next slot's warm start.

A ``proposal`` policy (e.g. a distilled student, ``marl_uav.algorithms.dagger``) is run
closed-loop like greedy: its sequence is one more unperturbed candidate of the first round
and, where there is no previous plan, the first round's warm centre in place of greedy's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import torch
from torch import Tensor

from marl_uav.core.config import ScenarioConfig
from marl_uav.core.simulator import Simulator, SimulatorState, torch_threads
from marl_uav.policies.heuristics import GreedyPolicy, parse_observation

METHODS = ("mppi", "cem")


class Plan(NamedTuple):
    """What one planning call produced, for every environment of the batch.

    Attributes:
        action: ``(B, N_UAV, 2)`` the action to apply now.
        sequence: ``(B, H, N_UAV, 2)`` the chosen joint action sequence (``action`` first).
        value: ``(B,)`` its predicted return over the horizon (fleet reward, discounted).
        greedy_value: ``(B,)`` the predicted return of greedy's sequence from the same state.
        proposal_value: ``(B,)`` that of the proposal's closed-loop sequence (a candidate of
            the first round), or ``None`` without a proposal or with fewer than 3 samples.
    """

    action: Tensor
    sequence: Tensor
    value: Tensor
    greedy_value: Tensor
    proposal_value: Tensor | None = None


def check_planner_settings(
    samples: int,
    horizon: int,
    iterations: int,
    temperature: float,
    noise_std: float,
    discount: float,
    method: str,
    elites: int,
    section: str = "",
) -> None:
    """Reject bad planner settings with the key named (``section`` is its prefix).

    Raises:
        ValueError: a count too small, a non-positive temperature, a negative noise scale,
            a discount outside ``(0, 1]``, an unknown method or more elites than samples.
    """
    prefix = f"{section}." if section else ""
    for key, value, least in (("samples", samples, 2), ("horizon", horizon, 1)):
        if value < least:
            raise ValueError(f"{prefix}{key} must be an integer >= {least}, got {value!r}")
    if iterations < 1:
        raise ValueError(f"{prefix}iterations must be an integer >= 1, got {iterations!r}")
    if not temperature > 0:
        raise ValueError(f"{prefix}temperature must be > 0, got {temperature!r}")
    if not noise_std >= 0:
        raise ValueError(f"{prefix}noise_std must be >= 0, got {noise_std!r}")
    if not 0.0 < discount <= 1.0:
        raise ValueError(f"{prefix}discount must be in (0, 1], got {discount!r}")
    if method not in METHODS:
        raise ValueError(f"{prefix}method must be one of {list(METHODS)}, got {method!r}")
    if not 1 <= elites <= samples:
        raise ValueError(f"{prefix}elites must be in [1, samples={samples}], got {elites!r}")


def state_from_observations(obs: Tensor, config: ScenarioConfig, t: Tensor) -> SimulatorState:
    """The simulator state that ``(B, N_UAV, obs_dim)`` observations describe.

    Observations hold every position and AoI (normalised; undone here, exact up to float
    rounding, and AoI saturates at ``T``); the slot counter ``t`` ``(B,)`` is not in them.
    """
    view = parse_observation(obs, config)
    return SimulatorState(
        uav_pos=view.uav_pos[..., 0, :],
        sn_pos=view.sn_pos[:, 0],
        aoi=view.aoi[:, 0],
        t=t,
        # The step draws no random numbers; any generator state will do.
        generator_state=torch.Generator().get_state(),
    )


def project_to_disc(actions: Tensor) -> Tensor:
    """Scale actions of norm above 1 back to norm 1 (what the simulator flies anyway)."""
    norm = torch.linalg.vector_norm(actions, dim=-1, keepdim=True)
    return actions / norm.clamp(min=1.0)


class MPPIPlanner:
    """Sampling-based model-predictive planner over the simulator (a privileged reference).

    Called like a policy, ``(B, N_UAV, obs_dim) -> (B, N_UAV, 2)``: it rebuilds the state
    from the observations and counts slots since ``reset`` (call ``reset`` at every episode
    start, as ``marl_uav.training.episodes.run_episodes`` does). ``act(simulator)`` plans from a
    simulator's exact state instead.

    Args:
        config: the scenario (the planner's model is ``Simulator(config)``).
        samples: candidate sequences ``K`` per environment and iteration.
        horizon: slots ``H`` each candidate covers.
        iterations: refinement rounds per slot.
        temperature: MPPI softmax temperature, in units of the candidates' return
            standard deviation (small: nearly the best; large: nearly the plain mean).
        noise_std: standard deviation of the action noise (actions lie in the unit disc).
        discount: ``gamma`` of the planning return ``sum_h gamma^h sum_j r_j``.
        method: ``"mppi"`` (softmax-weighted mean) or ``"cem"`` (elite mean and scale).
        elites: candidates the CEM refit keeps.
        seed: seed of the planner's own noise generator (plans are reproducible).
        num_threads: intra-op threads while planning (``None``: leave torch's setting);
            one thread is fastest for these sizes on a small, shared CPU.
        proposal: an ``obs -> action`` policy (with ``reset``, like
            ``marl_uav.algorithms.policy_callable.LearnedPolicy``) whose closed-loop sequence joins
            the candidates beside greedy's; ``None``: greedy only.

    Raises:
        ValueError: a bad setting (see ``check_planner_settings``).
    """

    def __init__(
        self,
        config: ScenarioConfig,
        samples: int = 256,
        horizon: int = 30,
        iterations: int = 3,
        temperature: float = 0.5,
        noise_std: float = 0.3,
        discount: float = 1.0,
        method: str = "mppi",
        elites: int = 16,
        seed: int = 0,
        num_threads: int | None = 1,
        proposal: Callable[[Tensor], Tensor] | None = None,
    ) -> None:
        check_planner_settings(
            samples, horizon, iterations, temperature, noise_std, discount, method, elites
        )
        self.config = config
        self.samples = samples
        self.horizon = horizon
        self.iterations = iterations
        self.temperature = temperature
        self.noise_std = noise_std
        self.discount = discount
        self.method = method
        self.elites = elites
        self.num_threads = num_threads
        self.greedy = GreedyPolicy(config)
        self.proposal = proposal
        # CPU generator: the same noise whatever device the simulator lives on.
        self.generator = torch.Generator().manual_seed(int(seed))
        self._sims: dict[tuple[int, str], Simulator] = {}
        self._t: Tensor | None = None
        self._previous: Tensor | None = None  # (B, H, U, 2) last chosen plan
        self._has_previous: Tensor | None = None  # (B,) bool

    # ------------------------------------------------------------------ policy API
    def reset(self, mask: Tensor | None = None) -> None:
        """Forget the plans (and restart the slot count) of the environments in ``mask``.

        A mask of another batch size than the last plan's forgets everything.
        """
        for name in ("_t", "_has_previous"):
            value = getattr(self, name)
            if value is None:
                continue
            if mask is None or mask.numel() != value.shape[0]:
                self._t = self._previous = self._has_previous = None
                return
            value[mask.to(value.device).reshape(-1)] = 0

    @torch.no_grad()
    def __call__(self, obs: Tensor) -> Tensor:
        b = obs.shape[0]
        if self._t is None or self._t.shape[0] != b:
            # A batch size not seen since reset: its episodes are taken to start now.
            self._t = torch.zeros(b, dtype=torch.long, device=obs.device)
        action = self.plan(state_from_observations(obs, self.config, self._t.clone())).action
        self._t += 1
        return action.to(obs.dtype)

    @torch.no_grad()
    def act(self, simulator: Simulator) -> Tensor:
        """``(B, N_UAV, 2)`` actions planned from ``simulator``'s exact state (not stepped)."""
        return self.plan(simulator.snapshot()).action

    # ------------------------------------------------------------------ planning
    @torch.no_grad()
    def plan(self, state: SimulatorState) -> Plan:
        """Plan from ``state`` (``B`` environments) and remember the plan as the warm start.

        Args:
            state: the present, e.g. ``Simulator.snapshot()`` or ``state_from_observations``.
        """
        with torch_threads(self.num_threads):
            return self._plan(state)

    def _simulator(self, num_envs: int, device: torch.device) -> Simulator:
        key = (num_envs, str(device))
        if key not in self._sims:
            self._sims[key] = Simulator(self.config, num_envs, device=device, seed=0)
        return self._sims[key]

    def _greedy_sequence(
        self, state: SimulatorState, steps: int, policy: Callable[[Tensor], Tensor] | None = None
    ) -> Tensor:
        """``(B, H, U, 2)``: greedy (or ``policy``) closed-loop for ``steps`` slots, then its
        last action held."""
        if policy is None:
            policy = self.greedy
        else:  # a student: its window starts at the present; tanh actions onto the disc
            policy.reset()
            student = policy
            policy = lambda obs: project_to_disc(student(obs).to(torch.float32))  # noqa: E731
        sim = self._simulator(state.num_envs, state.uav_pos.device)
        sim.restore(state)
        actions = []
        for _ in range(steps):
            actions.append(policy(sim.observations()))
            sim.step(actions[-1])
        held = actions[-1:] * (self.horizon - steps)
        return torch.stack(actions + held, 1)

    def _returns(self, present: SimulatorState, candidates: Tensor, weights: Tensor) -> Tensor:
        """``(B, K)`` planning return of ``(B, K, H, U, 2)`` candidates, all in one batch.

        ``present`` is the state already branched ``K`` times; ``weights`` ``(B, L)`` are
        the discounts, zero past the episode's end (``L <= H`` slots are rolled out).
        """
        b, k = candidates.shape[:2]
        sim = self._simulator(b * k, present.uav_pos.device)
        sim.restore(present)
        flat = candidates.reshape(b * k, self.horizon, self.config.n_uav, 2)
        per_copy = weights.repeat_interleave(k, 0)
        total = torch.zeros(b * k, device=flat.device)
        for h in range(weights.shape[1]):
            total += per_copy[:, h] * sim.step(flat[:, h]).reward.sum(-1)
        return total.reshape(b, k)

    def _noise(self, b: int, n: int, device: torch.device) -> Tensor:
        shape = (b, n, self.horizon, self.config.n_uav, 2)
        return torch.randn(shape, generator=self.generator).to(device)

    def _plan(self, state: SimulatorState) -> Plan:
        b, k, h_max = state.num_envs, self.samples, self.horizon
        device = state.uav_pos.device
        # Slots left in each episode; at least one is rolled out.
        left = (self.config.episode_length - state.t).clamp(min=0)
        steps = int(min(h_max, max(1, int(left.max()))))
        slot = torch.arange(steps, device=device)
        weights = torch.where(
            slot < left.unsqueeze(1), self.discount ** slot.to(torch.float32), 0.0
        )  # (B, L)
        greedy = self._greedy_sequence(state, steps)
        proposed = None
        if self.proposal is not None:
            proposed = self._greedy_sequence(state, steps, self.proposal)
        warm = greedy.clone() if proposed is None else proposed.clone()
        if self._previous is not None and self._previous.shape[0] == b:
            shifted = torch.cat([self._previous[:, 1:], self._previous[:, -1:]], 1)
            warm[self._has_previous] = shifted[self._has_previous]
        # The copies need no last result (the step does not read it).
        present = dataclasses.replace(state, last=None).branch(k)

        best, best_value, greedy_value, proposal_value = greedy, None, None, None
        centre, scale = warm, torch.full_like(warm, self.noise_std)
        for i in range(self.iterations):
            # Kept unperturbed: greedy (the floor), the best so far and the refitted centre.
            first = [greedy, warm] if proposed is None else [greedy, warm, proposed]
            fixed = (first if i == 0 else [greedy, best, centre])[:k]
            n_noisy = k - len(fixed)
            noise = self._noise(b, n_noisy, device) * scale.unsqueeze(1)
            if i == 0:
                # Half the first round explores around the shifted plan, half around greedy.
                half = (n_noisy + 1) // 2
                centres = torch.stack([warm, greedy], 1).repeat_interleave(half, 1)[:, :n_noisy]
            else:
                centres = centre.unsqueeze(1)
            noisy = project_to_disc(centres + noise)
            candidates = torch.cat([torch.stack(fixed, 1), noisy], 1)  # (B, K, H, U, 2)
            returns = self._returns(present, candidates, weights)
            if greedy_value is None:
                greedy_value = returns[:, 0]
                if proposed is not None and k >= 3:  # the third fixed candidate
                    proposal_value = returns[:, 2]
            top_value, top = returns.max(1)
            top_seq = candidates[torch.arange(b, device=device), top]
            if best_value is None:
                best, best_value = top_seq, top_value
            else:
                better = top_value > best_value
                best = torch.where(better.view(b, 1, 1, 1), top_seq, best)
                best_value = torch.where(better, top_value, best_value)
            centre, scale = self._refit(candidates, returns, scale)

        self._previous = best
        self._has_previous = torch.ones(b, dtype=torch.bool, device=device)
        return Plan(best[:, 0], best, best_value, greedy_value, proposal_value)

    def _refit(self, candidates: Tensor, returns: Tensor, scale: Tensor) -> tuple[Tensor, Tensor]:
        """The next round's centre ``(B, H, U, 2)`` and noise scale."""
        if self.method == "cem":
            idx = returns.topk(self.elites, dim=1).indices
            elite = candidates[torch.arange(returns.shape[0]).unsqueeze(1), idx]
            spread = elite.std(1, unbiased=False) if self.elites > 1 else scale
            return elite.mean(1), torch.minimum(spread, scale)
        spread = returns.std(1, keepdim=True).clamp(min=1e-6)
        logits = (returns - returns.amax(1, keepdim=True)) / (self.temperature * spread)
        weights = torch.softmax(logits, 1)[..., None, None, None]
        return project_to_disc((weights * candidates).sum(1)), scale
