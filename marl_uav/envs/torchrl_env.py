"""TorchRL environments: the native batched env and the PettingZoo-wrapped one.

Both expose the same keys, which are those of TorchRL's ``PettingZooWrapper``:

| key | shape | |
|---|---|---|
| ``("uav", "observation")`` | ``(*B, N_UAV, 2 N_UAV + 3 N_SN)`` | float32 in ``[0, 1]`` |
| ``("uav", "obs_parts", k)`` | ``(*B, N_UAV, ...)`` | the same by part, ``k`` in ``PART_NAMES`` |
| ``("uav", "action")`` | ``(*B, N_UAV, 2)`` | float32 in ``[-1, 1]`` |
| ``("uav", "reward")`` | ``(*B, N_UAV, 1)`` | each agent's ``r_j`` |
| ``("uav", "info", k)`` | ``(*B, N_UAV)`` | float32, ``k`` in ``INFO_KEYS`` |
| ``("uav", "done" / "terminated" / "truncated")`` | ``(*B, N_UAV, 1)`` | bool |
| ``"done" / "terminated" / "truncated"`` | ``(*B, 1)`` | bool |
| ``"state"`` | ``(*B, 2 N_UAV + 3 N_SN)`` | global state |

The parts (own position, the other UAVs, the SN positions and AoI: ``marl_uav.core.observation``)
are views of the flat observation, so heuristics and planners read names, not offsets, and
the mlp and the windows read the flat vector. The native env writes them itself; the
PettingZoo one (a flat ``Box``) gets them from ``ObservationPartsTransform``.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, PettingZooWrapper, SerialEnv, Transform, TransformedEnv

from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.core.observation import ObservationLayout
from marl_uav.core.simulator import INFO_KEYS, Simulator
from marl_uav.envs.keys import GROUP, GROUP_RESET, OBSERVATION, OBSERVATION_PARTS, RESET

BACKENDS = ("native", "pettingzoo")


def parts_spec(
    layout: ObservationLayout, batch: tuple[int, ...], device: torch.device
) -> Composite:
    """The spec of ``OBSERVATION_PARTS`` for ``batch = (*B, N_UAV)``: every part in ``[0, 1]``."""
    return Composite(
        {
            name: Bounded(0.0, 1.0, (*batch, *shape), device=device)
            for name, shape in layout.part_shapes.items()
        },
        shape=batch,
    )


def parts_td(layout: ObservationLayout, obs: torch.Tensor) -> TensorDict:
    """``OBSERVATION_PARTS`` of flat observations ``(*B, N_UAV, obs_dim)``: views, no copy."""
    return TensorDict(layout.split(obs)._asdict(), batch_size=obs.shape[:-1], device=obs.device)


class ObservationPartsTransform(Transform):
    """Writes ``OBSERVATION_PARTS`` from ``OBSERVATION`` (for an env that only has the flat
    vector: the PettingZoo backend), with the same spec as the native env's."""

    def __init__(self, layout: ObservationLayout) -> None:
        super().__init__(in_keys=[OBSERVATION], out_keys=[OBSERVATION_PARTS])
        self.layout = layout

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(OBSERVATION_PARTS, parts_td(self.layout, next_tensordict[OBSERVATION]))
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        group = observation_spec[GROUP]
        group[OBSERVATION_PARTS[-1]] = parts_spec(self.layout, group.shape, group.device)
        return observation_spec


