"""Batched simulator of one slot of MODEL.md: move, DPAM, G2A, A2A, A2G, Q, AoI, energy, reward.

Every state tensor has a leading environment dimension ``B`` (as in VMAS); sensor nodes
and UAVs are handled by broadcasting ``(B, N_SN, N_UAV)`` tensors, with no Python loop
over environments or nodes. The PettingZoo env (``B = 1``) and the native TorchRL env
(``B = num_envs``) are thin adapters over this class.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields
from functools import wraps
from typing import TypeVar

import torch
from torch import Tensor

from marl_uav.core import physics
from marl_uav.core.config import ScenarioConfig
from marl_uav.core.observation import ObservationLayout, ObservationParts, StateParts

# Info keys reported for every agent; the global ones repeat the same value for each agent.
GLOBAL_INFO_KEYS = (
    "aoi_mean",
    "q_fraction",
    "coverage",
    "delta_g2a",
    "delta_a2a",
    "delta_a2g",
    "rate_bs",
    "s_g2a",
    "s_a2g",
)
AGENT_INFO_KEYS = ("energy", "speed", "served", "out_of_bounds", "collision")
INFO_KEYS = GLOBAL_INFO_KEYS + AGENT_INFO_KEYS

# Below this many (env, SN, UAV) pairs the step runs on one intra-op thread: waking the
# OpenMP pool for tensors this small costs up to milliseconds on a loaded 2-core machine.
_SINGLE_THREAD_PAIRS = 65_536
_F = TypeVar("_F", bound=Callable)
# Rejection sampling of start formations gives up (with an error) after this many rounds.
_MAX_START_DRAWS = 10_000


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block on ``n`` intra-op torch threads, then restore the count (``None``: as
    it is). The simulator's small batches and the MPPI planner use it."""
    if n is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def _small_batch_single_thread(method: _F) -> _F:
    @wraps(method)
    def wrapper(self: Simulator, *args, **kwargs):
        with torch_threads(1 if self._single_thread else None):
            return method(self, *args, **kwargs)

    return wrapper  # type: ignore[return-value]


def simulator_bytes(config: ScenarioConfig, num_envs: int) -> int:
    """A lower bound of the memory ``num_envs`` environments of ``config`` need at once.

    The ``(N_UAV, N_UAV)`` masks and observation order (10 bytes a pair), and per
    environment the float32 tensors alive together at the peak of a slot: the observation
    ``(B, N_UAV, 2 N_UAV + 3 N_SN)`` the policy acted on, plus either ``step``'s pairwise
    ``(B, N_UAV, N_UAV)`` distances, gains and rates (or the distances and the
    ``(B, N_UAV, N_SN)`` offsets of the association), or the next observation and the
    ``(B, N_UAV, N_UAV, 2)`` ordered positions it is built from. Buffers and networks come
    on top.
    """
    u, n = config.n_uav, config.n_sn
    observation = u * (2 * u + 3 * n)
    in_step = max(3 * u * u, u * u + 2 * u * n)
    next_observation = observation + 2 * u * u
    return 4 * num_envs * (observation + max(in_step, next_observation)) + 10 * u * u


def uav_distances(pos: Tensor) -> Tensor:
    """``(B, N_UAV, N_UAV)`` distances between UAVs at ``pos`` ``(B, N_UAV, 2)``."""
    # Exact (no matmul trick): collisions compare these with d_min.
    return torch.cdist(pos, pos, compute_mode="donot_use_mm_for_euclid_dist")


