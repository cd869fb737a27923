"""PettingZoo ``ParallelEnv`` adapter over the batched simulator (one environment, ``B = 1``).

| | |
|---|---|
| agents | ``uav_0 ... uav_{N_UAV-1}``, each with its own reward ``r_j`` |
| action space | ``Box(-1, 1, (2,), float32)``: the move, scaled by ``v_max * move_time`` |
| observation space | ``Box(0, 1, (2 N_UAV + 3 N_SN,), float32)`` (188 in ``paper``) |
| state space | ``Box(0, 1, (2 N_UAV + 3 N_SN,), float32)``: UAVs, SNs, AoI |
| episode | ``episode_length`` slots, then every agent is truncated |
| arguments | ``scenario`` (preset or config), ``render_mode``, scenario fields |
| render modes | ``None``, ``"human"`` (a window, or inline in a notebook), ``"rgb_array"`` |
| reset options | ``sn_positions (N_SN, 2)``, ``uav_positions (N_UAV, 2)``, ``aoi (N_SN,)`` |
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.core.simulator import AGENT_INFO_KEYS, INFO_KEYS, Simulator

RESET_OPTIONS = ("sn_positions", "uav_positions", "aoi")
_INT_KEYS = ("served",)
_BOOL_KEYS = ("out_of_bounds", "collision")


class UAVForwardingEnv(ParallelEnv):
    """UAV-assisted AoI-sensitive data forwarding with distributed beamforming."""

    metadata = {
        "name": "marl_uav_forwarding_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 8,
        "is_parallelizable": True,
    }

    def __init__(self, config: ScenarioConfig, render_mode: str | None = None) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.config = config
        self.render_mode = render_mode
        self.sim = Simulator(config, num_envs=1, device="cpu")
        self.possible_agents = [f"uav_{j}" for j in range(config.n_uav)]
        self.agents: list[str] = []
        obs_space = spaces.Box(0.0, 1.0, (config.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        # Cached: PettingZoo expects the same object on every call.
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, (config.state_dim,), np.float32)
        self._trail: list[np.ndarray] = []
        self._window: Any = None  # render.HumanWindow, opened by the first human render

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def _observations(self) -> dict[str, np.ndarray]:
        obs = self.sim.observations()[0].numpy()
        return {a: obs[j] for j, a in enumerate(self.possible_agents)}

    def _infos(self, values: np.ndarray) -> dict[str, dict[str, Any]]:
        """Per-agent info dicts from a ``(len(INFO_KEYS), N_UAV)`` array."""
        rows = values.T.tolist()
        infos = {}
        for agent, row in zip(self.possible_agents, rows, strict=True):
            info = dict(zip(INFO_KEYS, row, strict=True))
            for k in _INT_KEYS:
                info[k] = int(info[k])
            for k in _BOOL_KEYS:
                info[k] = bool(info[k])
            infos[agent] = info
        return infos

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` reseeds the generator, ``options`` place SNs, UAVs, AoI."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            # A warning, not an error: PettingZoo's own API test passes an unknown option.
            warnings.warn(
                f"ignoring unknown reset option(s) {unknown}; allowed: {list(RESET_OPTIONS)}",
                stacklevel=2,
            )
        if seed is not None:
            self.sim.seed(seed)
        self.sim.reset(**{k: options[k] for k in RESET_OPTIONS if options.get(k) is not None})
        self.agents = self.possible_agents[:]
        self._trail = [self.sim.uav_pos[0].numpy().copy()]
        if self.render_mode == "human":  # human mode draws by itself, as in Gymnasium
            self.render()
        return self._observations(), self._infos(np.zeros((len(INFO_KEYS), self.config.n_uav)))

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One slot for all agents; ``actions`` must hold one ``(2,)`` action per live agent."""
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise KeyError(f"actions missing for agent(s) {missing}")
        extra = sorted(set(actions) - set(self.agents))
        if extra:
            raise KeyError(f"actions given for unknown agent(s) {extra}; agents: {self.agents}")
        joint = np.empty((1, self.config.n_uav, 2), dtype=np.float32)
        for j, agent in enumerate(self.agents):
            action = np.asarray(actions[agent])
            if action.shape != (2,):
                raise ValueError(f"action of {agent} must have shape (2,), got {action.shape}")
            if action.dtype.kind not in "biuf":  # object, str, complex: isfinite would fail
                raise TypeError(
                    f"action of {agent} must be real numbers, got dtype {action.dtype}: "
                    f"{actions[agent]!r}"
                )
            # Clip in the input's dtype: a finite 1e39 (float64) would turn into inf as float32.
            # NaN and inf stay NaN, so the simulator still rejects them, naming the agent.
            joint[0, j] = np.where(np.isfinite(action), np.clip(action, -1.0, 1.0), np.nan)
        with torch.no_grad():  # no autograd bookkeeping on the hot path
            result = self.sim.step(torch.from_numpy(joint))
        self._trail.append(self.sim.uav_pos[0].numpy().copy())
        if self.render_mode == "human":
            self.render()

        infos = self._infos(result.info_matrix()[0].numpy())
        rewards = dict(zip(self.agents, result.reward[0].tolist(), strict=True))
        truncated = bool(result.truncated[0])
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, truncated)
        observations = self._observations()
        if truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state: all UAV positions, SN positions and AoI, normalised to ``[0, 1]``."""
        return self.sim.state()[0].numpy()

    def render(self) -> np.ndarray | None:
        """The current frame: ``rgb_array`` returns it ``(H, W, 3)`` uint8; ``human`` shows it
        (a matplotlib window, or the notebook's output) and returns ``None``, as ``None`` does.
        """
        if self.render_mode is None:
            return None
        from marl_uav.envs.render import HumanWindow, render_frame  # matplotlib only when drawing

        frame = render_frame(
            self.sim, 0, trails=torch.from_numpy(np.stack(self._trail)), result=self.sim.last
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = HumanWindow(fps=self.metadata["render_fps"])
        self._window.show(frame)
        return None

    def close(self) -> None:
        """Close the human render window, if one is open."""
        if self._window is not None:
            self._window.close()
            self._window = None


def parallel_env(
    scenario: str | ScenarioConfig | dict[str, Any] = "paper",
    render_mode: str | None = None,
    **overrides: Any,
) -> UAVForwardingEnv:
    """The PettingZoo ParallelEnv of a scenario preset, with scenario fields as overrides.

    Args:
        scenario: preset name (``paper``, ``small``, ``large``, ``sparse``) or a config.
        render_mode: ``None``, ``"human"`` (a window, or inline in a notebook) or
            ``"rgb_array"``.
        **overrides: scenario fields by name, e.g. ``n_sn=30``.
    """
    return UAVForwardingEnv(make_scenario(scenario, **overrides), render_mode=render_mode)


__all__ = ["AGENT_INFO_KEYS", "RESET_OPTIONS", "UAVForwardingEnv", "parallel_env"]