class NativeUAVEnv(EnvBase):
    """The batched simulator as a TorchRL ``EnvBase`` with batch size ``[num_envs]``.

    Args:
        config: the scenario.
        num_envs: number of environments stepped together.
        device: device of the simulator and of every tensor.
        seed: initial seed (``set_seed`` reseeds).
    """

    batch_locked = True

    def __init__(
        self,
        config: ScenarioConfig,
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.config = config
        self.sim = Simulator(config, num_envs=num_envs, device=self.device, seed=seed)
        self.n_agents = config.n_uav
        self.layout = ObservationLayout.from_scenario(config)
        self._make_specs()

    def _make_specs(self) -> None:
        b, u = self.batch_size, self.n_agents
        bu = (*b, u)
        c = self.config
        flag = {"n": 2, "dtype": torch.bool, "device": self.device}
        info = Composite({k: Unbounded(shape=bu, device=self.device) for k in INFO_KEYS}, shape=bu)
        self.observation_spec = Composite(
            {
                GROUP: Composite(
                    {
                        "observation": Bounded(0.0, 1.0, (*bu, c.obs_dim), device=self.device),
                        OBSERVATION_PARTS[-1]: parts_spec(self.layout, bu, self.device),
                        "info": info,
                    },
                    shape=bu,
                ),
                "state": Bounded(0.0, 1.0, (*b, c.state_dim), device=self.device),
            },
            shape=b,
        )
        self.action_spec = Composite(
            {
                GROUP: Composite(
                    {"action": Bounded(-1.0, 1.0, (*bu, 2), device=self.device)}, shape=bu
                )
            },
            shape=b,
        )
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded((*bu, 1), device=self.device)}, shape=bu)},
            shape=b,
        )
        done_keys = ("done", "terminated", "truncated")
        self.done_spec = Composite(
            {
                **{k: Categorical(shape=(*b, 1), **flag) for k in done_keys},
                GROUP: Composite(
                    {k: Categorical(shape=(*bu, 1), **flag) for k in done_keys}, shape=bu
                ),
            },
            shape=b,
        )

    def _set_seed(self, seed: int | None) -> None:
        # Mirrors PettingZooWrapper._set_seed (reseed, then reset) so that one seed gives the
        # same episodes on both backends.
        self.sim.seed(seed)
        self.sim.reset()

    def _observation_td(self, infos: dict[str, torch.Tensor] | None) -> TensorDict:
        b, u = self.batch_size, self.n_agents
        if infos is None:
            zeros = torch.zeros((*b, u), device=self.device)
            infos = dict.fromkeys(INFO_KEYS, zeros)
        obs = self.sim.observations()
        group = TensorDict(
            {
                "observation": obs,
                OBSERVATION_PARTS[-1]: parts_td(self.layout, obs),
                "info": TensorDict(infos, batch_size=(*b, u), device=self.device),
            },
            batch_size=(*b, u),
            device=self.device,
        )
        # On the env's device: EnvBase.step would otherwise cast the whole output (a copy).
        return TensorDict(
            {GROUP: group, "state": self.sim.state()}, batch_size=b, device=self.device
        )

    def _done_entries(self, td: TensorDict, truncated: torch.Tensor) -> None:
        b, u = self.batch_size, self.n_agents
        root = truncated.reshape(*b, 1)
        per_agent = root.unsqueeze(-2).expand(*b, u, 1)
        no = torch.zeros_like(root)
        td.set("done", root)
        td.set("terminated", no)
        td.set("truncated", root)
        td.set((GROUP, "done"), per_agent)
        td.set((GROUP, "terminated"), no.unsqueeze(-2).expand(*b, u, 1))
        td.set((GROUP, "truncated"), per_agent)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None
        if tensordict is not None:
            for key in (RESET, GROUP_RESET):
                flag = tensordict.get(key, None)
                if flag is not None:
                    flag = flag.reshape(*self.batch_size, -1).any(-1)
                    mask = flag if mask is None else mask | flag
        self.sim.reset(mask, **kwargs)
        out = self._observation_td(None)
        self._done_entries(out, torch.zeros(self.batch_size, dtype=torch.bool, device=self.device))
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        result = self.sim.step(tensordict.get((GROUP, "action")))
        out = self._observation_td(result.agent_infos())
        out.set((GROUP, "reward"), result.reward.unsqueeze(-1))
        self._done_entries(out, result.truncated)
        return out


def make_torchrl_env(
    scenario: str | ScenarioConfig | dict[str, Any] = "paper",
    num_envs: int = 1,
    backend: str = "native",
    device: str | torch.device = "cpu",
    seed: int | None = None,
    **overrides: Any,
) -> EnvBase:
    """A TorchRL env of a scenario with batch size ``[num_envs]``.

    Args:
        scenario: preset name (``paper``, ``small``, ``large``, ``sparse``) or a config.
        num_envs: environments stepped together.
        backend: ``"native"`` (the batched simulator) or ``"pettingzoo"`` (the ParallelEnv
            under ``PettingZooWrapper``, ``num_envs`` of them in a ``SerialEnv``).
        device: torch device.
        seed: optional seed, applied with ``set_seed``.
        **overrides: scenario fields by name.

    Raises:
        ValueError: an unknown backend or a bad ``num_envs``.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    config = make_scenario(scenario, **overrides)
    if backend == "native":
        env: EnvBase = NativeUAVEnv(config, num_envs=num_envs, device=device)
    else:
        # PettingZoo and gymnasium only for this backend (start-up time of the native one).
        from marl_uav.envs.pettingzoo_env import UAVForwardingEnv

        def factory() -> PettingZooWrapper:
            return PettingZooWrapper(
                env=UAVForwardingEnv(config), return_state=True, use_mask=False, device=device
            )

        env = TransformedEnv(
            SerialEnv(num_envs, factory, device=device),
            ObservationPartsTransform(ObservationLayout.from_scenario(config)),
        )
    if seed is not None:
        env.set_seed(seed)
    return env