@dataclass
class SlotResult:
    """What one slot produced, for every environment of the batch.

    Shapes: ``(B,)`` for slot-wide values, ``(B, N_UAV)`` per agent, ``(B, N_SN)`` per SN.
    """

    reward: Tensor
    aoi_mean: Tensor
    q_fraction: Tensor
    coverage: Tensor
    delta_g2a: Tensor
    delta_a2a: Tensor
    delta_a2g: Tensor
    rate_bs: Tensor
    s_g2a: Tensor
    s_a2g: Tensor
    energy: Tensor
    speed: Tensor
    served: Tensor
    out_of_bounds: Tensor
    collision: Tensor
    sn_served: Tensor
    truncated: Tensor

    def agent_infos(self) -> dict[str, Tensor]:
        """Info values as ``(B, N_UAV)`` float32 tensors, one entry per key of ``INFO_KEYS``."""
        return dict(zip(INFO_KEYS, self.info_matrix().unbind(-2), strict=True))

    def info_matrix(self) -> Tensor:
        """``(B, len(INFO_KEYS), N_UAV)`` float32: the info values in ``INFO_KEYS`` order."""
        n_uav = self.energy.shape[-1]
        slot = torch.stack([getattr(self, k) for k in GLOBAL_INFO_KEYS], -1)
        agent = torch.stack([getattr(self, k).to(torch.float32) for k in AGENT_INFO_KEYS], -2)
        return torch.cat([slot.unsqueeze(-1).expand(-1, -1, n_uav), agent], -2)

    def branch(self, k: int) -> SlotResult:
        """Every environment's result repeated ``k`` times: copy j of env b at index ``b k + j``."""
        return SlotResult(
            **{f.name: getattr(self, f.name).repeat_interleave(k, 0) for f in fields(self)}
        )


@dataclass
class SimulatorState:
    """Everything a ``Simulator`` carries from one call to the next, for every environment.

    ``step`` reads ``uav_pos``, ``sn_pos``, ``aoi`` and ``t``; it draws no random numbers.
    ``generator_state`` is the state of the generator that ``reset`` draws starts (and
    resampled layouts) from, so a reset after ``restore`` repeats too. ``last`` is the
    result of the latest slot (read by the env adapters, not by the step).

    Shapes: ``uav_pos`` ``(B, N_UAV, 2)``, ``sn_pos`` ``(B, N_SN, 2)``, ``aoi`` ``(B, N_SN)``,
    ``t`` ``(B,)`` long.
    """

    uav_pos: Tensor
    sn_pos: Tensor
    aoi: Tensor
    t: Tensor
    generator_state: Tensor
    last: SlotResult | None = None

    @property
    def num_envs(self) -> int:
        return self.uav_pos.shape[0]

    def branch(self, k: int) -> SimulatorState:
        """Each environment repeated ``k`` times, ``(B, ...) -> (B k, ...)``.

        Copy ``j`` of environment ``b`` sits at index ``b k + j``, so a ``(B, k, ...)`` tensor
        of per-copy actions flattens straight onto the branched batch. The generator state
        is shared (the step is deterministic; only a later ``reset`` would draw from it).
        """
        if k < 1:
            raise ValueError(f"branch factor k must be >= 1, got {k}")
        return SimulatorState(
            uav_pos=self.uav_pos.repeat_interleave(k, 0),
            sn_pos=self.sn_pos.repeat_interleave(k, 0),
            aoi=self.aoi.repeat_interleave(k, 0),
            t=self.t.repeat_interleave(k, 0),
            generator_state=self.generator_state.clone(),
            last=None if self.last is None else self.last.branch(k),
        )


class Simulator:
    """The system model of MODEL.md over ``num_envs`` environments at once.

    Args:
        config: the scenario.
        num_envs: the batch size ``B``.
        device: torch device of every state tensor.
        seed: seed of the generator that draws UAV starts (and layouts with
            ``resample_sns``); ``None`` draws a random seed.
    """

    def __init__(
        self,
        config: ScenarioConfig,
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.config = c = config
        self.num_envs = num_envs
        self.device = torch.device(device)
        self._single_thread = (
            self.device.type == "cpu" and num_envs * c.n_sn * c.n_uav < _SINGLE_THREAD_PAIRS
        )
        self.generator = torch.Generator(device=self.device)
        self.seed(seed)

        self.noise_watt = physics.dbm_to_watt(c.noise_dbm)
        self.rho0 = physics.reference_gain(c.carrier_hz)
        self.hover_power = float(self.propulsion_power(torch.zeros(())))
        self.w_energy = (
            c.w_energy if c.w_energy is not None else 1.0 / (self.hover_power * c.slot_length)
        )
        self.bs_xy = torch.tensor(c.bs_position[:2], dtype=torch.float32, device=self.device)
        self.bs_dz2 = float((c.altitude - c.bs_position[2]) ** 2)
        u = c.n_uav
        self._eye = torch.eye(u, dtype=torch.bool, device=self.device)
        self._not_eye = ~self._eye
        self.obs_layout = ObservationLayout.from_scenario(c)
        # Row j lists UAV indices j, j+1, ..., j-1: own position first, then the others in order.
        self._obs_order = (
            torch.arange(u, device=self.device)[:, None] + torch.arange(u, device=self.device)
        ) % u

        # The fixed layout comes from its own generator, so it does not depend on `seed`.
        layout_gen = torch.Generator(device=self.device).manual_seed(c.layout_seed)
        self.layout = self._uniform((c.n_sn, 2), layout_gen)
        shape_b = (num_envs,)
        self.sn_pos = self.layout.expand(num_envs, -1, -1).clone()
        self.uav_pos = torch.zeros(shape_b + (u, 2), device=self.device)
        self.aoi = torch.zeros(shape_b + (c.n_sn,), device=self.device)
        self.t = torch.zeros(shape_b, dtype=torch.long, device=self.device)
        self.last: SlotResult | None = None

    # ------------------------------------------------------------------ set-up
    def seed(self, seed: int | None) -> None:
        """Reseed the generator of UAV starts and resampled layouts."""
        if seed is None:
            seed = int(torch.randint(0, 2**62, (1,)).item())
        self.generator.manual_seed(int(seed))

    def _uniform(self, shape: tuple[int, ...], generator: torch.Generator) -> Tensor:
        size = self.config.area_size
        return torch.rand(shape, generator=generator, device=self.device) * size

    def _draw_starts(self, n: int) -> Tensor:
        """``n`` uniform start formations, redrawn until all pairs are >= ``d_min`` apart."""
        c = self.config
        pos = self._uniform((n, c.n_uav, 2), self.generator)
        for _ in range(_MAX_START_DRAWS):
            bad = self._too_close(pos, c.d_min)
            if not bad.any():
                return pos
            idx = bad.nonzero().squeeze(-1)
            pos[idx] = self._uniform((idx.numel(), c.n_uav, 2), self.generator)
        raise ValueError(
            f"could not place {c.n_uav} UAVs at least scenario.d_min={c.d_min} m apart in a "
            f"{c.area_size} m area after {_MAX_START_DRAWS} draws; lower d_min or n_uav"
        )

    def _too_close(self, pos: Tensor, d_min: float) -> Tensor:
        """``(B,)`` bool: some pair of UAVs is closer than ``d_min``."""
        return self.pair_collisions(uav_distances(pos), d_min).any(-1)

    def pair_collisions(self, uav_dist: Tensor, d_min: float) -> Tensor:
        """``(B, N_UAV)`` bool: UAV j is closer than ``d_min`` to another UAV.

        Args:
            uav_dist: ``(B, N_UAV, N_UAV)`` distances between the UAVs (``uav_distances``).
            d_min: the safety distance.
        """
        return ((uav_dist < d_min) & self._not_eye).any(-1)

    def bs_rate(self, uav_pos: Tensor) -> Tensor:
        """``R_BS`` (bit/s) of the distributed beamforming from UAVs at ``uav_pos``
        ``(B, N_UAV, 2)`` to the BS: ``(B,)`` (phase 5 of ``step``)."""
        c = self.config
        d_bs = torch.sqrt((uav_pos - self.bs_xy).square().sum(-1) + self.bs_dz2)
        snr = physics.beamforming_snr(
            d_bs, c.power_uav, self.rho0, c.path_loss_exponent, self.noise_watt, c.beamforming
        )
        return physics.shannon_rate(c.bandwidth_bs, snr)

    def _check_positions(self, name: str, value: Tensor, rows: int) -> Tensor:
        value = torch.as_tensor(value, dtype=torch.float32, device=self.device)
        n = int(self.config.n_sn if name == "sn_positions" else self.config.n_uav)
        if value.shape not in ((n, 2), (rows, n, 2)):
            raise ValueError(f"option {name!r} must have shape ({n}, 2), got {tuple(value.shape)}")
        size = self.config.area_size
        if not torch.isfinite(value).all() or (value < 0).any() or (value > size).any():
            raise ValueError(f"option {name!r} has positions outside the area [0, {size}]^2")
        return value

    @_small_batch_single_thread
    def reset(
        self,
        mask: Tensor | None = None,
        *,
        sn_positions: Tensor | None = None,
        uav_positions: Tensor | None = None,
        aoi: Tensor | None = None,
    ) -> None:
        """Start new episodes in the environments selected by ``mask`` (all when ``None``).

        Args:
            mask: ``(B,)`` bool; environments to reset.
            sn_positions: ``(N_SN, 2)`` (or one per reset env) SN positions; default the
                fixed layout, or a fresh one with ``resample_sns``.
            uav_positions: ``(N_UAV, 2)`` start positions; default drawn uniformly.
            aoi: ``(N_SN,)`` initial AoI in slots, within ``[0, episode_length]``; default 0.

        Raises:
            ValueError: a wrong shape, a position outside the area or a bad AoI value.
        """
        c = self.config
        if mask is None:
            idx = torch.arange(self.num_envs, device=self.device)
        else:
            idx = mask.reshape(self.num_envs).nonzero().squeeze(-1)
        n = idx.numel()
        if n == 0:
            return
        if sn_positions is not None:
            self.sn_pos[idx] = self._check_positions("sn_positions", sn_positions, n)
        elif c.resample_sns:
            self.sn_pos[idx] = self._uniform((n, c.n_sn, 2), self.generator)
        else:
            self.sn_pos[idx] = self.layout
        if uav_positions is not None:
            self.uav_pos[idx] = self._check_positions("uav_positions", uav_positions, n)
        else:
            self.uav_pos[idx] = self._draw_starts(n)
        if aoi is not None:
            aoi = torch.as_tensor(aoi, dtype=torch.float32, device=self.device)
            if aoi.shape not in ((c.n_sn,), (n, c.n_sn)):
                raise ValueError(
                    f"option 'aoi' must have shape ({c.n_sn},), got {tuple(aoi.shape)}"
                )
            if not torch.isfinite(aoi).all() or (aoi < 0).any() or (aoi > c.episode_length).any():
                raise ValueError(f"option 'aoi' values must lie in [0, {c.episode_length}]")
            self.aoi[idx] = aoi
        else:
            self.aoi[idx] = 0.0
        self.t[idx] = 0
        if n == self.num_envs:
            self.last = None

    # ------------------------------------------------------------------ model
    def propulsion_power(self, speed: Tensor) -> Tensor:
        """``P(v)`` with this scenario's rotor constants (see ``physics.propulsion_power``)."""
        c = self.config
        return physics.propulsion_power(
            speed,
            c.blade_power,
            c.induced_power,
            c.tip_speed,
            c.rotor_induced_velocity,
            c.fuselage_drag_ratio,
            c.air_density,
            c.rotor_solidity,
            c.rotor_disc_area,
        )

    def associate(self, sn_pos: Tensor, uav_pos: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """DPAM: each SN to its nearest UAV within ``r_c`` (horizontal), ties to the lower index.

        Returns:
            ``serving`` ``(B, N_SN)`` index of the nearest UAV, ``served`` ``(B, N_SN)`` bool
            (within ``r_c``), and the squared horizontal distance to that UAV ``(B, N_SN)``.
            ``beta[i, j] = served[i] and serving[i] == j``.
        """
        # (B, N_UAV, N_SN) layout: the reduction over UAVs runs across contiguous rows.
        dx = uav_pos[..., 0:1] - sn_pos[..., 0].unsqueeze(-2)
        dy = uav_pos[..., 1:2] - sn_pos[..., 1].unsqueeze(-2)
        d2 = dx.square_().add_(dy.square_())
        nearest_d2, serving = d2.min(-2)
        return serving, nearest_d2 <= self.config.comm_radius**2, nearest_d2

    def check_actions(self, actions: Tensor) -> Tensor:
        """Validate ``(B, N_UAV, 2)`` actions; NaN or inf raises ``ValueError`` naming the agent."""
        c = self.config
        actions = torch.as_tensor(actions, dtype=torch.float32, device=self.device)
        if actions.shape != (self.num_envs, c.n_uav, 2):
            raise ValueError(
                f"actions must have shape {(self.num_envs, c.n_uav, 2)}, got {tuple(actions.shape)}"
            )
        finite = torch.isfinite(actions).all(-1)
        if not finite.all():
            bad = sorted({int(j) for j in finite.logical_not().nonzero()[:, 1]})
            raise ValueError(
                f"non-finite action (NaN or inf) for agent(s) {[f'uav_{j}' for j in bad]}"
            )
        return actions

    @_small_batch_single_thread
    def step(self, actions: Tensor) -> SlotResult:
        """Run one slot in every environment. ``actions``: ``(B, N_UAV, 2)`` in ``[-1, 1]``."""
        c = self.config
        actions = self.check_actions(actions).clamp(-1.0, 1.0)

        # 1. Move: unit-norm cap, clip the target to the area, fly at constant speed.
        norm = torch.linalg.vector_norm(actions, dim=-1, keepdim=True)
        step = actions / norm.clamp(min=1.0) * (c.v_max * c.move_time)
        target = self.uav_pos + step
        new_pos = target.clamp(0.0, c.area_size)
        out_of_bounds = (target != new_pos).any(-1)
        flown = torch.linalg.vector_norm(new_pos - self.uav_pos, dim=-1)
        speed = flown / c.move_time if c.move_time > 0 else torch.zeros_like(flown)
        self.uav_pos = new_pos
        uav_dist = uav_distances(new_pos)
        collision = self.pair_collisions(uav_dist, c.d_min)

        # 2. DPAM association.
        serving, sn_served, nearest_d2 = self.associate(self.sn_pos, new_pos)
        served = physics.association_counts(serving, sn_served, c.n_uav)

        # 3. G2A, only for the serving (nearest) UAV of each SN.
        d_g2a = torch.sqrt(nearest_d2 + c.altitude**2)
        p_los = physics.los_probability(physics.elevation_deg(c.altitude, d_g2a), c.los_a, c.los_b)
        gain = physics.g2a_channel_gain(d_g2a, p_los, c.carrier_hz, c.eta_los_db, c.eta_nlos_db)
        rate_g2a = physics.g2a_rate(gain, c.bandwidth_sn, c.power_sn, self.noise_watt)
        _, delta_g2a = physics.g2a_phase_time(
            serving, sn_served, c.data_bits, rate_g2a, c.n_uav, c.g2a_timing
        )
        collected = served * c.data_bits

        # 4. A2A broadcast.
        h = physics.a2a_gain(uav_dist, self.rho0, c.path_loss_exponent)
        pair_rate = physics.shannon_rate(c.bandwidth_uav, c.power_uav * h / self.noise_watt)
        delta_a2a = physics.a2a_phase_time(collected, physics.broadcast_rate(pair_rate, self._eye))

        # 5. A2G by distributed beamforming.
        rate_bs = self.bs_rate(new_pos)
        delta_a2g = physics.a2g_phase_time(c.slot_length, c.move_time, delta_g2a, delta_a2a)
        s_a2g = delta_a2g * rate_bs

        # 6.-7. Forwarded fraction and AoI.
        s_g2a = collected.sum(-1)
        q = physics.forwarded_fraction(s_g2a, s_a2g, c.n_sn * c.data_bits)
        self.aoi = physics.aoi_update(self.aoi, sn_served, q)
        aoi_mean = self.aoi.mean(-1)

        # 8.-9. Energy and reward.
        energy = physics.slot_energy(
            self.propulsion_power(speed),
            self.hover_power,
            c.move_time,
            delta_g2a + delta_a2a + delta_a2g,
        )
        reward = physics.agent_reward(
            aoi_mean,
            energy,
            served,
            out_of_bounds,
            collision,
            c.w_aoi,
            self.w_energy,
            c.w_coverage,
            c.penalty_oob,
            c.penalty_collision,
        )
        self.t += 1
        self.last = SlotResult(
            reward=reward,
            aoi_mean=aoi_mean,
            q_fraction=q,
            coverage=sn_served.to(torch.float32).mean(-1),
            delta_g2a=delta_g2a,
            delta_a2a=delta_a2a,
            delta_a2g=delta_a2g,
            rate_bs=rate_bs,
            s_g2a=s_g2a,
            s_a2g=s_a2g,
            energy=energy,
            speed=speed,
            served=served.to(torch.long),
            out_of_bounds=out_of_bounds,
            collision=collision,
            sn_served=sn_served,
            truncated=self.t >= c.episode_length,
        )
        return self.last

    # ------------------------------------------------------------------ branching
    def snapshot(self) -> SimulatorState:
        """A copy of the full state; later steps and resets do not change it."""
        return SimulatorState(
            uav_pos=self.uav_pos.clone(),
            sn_pos=self.sn_pos.clone(),
            aoi=self.aoi.clone(),
            t=self.t.clone(),
            generator_state=self.generator.get_state(),
            last=self.last,
        )

    def restore(self, state: SimulatorState) -> None:
        """Put the simulator back into ``state`` (copied, so it can be restored again).

        Raises:
            ValueError: ``state`` has another batch size or other N_UAV / N_SN.
        """
        c = self.config
        expected = {
            "uav_pos": (self.num_envs, c.n_uav, 2),
            "sn_pos": (self.num_envs, c.n_sn, 2),
            "aoi": (self.num_envs, c.n_sn),
            "t": (self.num_envs,),
        }
        for name, shape in expected.items():
            got = tuple(getattr(state, name).shape)
            if got != shape:
                raise ValueError(f"state.{name} must have shape {shape}, got {got}")
        # Clones: reset writes into these tensors in place and step adds to ``t`` in place.
        self.uav_pos = state.uav_pos.to(self.device, torch.float32, copy=True)
        self.sn_pos = state.sn_pos.to(self.device, torch.float32, copy=True)
        self.aoi = state.aoi.to(self.device, torch.float32, copy=True)
        self.t = state.t.to(self.device, torch.long, copy=True)
        self.generator.set_state(state.generator_state)
        self.last = state.last

    def branch(self, k: int, into: Simulator | None = None) -> Simulator:
        """A simulator of ``B k`` environments, ``k`` copies of each of this one's.

        Copy ``j`` of environment ``b`` is environment ``b k + j`` (see
        ``SimulatorState.branch``), so ``k`` futures of every present run in one batched
        ``step``. This simulator is left as it is.

        Args:
            k: copies per environment.
            into: a simulator of the same scenario with ``B k`` environments to restore the
                copies into (saves building one per call); default a new one.

        Raises:
            ValueError: ``k < 1``, or ``into`` has another scenario or batch size.
        """
        state = self.snapshot().branch(k)
        if into is None:
            # seed=0: any fixed seed, so building it draws nothing from torch's global RNG;
            # restore then replaces the generator state anyway.
            into = Simulator(self.config, self.num_envs * k, device=self.device, seed=0)
        elif into.config != self.config or into.num_envs != self.num_envs * k:
            raise ValueError(
                f"into must be a simulator of this scenario with {self.num_envs * k} "
                f"environments, got {into.num_envs} of scenario {into.config.name!r}"
            )
        into.restore(state)
        return into

    # ------------------------------------------------------------------ views
    def _aoi_feature(self) -> Tensor:
        # AoI / T is in [0, 1] from a zero start; a start AoI given in reset options can push
        # it higher, so it saturates at 1 to keep observations inside their space.
        return (self.aoi / self.config.episode_length).clamp(max=1.0)

    @_small_batch_single_thread
    def observations(self) -> Tensor:
        """``(B, N_UAV, 2 N_UAV + 3 N_SN)`` float32 observations, every entry in ``[0, 1]``.

        Agent j sees its own position, the other UAVs' positions in index order starting
        after j, all SN positions, and all SN AoI values divided by ``T``.
        """
        c = self.config
        ordered = (self.uav_pos / c.area_size)[:, self._obs_order]  # (B, U, U, 2), own first
        parts = ObservationParts(
            own=ordered[:, :, 0],
            uavs=ordered[:, :, 1:],
            sn_positions=(self.sn_pos / c.area_size).unsqueeze(1).expand(-1, c.n_uav, -1, -1),
            sn_aoi=self._aoi_feature().unsqueeze(1).expand(-1, c.n_uav, -1),
        )
        return self.obs_layout.join(parts)

    @_small_batch_single_thread
    def state(self) -> Tensor:
        """``(B, 2 N_UAV + 3 N_SN)`` global state: UAV positions, SN positions, AoI (normalised)."""
        size = self.config.area_size
        parts = StateParts(self.uav_pos / size, self.sn_pos / size, self._aoi_feature())
        return self.obs_layout.join_state(parts)
